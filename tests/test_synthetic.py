"""The synthetic scenes: deterministic, exact depth, occlusion where the scenario says."""

import numpy as np

from sort3d_viz.sources.synthetic import SyntheticSource


def test_same_seed_same_scene_other_seed_other_detections():
    a = [f.detections for f in SyntheticSource("crowd", seed=4).frames()]
    b = [f.detections for f in SyntheticSource("crowd", seed=4).frames()]
    c = [f.detections for f in SyntheticSource("crowd", seed=5).frames()]
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not all(x.shape == y.shape and np.allclose(x, y) for x, y in zip(a, c))


def test_depth_is_exact_on_the_ground_and_on_people():
    src = SyntheticSource("crossing")
    cam = src.info.camera
    frame = next(f for f in src.frames() if f.index == 10)
    # Ground pixel: the ray hits the plane z=0 at camera depth t, analytically.
    u, v = 100.5, 560.5
    ray = cam.pixel_rays_world(np.array(u), np.array(v))
    t = -cam.centre[2] / ray[2]
    assert abs(frame.depth[int(v), int(u)] - t) < 1e-4
    # A visible person's torso centre: the depth of their camera-facing plane, near their centre depth.
    i = int(np.flatnonzero(frame.truth.ids == 1)[0])
    box = frame.truth.boxes[i]
    cu, cv = (box[0] + box[2]) / 2, box[1] + 0.4 * (box[3] - box[1])
    assert abs(frame.depth[int(cv), int(cu)] - frame.truth.centres_cam[i, 2]) < 0.3


def test_crossing_hides_the_far_person_behind_the_near_one():
    vis = {}
    for f in SyntheticSource("crossing").frames():
        for i, v in zip(f.truth.ids, f.truth.visibility):
            vis.setdefault(int(i), {})[f.index] = v
    hidden = [k for k, v in vis[2].items() if v < 0.2]
    assert len(hidden) >= 10  # hidden for at least a second at 10 fps
    assert all(vis[1][k] > 0.9 for k in hidden if k in vis[1])  # by person 1, who stays in view
