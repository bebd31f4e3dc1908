"""Stereo marker perception on synthetic images with known answers."""

import math

import numpy as np
import pytest

from handwalk.vision.camera import PinholeCamera
from handwalk.vision.markers import find_blobs, label_hand_and_target, match_stereo, segment_colour
from handwalk.vision.triangulation import nearest_point_to_rays, triangulate_stereo

CAMERA = PinholeCamera.from_fov(320, 240, math.radians(60.0))
BASELINE = 0.065
# The right camera sits BASELINE to the right of the left one (+x in C).
X_LR = np.eye(4)
X_LR[0, 3] = BASELINE
MARKER = (255, 0, 200)
MARKER_RADIUS = 0.02


def _render(points_L, camera=CAMERA, X_LC=np.eye(4), radius=MARKER_RADIUS, background=(90, 110, 90)):
    """An image of spheres of ``radius`` at ``points_L`` seen by a camera at
    X_LC: a pixel is marker-coloured where its ray passes within ``radius``
    of a sphere's centre (the exact silhouette), shaded by the ray's depth
    into the sphere as a lit ball would be."""
    v, u = np.mgrid[0 : camera.height, 0 : camera.width]
    d = camera.ray(np.stack([u, v], axis=-1).astype(float))  # (H, W, 3) in C
    img = np.empty((camera.height, camera.width, 3))
    img[:] = background
    R, p = X_LC[:3, :3], X_LC[:3, 3]
    for c_L in np.atleast_2d(points_L):
        c = R.T @ (c_L - p)
        along = d @ c
        miss2 = c @ c - along**2
        inside = (miss2 < radius**2) & (along > 0)
        shade = np.sqrt(np.clip(1.0 - miss2 / radius**2, 0.0, 1.0))
        img[inside] = (0.4 + 0.6 * shade[inside, None]) * np.asarray(MARKER, float)
    return img.astype(np.uint8)


def test_projection_and_ray_round_trip():
    """project and ray are inverses: a point projected to a pixel lies on
    that pixel's ray (to rounding), for seeded random points in view."""
    rng = np.random.default_rng(1)
    p = np.column_stack([rng.uniform(-0.4, 0.4, 50), rng.uniform(-0.3, 0.3, 50), rng.uniform(0.5, 2.0, 50)])
    d = CAMERA.ray(CAMERA.project(p))
    np.testing.assert_allclose(d, p / np.linalg.norm(p, axis=1, keepdims=True), atol=1e-12)


def test_principal_point_and_focal_length_follow_drakes_camera_info():
    from pydrake.systems.sensors import CameraInfo

    info = CameraInfo(320, 240, math.radians(60.0))
    assert (CAMERA.fx, CAMERA.cx, CAMERA.cy) == pytest.approx((info.focal_x(), info.center_x(), info.center_y()))


def test_exact_pixels_triangulate_to_the_point():
    """Noise-free pixels of a point recover it to rounding, whatever the
    rig's relative rotation (here a 5° toe-in)."""
    rng = np.random.default_rng(2)
    c, s = math.cos(math.radians(5)), math.sin(math.radians(5))
    X = np.eye(4)
    X[:3, :3] = [[c, 0, -s], [0, 1, 0], [s, 0, c]]
    X[0, 3] = BASELINE
    for _ in range(20):
        p = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.2, 0.2), rng.uniform(0.6, 1.6)])
        p_R = X[:3, :3].T @ (p - X[:3, 3])
        est, miss = triangulate_stereo(CAMERA.project(p), CAMERA.project(p_R), CAMERA, X)
        np.testing.assert_allclose(est, p, atol=1e-9)
        assert miss < 1e-9


def test_parallel_rays_are_refused():
    with pytest.raises(ValueError):
        nearest_point_to_rays(np.array([[0, 0, 0], [1, 0, 0.0]]), np.array([[0, 0, 1], [0, 0, 1.0]]))


def test_segmentation_keeps_the_shaded_marker_and_drops_the_background():
    img = _render([[0.0, 0.0, 1.0]])
    mask = segment_colour(img, MARKER)
    # The silhouette of a 2 cm ball at 1 m: radius f r / z pixels.
    r_px = CAMERA.fx * MARKER_RADIUS / 1.0
    assert abs(mask.sum() - math.pi * r_px**2) < 2.0 * math.pi * r_px + 4  # one perimeter of pixels
    assert not segment_colour(np.full((10, 10, 3), (90, 110, 90), np.uint8), MARKER).any()


def test_blob_centroid_is_the_projected_centre():
    """The centroid of a digitized ball lies within a quarter pixel of the
    projection of its centre: the digitization error of a disc of radius r
    pixels averages out over its ~π r² pixels."""
    rng = np.random.default_rng(3)
    for _ in range(10):
        p = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.2, 0.2), rng.uniform(0.7, 1.5)])
        blobs = find_blobs(segment_colour(_render([p]), MARKER))
        assert len(blobs) == 1
        uv = CAMERA.project(p)
        assert math.hypot(blobs[0].u - uv[0], blobs[0].v - uv[1]) < 0.25


@pytest.mark.parametrize("seed", range(4))
def test_rendered_stereo_pair_triangulates_within_the_disparity_bound(seed):
    """Two same-coloured markers rendered in both images are matched and
    triangulated. The error bound is the stereo error propagation of a
    quarter-pixel centroid error in each image: depth z² (2 × 0.25 px) /
    (f b), and across the image z (0.25 px) / f plus the depth error's
    share along the ray."""
    rng = np.random.default_rng(10 + seed)
    pts = np.array([[rng.uniform(-0.25, 0.0), rng.uniform(-0.15, 0.15), rng.uniform(0.7, 1.5)],
                    [rng.uniform(0.05, 0.3), rng.uniform(-0.15, 0.15), rng.uniform(0.7, 1.5)]])
    left = find_blobs(segment_colour(_render(pts), MARKER))
    right = find_blobs(segment_colour(_render(pts, X_LC=X_LR), MARKER))
    found = match_stereo(left, right, CAMERA, X_LR)
    assert len(found) == 2
    for p in pts:
        est = min(found, key=lambda s: np.linalg.norm(s.p_LM - p)).p_LM
        z = p[2]
        depth_bound = z**2 * 0.5 / (CAMERA.fx * BASELINE)
        lateral_bound = z * 0.25 / CAMERA.fx + depth_bound * np.linalg.norm(p[:2]) / z
        assert abs(est[2] - z) < depth_bound
        assert np.linalg.norm(est[:2] - p[:2]) < lateral_bound + 1e-4


def test_markers_on_one_image_row_are_paired_correctly():
    """Two markers at the same height and depth lie on one epipolar line, so
    either pairing meets the epipolar constraint; the crossed pairing puts
    one point behind the rig, and is refused."""
    pts = np.array([[-0.12, 0.02, 1.1], [0.1, 0.02, 1.1]])
    left = find_blobs(segment_colour(_render(pts), MARKER))
    right = find_blobs(segment_colour(_render(pts, X_LC=X_LR), MARKER))
    found = match_stereo(left, right, CAMERA, X_LR)
    assert len(found) == 2
    for p in pts:
        assert min(np.linalg.norm(s.p_LM - p) for s in found) < 0.02


def test_hand_and_target_are_told_apart_by_the_predicted_hand():
    """Same colour, two markers: the one near the kinematic prediction is the
    hand, even when the prediction is 5 cm off."""
    pts = np.array([[-0.1, 0.05, 1.0], [0.15, 0.0, 1.2]])
    left = find_blobs(segment_colour(_render(pts), MARKER))
    right = find_blobs(segment_colour(_render(pts, X_LC=X_LR), MARKER))
    found = match_stereo(left, right, CAMERA, X_LR)
    for hand_index in (0, 1):
        prediction = pts[hand_index] + [0.03, -0.04, 0.0]
        hand, target = label_hand_and_target(found, prediction)
        assert np.linalg.norm(hand.p_LM - pts[hand_index]) < 0.02
        assert np.linalg.norm(target.p_LM - pts[1 - hand_index]) < 0.02
    hand, target = label_hand_and_target(found, np.array([1.0, 1.0, 1.0]))
    assert hand is None and target is not None


def test_servo_velocity_points_at_the_grasp_position_in_world():
    """The velocity is k × (target + offset − hand) turned into world, and
    saturated; a camera yawed by 90° turns a camera-frame error by 90°."""
    from handwalk.vision.servo import servo_error_m, servo_velocity

    R_WC = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    p_CH, p_CT = np.array([0.0, 0.0, 0.5]), np.array([0.02, 0.0, 0.5])
    v = servo_velocity(p_CH, p_CT, R_WC, np.zeros(3), gain_per_s=2.0, max_speed_m_s=1.0)
    np.testing.assert_allclose(v, [0.0, 0.04, 0.0], atol=1e-15)
    offset_W = np.array([0.0, -0.02, 0.0])  # exactly cancels the error
    assert servo_error_m(p_CH, p_CT, R_WC, offset_W) == pytest.approx(0.0, abs=1e-15)
    far = servo_velocity(p_CH, p_CT + [1.0, 0, 0], R_WC, np.zeros(3), gain_per_s=2.0, max_speed_m_s=0.1)
    assert np.linalg.norm(far) == pytest.approx(0.1)



def test_neck_angles_point_the_head_at_the_point():
    """A point straight ahead at the tilt axis's height needs no pan or tilt;
    one 45° to the left and 45° below needs pan +45° and tilt +45°; limits
    clip."""
    from handwalk.model import spec
    from handwalk.vision.head_pointing import neck_angles_toward, rate_limited

    h = spec.NECK_Z + spec.NECK_TILT_Z
    assert neck_angles_toward([1.0, 0.0, h]) == pytest.approx((0.0, 0.0))
    d = 0.7
    pan, tilt = neck_angles_toward([d, d, h - d * math.sqrt(2)])
    assert (pan, tilt) == pytest.approx((math.pi / 4, math.pi / 4))
    assert neck_angles_toward([0.1, 0.0, h - 5.0])[1] == spec.JOINT_BY_NAME["neck_tilt"].upper
    assert rate_limited(0.0, 1.0, 0.1) == pytest.approx(0.1) and rate_limited(0.0, -0.05, 0.1) == -0.05


@pytest.mark.parametrize("side", ["l", "r"])
def test_neck_aims_at_the_encoders_hand_when_its_marker_is_stale(side):
    """With the target fresh and the hand marker stale (out of view), the
    neck's aim is the mean of the angles toward the target and toward the
    hand marker where the encoders put it (p_TM through the arm chain), not
    toward the target alone; with the hand fresh it is the seen point's. The
    neck moves at its rate limit toward that aim, so one step shows the
    aim's direction and a long run reaches it."""
    from pydrake.systems.analysis import Simulator

    from handwalk.model import robot as robot_model
    from handwalk.systems.head_pointing import NeckPointing
    from handwalk.vision.head_geometry import hand_marker_in_torso
    from handwalk.vision.head_pointing import neck_angles_toward

    rng = np.random.default_rng(7)
    joints = np.asarray(robot_model.nominal_joint_angles(), dtype=float)
    joints = joints + rng.uniform(-0.2, 0.2, joints.shape)
    target_T = np.array([1.0, -0.25, 0.1])
    seen_hand_T = np.array([0.4, -0.2, -0.1])
    p_TM = hand_marker_in_torso(joints, side)
    for hand_age, hand_aim in ((math.inf, p_TM), (0.01, seen_hand_T)):
        system = NeckPointing((0.0, 0.0), side=side)
        context = system.CreateDefaultContext()
        system.GetInputPort("markers").FixValue(context, [0.0] * 6 + [hand_age, 0.01])
        system.GetInputPort("markers_in_torso").FixValue(context, [*seen_hand_T, *target_T])
        system.GetInputPort("joint_positions").FixValue(context, joints)
        simulator = Simulator(system, context)
        simulator.AdvanceTo(5.0)
        aims = [neck_angles_toward(hand_aim), neck_angles_toward(target_T)]
        expected = (0.5 * (aims[0][0] + aims[1][0]), 0.5 * (aims[0][1] + aims[1][1]))
        neck = system.GetOutputPort("neck").Eval(context)
        assert tuple(neck[:2]) == pytest.approx(expected, abs=1e-12), (hand_age, neck)
        alone = neck_angles_toward(target_T)
        assert abs(neck[1] - alone[1]) > 0.05  # the hand keeps the head lower than the target alone
