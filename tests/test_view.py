"""The tracker's geometry: ground plane and camera pose, their Jacobians, and the motion builder's noise."""

import numpy as np
import pytest

from sort3d_viz.camera import PinholeCamera
from tracker.motion import acceleration_block, constant_velocity
from tracker.view import CameraPose, GroundPlane, View


@pytest.fixture
def camera() -> PinholeCamera:
    return PinholeCamera.looking_at_ground(1920, 1080, focal=1300.0, height_m=6.0, pitch_deg=12.0)


def _numeric_jacobian(f, x, eps=1e-6):
    cols = []
    for k in range(len(x)):
        d = np.zeros(len(x))
        d[k] = eps
        cols.append((f(x + d) - f(x - d)) / (2 * eps))
    return np.stack(cols, axis=1)


def test_ground_plane_locates_feet_where_the_camera_sees_them(camera):
    g = camera.ground_plane()
    feet = np.array([[-3.0, 8.0], [0.5, 15.0], [4.0, 30.0]])
    world = np.column_stack([feet, np.zeros(3)])
    uv = camera.project(camera.world_to_camera(world))
    xy, cov, ok = g.locate(uv[:, 0], uv[:, 1], np.repeat(np.eye(2)[None], 3, axis=0))
    assert ok.all()
    np.testing.assert_allclose(xy, feet, atol=1e-9)
    # its third row is the camera depth, and to_camera gives the camera-frame points themselves
    np.testing.assert_allclose(g.depth(feet), camera.world_to_camera(world)[:, 2], rtol=1e-9)
    pts, _ = g.to_camera(feet, cov)
    np.testing.assert_allclose(pts, camera.world_to_camera(world), atol=1e-9)


def test_pixel_noise_reaches_the_ground_through_the_jacobian(camera):
    """The covariance in metres is J S J^T with J the derivative of the inverse homography (UCMCTrack's mapping)."""
    g = camera.ground_plane()
    u, v = np.array([700.0, 1500.0]), np.array([900.0, 620.0])
    S = np.array([[[9.0, 0.0], [0.0, 4.0]], [[25.0, 3.0], [3.0, 16.0]]])
    _, cov, _ = g.locate(u, v, S)
    for i in range(2):
        J = _numeric_jacobian(lambda p: g.locate(p[:1], p[1:], np.zeros((1, 2, 2)))[0][0], np.array([u[i], v[i]]))
        np.testing.assert_allclose(cov[i], J @ S[i] @ J.T, rtol=1e-5)
        # and the projection's Jacobian is its inverse
        xy = g.locate(u[i:i + 1], v[i:i + 1], S[i:i + 1])[0]
        np.testing.assert_allclose(g.project_jacobian(xy)[0] @ J, np.eye(2), atol=1e-6)
    # a far person's ground position is far more uncertain than a near one's, along the viewing ray
    assert np.linalg.det(cov[1]) > 10 * np.linalg.det(cov[0])


def test_feet_above_the_horizon_are_not_on_the_ground(camera):
    g = camera.ground_plane()
    xy, cov, ok = g.locate(np.array([960.0]), np.array([10.0]), np.eye(2)[None])
    assert not ok[0] and np.isnan(xy).all() and np.isnan(cov).all()


def test_the_shortcuts_give_what_the_full_calls_give_bit_for_bit(camera):
    """locate_points and project_with_jacobian (the ground warp's) against locate, project and project_jacobian."""
    g = camera.ground_plane()
    u, v = np.array([700.0, 1500.0, 960.0, 100.0]), np.array([900.0, 620.0, 10.0, 1070.0])  # one above the horizon
    xy, _, ok = g.locate(u, v, np.zeros((4, 2, 2)))
    xy2, ok2 = g.locate_points(u, v)
    assert np.array_equal(xy, xy2, equal_nan=True) and np.array_equal(ok, ok2) and ok.tolist() == [True, True, False, True]
    feet = xy[ok]
    uv, depth, J = g.project_with_jacobian(feet)
    uv_ref, depth_ref = g.project(feet)
    assert np.array_equal(uv, uv_ref) and np.array_equal(depth, depth_ref)
    assert np.array_equal(J, g.project_jacobian(feet))


def test_camera_pose_locates_in_the_world_and_projects_back():
    K = np.array([[700.0, 0, 384], [0, 700.0, 288], [0, 0, 1]])
    T = np.eye(4)
    a = np.radians(20)
    T[:3, :3] = [[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]]
    T[:3, 3] = [2.0, -1.0, 5.0]
    cam = CameraPose(K, T)
    u, v, d = np.array([100.0, 500.0]), np.array([200.0, 300.0]), np.array([6.0, 14.0])
    xyz, cov, ok = cam.locate(u, v, d, np.full(2, 4.0), np.full(2, 4.0), np.full(2, 0.25))
    uv, depth = cam.project(xyz)
    np.testing.assert_allclose(uv, np.column_stack([u, v]), atol=1e-9)
    np.testing.assert_allclose(depth, d, atol=1e-9)
    J = _numeric_jacobian(lambda p: cam.locate(p[:1], p[1:2], p[2:], np.zeros(1), np.zeros(1), np.zeros(1))[0][0], np.array([u[1], v[1], d[1]]))
    np.testing.assert_allclose(cov[1], J @ np.diag([4.0, 4.0, 0.25]) @ J.T, rtol=1e-5)
    local, _ = cam.to_camera(xyz, cov)
    np.testing.assert_allclose(local[:, 2], d, atol=1e-9)


def test_views_refuse_malformed_geometry():
    with pytest.raises(ValueError, match="3x3"):
        GroundPlane(np.eye(2))
    with pytest.raises(ValueError, match="invertible"):
        GroundPlane(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="camera intrinsics"):
        CameraPose(np.full((3, 3), np.nan))
    with pytest.raises(ValueError, match="image motion"):
        View(image_motion=np.eye(3))


def test_white_noise_acceleration_spreads_one_variance_over_position_and_velocity():
    m = constant_velocity(["u", "x"], ["u", "x"], measurement_var={"u": 1, "x": 1}, process_var={"u": 2, "vu": 3},
                          initial_var={k: 1 for k in ("u", "x", "vu", "vx")}, acceleration_var={"x": 4.0}, dt=0.5)
    i, j = m.index("x"), m.index("vx")
    np.testing.assert_allclose(m.Q[np.ix_([i, j], [i, j])], 4.0 * np.outer([0.125, 0.5], [0.125, 0.5]))
    assert m.Q[m.index("u"), m.index("u")] == 2 and m.Q[i, m.index("u")] == 0
    np.testing.assert_allclose(acceleration_block(np.array([1.0, 2.0]))[1], 2.0 * np.array([[0.25, 0.5], [0.5, 1.0]]))
    with pytest.raises(ValueError, match="do not move"):
        constant_velocity(["u"], [], measurement_var={"u": 1}, process_var={"u": 1}, initial_var={"u": 1}, acceleration_var={"u": 1})
