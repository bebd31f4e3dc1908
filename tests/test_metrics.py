"""Run metrics (handwalk.scenarios.metrics) and the model-error knobs."""

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

from handwalk.kinematics.rotations import rot_x
from handwalk.model import spec
from handwalk.model.plant import ModelError, add_simulated_robot, apply_mass_error
from handwalk.scenarios import metrics as M


def test_error_stats_separate_bias_from_oscillation():
    """A constant 1 mm offset has RMS 1 mm and no peak-to-peak width; a ±2 mm
    oscillation on one axis has a 4 mm width."""
    t = np.linspace(0.0, 2.0, 2001)
    cmd = np.column_stack([np.sin(t), np.zeros_like(t), np.ones_like(t)])  # a moving command
    bias = cmd + np.array([0.001, 0.0, 0.0])
    e = M.error_stats_mm(cmd, bias)
    assert e["rms"] == pytest.approx(1.0) and e["max"] == pytest.approx(1.0)
    assert e["p2p"] == pytest.approx(0.0, abs=1e-9)
    wobble = cmd + np.column_stack([np.zeros_like(t), 0.002 * np.sin(20 * t), np.zeros_like(t)])
    assert M.error_stats_mm(cmd, wobble)["p2p"] == pytest.approx(4.0, rel=1e-3)


def test_fall_detection_from_height_tilt_and_contact():
    N = 10
    upright = np.broadcast_to(np.eye(3), (N, 3, 3))
    p = np.tile([0.0, 0.0, 0.68], (N, 1))
    none = np.zeros(N)
    assert M.fall_detected(upright, p, none)[0] is False
    low = p.copy()
    low[6:, 2] = 0.3
    assert M.fall_detected(upright, low, none) == (True, 6)
    tilted = upright.copy()
    tilted[4:] = rot_x(np.radians(50.0))
    assert M.fall_detected(tilted, p, none) == (True, 4)
    knee_down = none.copy()
    knee_down[3] = 1.0
    assert M.fall_detected(upright, p, knee_down)[0] is True


def test_mass_error_scales_and_shifts_the_simulated_robot_only():
    """apply_mass_error writes into the plant context: total mass scales,
    every CoM shifts by the offset, and a torso payload adds its mass."""
    builder = DiagramBuilder()
    robot = add_simulated_robot(builder)
    plant = robot.plant
    ctx = plant.CreateDefaultContext()
    m0 = plant.CalcTotalMass(ctx)
    com0 = plant.CalcCenterOfMassPositionInWorld(ctx)
    err = ModelError(mass_scale=1.1, com_offset=[0.02, 0.0, 0.0], torso_mass_kg=5.0, torso_com_offset=[0.1, 0.0, 0.2])
    apply_mass_error(plant, ctx, robot.model, err)
    assert plant.CalcTotalMass(ctx) == pytest.approx(1.1 * m0 + 5.0)
    com = plant.CalcCenterOfMassPositionInWorld(ctx)
    # At the zero posture every link frame is parallel to the world.
    expected = (1.1 * m0 * (com0 + [0.02, 0.0, 0.0]) + 5.0 * np.array([0.1, 0.0, 0.2])) / (1.1 * m0 + 5.0)
    np.testing.assert_allclose(com, expected, atol=1e-9)
    assert plant.CalcTotalMass(plant.CreateDefaultContext()) == pytest.approx(spec.total_mass())


# ---------------------------------------------------------------------------
# Ground-truth touchdowns, landing, slip and ZMP tracking
# ---------------------------------------------------------------------------

DT = 1e-3


def _load_profile(segments):
    """fz (N) per 1 ms sample from (duration s, left N, right N) segments."""
    rows = []
    for duration, fl, fr in segments:
        rows += [(fl, fr)] * int(round(duration / DT))
    fz = np.array(rows, dtype=float)
    return np.arange(len(fz)) * DT, fz


def test_touchdowns_count_every_landing_after_a_real_swing_and_no_bounce():
    """A hand-made contact log: the right foot swings 0.4 s and lands (one
    touchdown), bounces off for 5 ms (not a touchdown), the left foot swings
    and lands (two), then the right foot stumbles: it lifts for 60 ms, lands,
    lifts again 50 ms and lands again (two more: an unplanned landing is a
    touchdown). A foot that only unloads to 5 N without leaving the ground
    (the monitor's fz stays above its 1 N point threshold) never counts."""
    t, fz = _load_profile([
        (0.5, 280, 280),
        (0.4, 560, 0),      # right swing
        (0.05, 300, 260),   # right lands at 0.9 s
        (0.005, 560, 0),    # a 5 ms bounce
        (0.3, 290, 270),
        (0.4, 0, 560),      # left swing, lands at 1.655 s
        (0.3, 280, 280),
        (0.3, 280, 5.0),    # right unloads, stays on the ground
        (0.2, 280, 280),
        (0.06, 560, 0),     # stumble: right lifts 60 ms ...
        (0.02, 300, 260),   # ... lands (2.515 s) ...
        (0.05, 560, 0),     # ... lifts 50 ms ...
        (0.3, 280, 280),    # ... and lands again (2.585 s)
    ])
    events = M.ground_truth_touchdowns(t, fz)
    assert [foot for _, foot in events] == [1, 0, 1, 1]
    np.testing.assert_allclose([t[n] for n, _ in events], [0.9, 1.655, 2.515, 2.585], atol=1e-9)
    # A debounce longer than the stumble's lifts keeps only the real swings.
    assert len(M.ground_truth_touchdowns(t, fz, debounce_s=0.07)) == 2
    with pytest.raises(ValueError):
        M.ground_truth_touchdowns(t, fz[:, :1])
    with pytest.raises(ValueError):
        M.ground_truth_touchdowns(t, fz, debounce_s=0.0)


def test_a_landing_counts_once_its_load_passes_the_support_threshold():
    """A foot landing slowly (1 → 10 N over 20 ms, then 300 N) touches down
    at the first sample above FOOT_SUPPORT_N, not before."""
    t, fz = _load_profile([(0.2, 280, 280), (0.3, 560, 0), (0.02, 555, 5.0), (0.2, 280, 280)])
    (n, foot), = M.ground_truth_touchdowns(t, fz)
    assert foot == 1 and t[n] == pytest.approx(0.52)


def _feet_on_ground(n, left, right=None):
    """Foot link poses R_WL (n, 2, 3, 3), p_WL (n, 2, 3) and each foot's CoP
    (n, 2, 2) for feet whose sole planes lie on z = 0, flat and still at y =
    ±0.09, their CoPs at the sole centres; ``left`` / ``right`` (functions of
    the sample's fraction s ∈ [0, 1]) give a foot's (R_WL, p_WL, p_WCoP.xy)
    instead."""
    R = np.tile(np.eye(3), (n, 2, 1, 1))
    p = np.zeros((n, 2, 3))
    cop = np.zeros((n, 2, 2))
    for k, (y, motion) in enumerate(((0.09, left), (-0.09, right))):
        p[:, k] = [0.0, y, spec.FT_TO_SOLE]
        cop[:, k] = [spec.FOOT_FORWARD, y]
        if motion is not None:
            for i, s in enumerate(np.linspace(0.0, 1.0, n)):
                R[i, k], p[i, k], cop[i, k] = motion(s)
    return R, p, cop


def _rolled_about(point_L, R_WL_end, slide=(0.0, 0.0)):
    """A left foot standing flat at y = 0.09 that turns to ``R_WL_end`` about
    its sole point ``point_L`` (foot link frame), which stays where it was
    plus ``slide`` × s (m, world x, y), its CoP on that point: s -> (R_WL,
    p_WL, p_WCoP.xy)."""
    from scipy.spatial.transform import Rotation, Slerp

    p0 = np.array([0.0, 0.09, spec.FT_TO_SOLE])
    c_W0 = p0 + point_L
    turn = Slerp([0.0, 1.0], Rotation.from_matrix([np.eye(3), R_WL_end]))

    def motion(s):
        R = turn(s).as_matrix()
        c_W = c_W0 + s * np.array([*slide, 0.0])
        return R, c_W - R @ point_L, c_W[:2]

    return motion


def test_a_sliding_sole_slips_and_a_swing_does_not():
    """A loaded left sole drifting 3 mm in x and 4 mm in y, its CoP with it,
    has slipped 5 mm; the right foot moving 0.3 m while unloaded (a swing) is
    no slip; its landing error is its distance to the nearest-in-time
    planned footprint of the same side."""
    from handwalk.walking.gait import Footprint

    t, fz = _load_profile([(0.2, 280, 280), (0.4, 560, 0), (0.2, 280, 280)])
    n = len(t)
    R, p_WL, cop = _feet_on_ground(n, None)
    drift = np.column_stack([np.linspace(0.0, 0.003, n), np.linspace(0.0, 0.004, n)])
    p_WL[:, 0, :2] += drift
    cop[:, 0] += drift
    swing = np.clip((t - 0.2) / 0.4, 0.0, 1.0)
    p_WL[:, 1, 0] = 0.3 * swing
    assert M.largest_slip_m(fz, cop, R, p_WL) == pytest.approx(0.005, rel=1e-9)
    p_WS = p_WL - np.array([0.0, 0.0, spec.FT_TO_SOLE])
    events = M.ground_truth_touchdowns(t, fz)
    planned = [Footprint("r", 0.305, -0.09, 0.0, 0.2, 0.6), Footprint("r", 0.6, -0.08, 0.0, 1.0, 1.4),
               Footprint("l", 0.3, -0.09, 0.0, 0.2, 0.6)]
    np.testing.assert_allclose(M.landing_errors_m(events, t, p_WS, planned), [0.005], atol=1e-12)


@pytest.mark.parametrize("where", ["toe edge", "heel edge", "outer edge", "toe corner"])
def test_a_foot_rolling_on_its_edge_has_not_slipped(where):
    """A loaded foot that rocks 5° onto an edge or corner of its sole and
    spins 4° about it, its CoP on that point (what a pushed stance foot
    does), moves its sole origin by 4-10 mm but slides nothing (to
    rounding); the same roll with the contact point carried 4 mm sideways
    has slipped 4 mm."""
    hx, hy, h = spec.FOOT_LENGTH / 2, spec.FOOT_WIDTH / 2, spec.FT_TO_SOLE
    point_L, axis = {
        "toe edge": ((spec.FOOT_FORWARD + hx, 0.0, -h), (0.0, 1.0, 0.0)),
        "heel edge": ((spec.FOOT_FORWARD - hx, 0.0, -h), (0.0, -1.0, 0.0)),
        "outer edge": ((spec.FOOT_FORWARD, hy, -h), (-1.0, 0.0, 0.0)),
        "toe corner": ((spec.FOOT_FORWARD + hx, hy, -h), (-1.0, 1.0, 0.0)),
    }[where]
    from scipy.spatial.transform import Rotation

    R_end = (Rotation.from_rotvec([0.0, 0.0, np.radians(4.0)])
             * Rotation.from_rotvec(np.radians(5.0) * np.array(axis) / np.linalg.norm(axis))).as_matrix()
    t, fz = _load_profile([(0.5, 560, 0)])
    point_L = np.array(point_L)
    R, p_WL, cop = _feet_on_ground(len(t), _rolled_about(point_L, R_end))
    origin = p_WL[:, 0] + np.einsum("nij,j->ni", R[:, 0], [0.0, 0.0, -h])
    assert np.linalg.norm(origin[-1, :2] - origin[0, :2]) > 0.004  # what the sole origin's drift counted
    assert M.largest_slip_m(fz, cop, R, p_WL) < 1e-12
    R, p_WL, cop = _feet_on_ground(len(t), _rolled_about(point_L, R_end, slide=(0.0, 0.004)))
    assert M.largest_slip_m(fz, cop, R, p_WL) == pytest.approx(0.004, rel=1e-9)


def test_a_foot_spinning_about_its_cop_or_with_a_travelling_cop_has_not_slipped():
    """A loaded foot that yaws 6° about its CoP 8 cm ahead of the sole centre,
    and a flat foot whose CoP travels from heel to toe: neither slides."""
    t, fz = _load_profile([(0.4, 560, 560)])
    toe = np.array([spec.FOOT_FORWARD + 0.08, 0.0, -spec.FT_TO_SOLE])
    spin = _rolled_about(toe, np.array([[np.cos(0.1), -np.sin(0.1), 0.0], [np.sin(0.1), np.cos(0.1), 0.0],
                                        [0.0, 0.0, 1.0]]))

    def travel(s):
        return np.eye(3), np.array([0.0, -0.09, spec.FT_TO_SOLE]), np.array(
            [spec.FOOT_FORWARD + (s - 0.5) * spec.FOOT_LENGTH, -0.09])

    R, p_WL, cop = _feet_on_ground(len(t), spin, travel)
    assert M.largest_slip_m(fz, cop, R, p_WL) < 1e-12


def test_foot_cops_are_each_foots_own_centre_of_pressure():
    """The monitor's per-foot sums give each foot's CoP; an unloaded foot has none."""
    from handwalk.systems.contact_monitor import FOOT_COLUMN, MONITOR_SIZE

    contact = np.zeros((2, MONITOR_SIZE))
    contact[:, FOOT_COLUMN["l"]: FOOT_COLUMN["l"] + 3] = [200.0, 200.0 * 0.05, 200.0 * 0.1]
    contact[0, FOOT_COLUMN["r"]: FOOT_COLUMN["r"] + 3] = [300.0, 300.0 * -0.02, 300.0 * -0.08]
    cops = M.foot_cops_W(contact)
    np.testing.assert_allclose(cops[:, 0], [[0.05, 0.1], [0.05, 0.1]], rtol=1e-12)
    np.testing.assert_allclose(cops[0, 1], [-0.02, -0.08], rtol=1e-12)
    assert np.isnan(cops[1, 1]).all()


def test_zmp_tracking_splits_single_and_double_support():
    """CoP 3 mm off the desired ZMP in single support and 4 mm off in
    double support: RMS over all is the root mean square of the two, each
    split gives its own, and samples without load are left out."""
    cop = np.array([[0.003, 0.0], [0.0, 0.003], [0.0, 0.004], [np.nan, np.nan]])
    zmp = np.zeros((4, 2))
    feet = np.array([1, 1, 2, 0])
    got = M.zmp_tracking_mm(cop, zmp, feet)
    assert got["single"] == {"rms": pytest.approx(3.0), "max": pytest.approx(3.0)}
    assert got["double"] == {"rms": pytest.approx(4.0), "max": pytest.approx(4.0)}
    assert got["rms"] == pytest.approx(np.sqrt((9 + 9 + 16) / 3)) and got["max"] == pytest.approx(4.0)
    np.testing.assert_array_equal(M.support_feet(np.array([[11.0, 0.0], [50.0, 50.0], [9.0, 0.0]])), [1, 2, 0])
