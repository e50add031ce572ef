"""Moving and calibrated cameras: UCMCTrack's cam_para.txt, gmc.txt, camera poses, and image motion from frames."""

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from sort3d_viz.camera_motion import ImageMotionEstimator
from sort3d_viz.cli import app
from sort3d_viz.sources.kitti import KittiSequence
from sort3d_viz.errors import SequenceError
from sort3d_viz.sources.calibration import camera_from_cam_para, read_image_motion, read_poses
from sort3d_viz.sources.motchallenge import MOTSequence
from sort3d_viz.pipeline import run_tracker
from sort3d_viz.runner import plan
from sort3d_viz.sources.synthetic import SyntheticSource

runner = CliRunner()
CAM_PARA = """RotationMatrices
0.13917 -0.99027 0.00000
-0.06908 -0.00971 -0.99756
0.98786 0.13883 -0.06976

TranslationVectors
0 1310 6097

IntrinsicMatrix
1300 0 960
0 1300 540
0 0 1
"""


@pytest.fixture(scope="module")
def panning(tmp_path_factory, scene_folder) -> Path:
    """The panning scene as ``write_sequence`` exports it (poses, ``gmc.txt``, frames, depth maps)."""
    return scene_folder("panning", tmp_path_factory.mktemp("pan") / "panning")


def test_cam_para_gives_the_camera_ucmctrack_uses(tmp_path):
    path = tmp_path / "cam_para.txt"
    path.write_text(CAM_PARA)
    cam = camera_from_cam_para(path, 1920, 1080)
    R, T, K = np.array([[0.13917, -0.99027, 0], [-0.06908, -0.00971, -0.99756], [0.98786, 0.13883, -0.06976]]), np.array([0, 1310, 6097]) / 1000, cam.K
    X = np.array([[1.5, -2.0, 0.0], [4.0, 3.0, 0.0]])  # world points on the ground, metres
    seen = (K @ (R @ X.T + T[:, None])).T
    np.testing.assert_allclose(cam.project(cam.world_to_camera(X)), seen[:, :2] / seen[:, 2:], atol=0.01)  # R has 5 decimals
    xy, _, ok = cam.ground_plane().locate(seen[:, 0] / seen[:, 2], seen[:, 1] / seen[:, 2], np.repeat(np.eye(2)[None], 2, axis=0))
    assert ok.all()
    np.testing.assert_allclose(xy, X[:, :2], atol=1e-4)


@pytest.mark.parametrize("text, where", [
    (CAM_PARA.replace("0 1310 6097", "0 1310"), ":7:"),
    (CAM_PARA.replace("1300 0 960", "1300 zero 960"), ":10:"),
    (CAM_PARA.replace("IntrinsicMatrix", "Intrinsics"), ":9:"),
    (CAM_PARA.split("IntrinsicMatrix")[0], "no IntrinsicMatrix"),
    (CAM_PARA.replace("0.98786 0.13883 -0.06976", "2 2 2"), "not a rotation"),
])
def test_bad_cam_para_files_are_named_with_their_line(tmp_path, text, where):
    path = tmp_path / "cam_para.txt"
    path.write_text(text)
    with pytest.raises(SequenceError, match=where) as exc:
        camera_from_cam_para(path, 1920, 1080)
    assert str(path) in str(exc.value)


def test_gmc_and_pose_files_read_back_and_bad_lines_are_named(tmp_path):
    gmc = tmp_path / "gmc.txt"
    gmc.write_text("0\t1\t0\t0\t0\t1\t0\t\n1\t1.0\t0.001\t2.5\t-0.001\t1.0\t-0.5\t\n")
    motion = read_image_motion(gmc, 10)
    np.testing.assert_allclose(motion[2], [[1.0, 0.001, 2.5], [-0.001, 1.0, -0.5]])  # line i is the motion into MOT frame i + 1
    gmc.write_text("0\t1\t0\t0\t0\t1\n")
    with pytest.raises(SequenceError, match=r"gmc.txt:1: .* 6 finite numbers"):
        read_image_motion(gmc, 10)
    gmc.write_text("40\t1\t0\t0\t0\t1\t0\n")
    with pytest.raises(SequenceError, match="outside the sequence"):
        read_image_motion(gmc, 10)
    poses = tmp_path / "poses.txt"
    poses.write_text("1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 0.5 0 1 0 0 0 0 1 1.2\n")
    T = read_poses(poses)
    assert T.shape == (2, 4, 4) and T[1, 0, 3] == 0.5 and T[1, 2, 3] == 1.2
    poses.write_text("1 0 0 0 0 1 0 0 0 0 1\n")
    with pytest.raises(SequenceError, match=r"poses.txt:1: .*12"):
        read_poses(poses)


def test_image_motion_from_the_frames_follows_the_panning_camera_exactly():
    """The sparse-flow estimate against the exact homography of the scene's turning camera."""
    src = SyntheticSource("panning")
    est = ImageMotionEstimator()
    pts = np.array([[100, 100, 1], [668, 100, 1], [384, 288, 1], [100, 476, 1], [668, 476, 1]], float)
    errors, speeds = [], []
    for f in src.frames():
        A = est.estimate(f.image, f.detections)
        if f.index == 1:
            np.testing.assert_array_equal(A, [[1, 0, 0], [0, 1, 0]])
            continue
        exact = pts @ src.scenario.image_motion(f.index).T
        exact = exact[:, :2] / exact[:, 2:]
        errors.append(np.abs(pts @ A.T - exact).max())
        speeds.append(np.abs(exact - pts[:, :2]).max())
    assert max(speeds) > 8  # the camera really turns: up to ~10 px a frame
    assert np.median(errors) < 1.5 and max(errors) < 3.0


def test_image_motion_at_1080p_is_followed_at_a_quarter_of_the_size_as_closely():
    """At 1920x1080 the estimator works at 480x270, not half size (a quarter of the corner-finding), and errs no
    more than at half size; within the 768-wide scene's bounds scaled by the focal length (x2.5)."""
    import dataclasses

    from sort3d_viz.camera import PinholeCamera
    from sort3d_viz.sources.synthetic.render import Renderer

    base = SyntheticSource("panning").scenario
    hd = dataclasses.replace(base, camera=PinholeCamera.looking_at_ground(1920, 1080, focal=1750.0, height_m=2.0, pitch_deg=6.0))
    renderer, auto, half = Renderer(hd), ImageMotionEstimator(), ImageMotionEstimator(downscale=2)
    pts = np.array([[250, 250, 1], [1670, 250, 1], [960, 540, 1], [250, 830, 1], [1670, 830, 1]], float)
    errors, half_errors, speeds = [], [], []
    for k in range(1, 15):
        rendered = renderer.render(k)
        A, B = auto.estimate(rendered.image, rendered.boxes), half.estimate(rendered.image, rendered.boxes)
        if k == 1:
            continue
        exact = pts @ hd.image_motion(k).T
        exact = exact[:, :2] / exact[:, 2:]
        errors.append(np.abs(pts @ A.T - exact).max())
        half_errors.append(np.abs(pts @ B.T - exact).max())
        speeds.append(np.abs(exact - pts[:, :2]).max())
    assert auto.downscale == 4 and half.downscale == 2
    assert max(speeds) > 15  # ~2.5x the 768-wide scene's turn in pixels
    assert np.median(errors) <= np.median(half_errors) + 0.25 and max(errors) < 3.0 * 2.5


def test_an_exported_moving_camera_keeps_its_poses_and_its_exact_image_motion(panning):
    src = SyntheticSource("panning")
    seq = MOTSequence(panning)
    assert seq.info.camera_moves and seq.info.camera is not None
    frames = {f.index: f for f in seq.frames() if f.index in (1, 15, 40)}
    live = {f.index: f for f in src.frames() if f.index in (1, 15, 40)}
    for k in (15, 40):
        np.testing.assert_allclose(frames[k].camera_to_world, live[k].camera_to_world, atol=1e-8)
        np.testing.assert_allclose(frames[k].image_motion, src.exact_image_motion(k), atol=1e-5)
    np.testing.assert_allclose(frames[1].image_motion, np.eye(3)[:2])


def test_camera_poses_take_the_cameras_turning_out_of_peoples_motion():
    """Four people stand still while the camera swings; given the poses, the tracker sees them standing."""
    from tracker import make_tracker
    from tracker.view import CameraPose, View

    K = np.array([[1000.0, 0, 640], [0, 1000.0, 360], [0, 0, 1]])
    people = np.array([[-2.0, 0.8, 8.0], [0.3, 0.8, 12.0], [2.5, 0.8, 9.0], [-0.8, 0.8, 15.0]])

    def run(told: bool) -> tuple[int, dict[int, set[int]]]:
        t, births, took = make_tracker("depth", frame_rate=10.0), 0, {}
        for k in range(60):
            a = np.radians(6 * np.sin(2 * np.pi * k / 10))
            T = np.eye(4)
            T[:3, :3] = [[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]]
            cam = people @ T[:3, :3]
            uv = cam[:, :2] / cam[:, 2:] @ K[:2, :2].T + K[:2, 2]
            h = 1700 / cam[:, 2]
            d = np.column_stack([uv[:, 0] - 0.2 * h, uv[:, 1] - h / 2, cam[:, 2] - 0.2, uv[:, 0] + 0.2 * h, uv[:, 1] + h / 2, cam[:, 2] + 0.2, np.full(4, 0.9)])
            rec = t.step(d, view=View(camera=CameraPose(K, T if told else np.eye(4))))
            births += len(rec.births)
            for tid, det in zip(rec.output_ids.tolist(), rec.output_det_indices.tolist()):
                took.setdefault(tid, set()).add(det)
        return births, took

    births, took = run(True)
    assert births == 4 and sorted(map(sorted, took.values())) == [[0], [1], [2], [3]]
    births, took = run(False)
    assert births > 8


def test_a_moving_camera_is_drawn_where_it_stands_with_its_path(panning, tmp_path):
    from sort3d_viz.recording import layout as L
    from sort3d_viz.recording.readback import component_by_frame, entity_paths

    out = tmp_path / "pan.rrd"
    r = runner.invoke(app, ["run", str(panning), "-o", str(out), "--no-images", "--no-depth"])
    assert r.exit_code == 0, r.output
    rotations = component_by_frame(out, L.CAMERA, "Transform3D:mat3x3")
    src = SyntheticSource("panning")
    np.testing.assert_allclose(np.reshape(rotations[40], (3, 3), order="F"), src.camera_to_world(40)[:3, :3], atol=1e-6)  # Rerun stores columns
    assert f"/{L.CAMERA_PATH}" in entity_paths(out)


def test_kitti_poses_put_tracks_in_a_world_that_stays_put(shared):
    root = shared("data", "KITTI", "tracking", "training")
    seq = KittiSequence(root, "0013")
    assert seq.info.camera_moves
    frames = list(seq.frames())
    assert frames[0].camera_to_world is not None and not np.allclose(frames[-1].camera_to_world, frames[0].camera_to_world)
    p = plan(seq, "depth", {})
    with_poses = run_tracker(seq, p.tracker, [], p.depth)
    seq_still = KittiSequence(root, "0013")
    seq_still._poses = None
    q = plan(seq_still, "depth", {})
    without = run_tracker(seq_still, q.tracker, [], q.depth)
    assert with_poses.id_switches < without.id_switches


def test_the_ground_warp_moves_feet_with_the_image_and_turns_their_covariance_by_its_jacobian():
    """The depth tracker carries ground positions along the image motion (UCMCTrack's warp): each foot point
    lands where the moved pixel meets the ground, and P becomes T P T^T, T the identity but the warp's
    Jacobian on positions and velocities (the tracker works the product on those rows alone)."""
    from sort3d_viz.camera import PinholeCamera
    from tracker import make_tracker
    from tracker.view import View

    model = make_tracker("depth", position="ground").model  # as a run with a ground plane makes it
    g = PinholeCamera.looking_at_ground(1920, 1080, focal=1300.0, height_m=6.0, pitch_deg=12.0).ground_plane()
    c, s_ = np.cos(0.02), np.sin(0.02)
    motion = np.array([[c, -s_, 14.0], [s_, c, -6.0]])
    rng = np.random.default_rng(3)
    n, d = 4, model.motion.dim_x
    x = rng.normal(size=(n, d))
    x[:, 0:2] = [[700, 800], [1200, 760], [300, 900], [1000, 1000]]
    x[:, 2:4] = [[40, 100], [30, 80], [50, 120], [45, 110]]
    feet, _, ok = g.locate(x[:, 0], x[:, 1] + x[:, 3] / 2, np.zeros((n, 2, 2)))
    assert ok.all()
    x[:, model._m] = feet
    root = rng.normal(size=(n, d, d))
    P = root @ np.swapaxes(root, 1, 2) + np.eye(d)  # located: a small position variance
    x2, P2 = model.compensate(x, P, View(ground=g, image_motion=motion))
    uv, _ = g.project(feet)
    moved = uv @ motion[:, :2].T + motion[:, 2]
    np.testing.assert_allclose(g.project(x2[:, model._m])[0], moved, atol=1e-6)
    for i in range(n):
        J = np.linalg.inv(g.project_jacobian(x2[i:i + 1, model._m])[0]) @ motion[:, :2] @ g.project_jacobian(feet[i:i + 1])[0]
        T = np.eye(d)
        T[model._m, model._m] = J
        T[model._vm, model._vm] = J
        Pi = T @ _image_turned(model, P[i], motion) @ T.T
        np.testing.assert_allclose(P2[i], Pi, rtol=1e-12, atol=1e-12)


def _image_turned(model, P: np.ndarray, motion: np.ndarray) -> np.ndarray:
    """The image part of the compensation, before the ground warp: centre and its velocity turn, sizes scale."""
    A = motion[:, :2]
    scale = np.sqrt(abs(np.linalg.det(A)))
    T = np.eye(model.motion.dim_x)
    for base in (0, model.dim_z):
        T[base:base + 2, base:base + 2] = A
        T[base + 2, base + 2] = T[base + 3, base + 3] = scale
    return T @ P @ T.T
