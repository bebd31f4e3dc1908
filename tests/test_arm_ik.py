"""Arm IK (Eq. 7), its emergency modes (Sec. 5) and the rotation helpers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RotationMatrix

from handwalk.kinematics import chain
from handwalk.kinematics.arm_ik import (
    LINEARIZATION_SIZE,
    ArmIkParams,
    ArmRequest,
    ArmStatus,
    EmergencyMode,
    IkStatus,
    arm_command,
    arm_commands_tick,
    solve_arm_ik,
    solve_arm_ik_batch,
)
from handwalk.kinematics.rotations import exp_so3, is_rotation, log_so3, rot_z, yaw_of
from handwalk.model import robot, spec
from handwalk.model.plant import make_nominal_model

SIDES = spec.SIDES
DT = 1e-3


def _limits(side):
    joints = [spec.JOINT_BY_NAME[f"{side}_{j}"] for j in spec.ARM_JOINTS]
    return np.array([j.lower for j in joints]), np.array([j.upper for j in joints])


def _nominal_arm(side):
    return robot.nominal_joint_angles()[robot.ARM[side]]


def _rotation_error(R_a, R_b):
    return np.linalg.norm(log_so3(R_a @ np.swapaxes(R_b, -1, -2)), axis=-1)


@pytest.fixture(scope="module")
def drake_arm():
    """Drake's kinematics of one arm on the nominal MultibodyPlant, for arm
    angles: R_TH and p_TH of ``{side}_hand_tcp`` in the torso frame T, and
    the 6×7 Jacobian of its spatial velocity in T, [ω; v], expressed in T."""
    from pydrake.multibody.tree import JacobianWrtVariable

    nominal = make_nominal_model()
    plant, model, index = nominal.plant, nominal.model, nominal.index
    ctx = plant.CreateDefaultContext()
    torso = plant.GetFrameByName(spec.ROOT_LINK, model)

    def evaluate(side, q_arm):
        tcp = plant.GetFrameByName(f"{side}_hand_tcp", model)
        q = plant.GetPositions(ctx)
        q[index.q_joint[robot.ARM[side]]] = q_arm
        plant.SetPositions(ctx, q)
        X = plant.CalcRelativeTransform(ctx, torso, tcp)
        J = plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, tcp, np.zeros(3), torso, torso)
        return X.rotation().matrix(), X.translation(), J[:, index.v_joint[robot.ARM[side]]]

    return evaluate


@pytest.fixture(scope="module")
def drake_fk(drake_arm):
    """R_TH and p_TH of ``{side}_hand_tcp`` from Drake's MultibodyPlant, for
    arm angles (:func:`drake_arm` without the Jacobian)."""

    def fk(side, q_arm):
        R_TH, p_TH, _ = drake_arm(side, q_arm)
        return R_TH, p_TH

    return fk


# ---------------------------------------------------------------------------
# Rotation helpers
# ---------------------------------------------------------------------------


def test_log_is_the_inverse_of_exp_up_to_pi():
    """log(exp(w)) = w for angles from 0 to just below π, including the
    branch switch at π/2; at π the axis is recovered up to sign."""
    rng = np.random.default_rng(1)
    axis = rng.normal(size=(4000, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    angle = np.concatenate([rng.uniform(0, np.pi - 1e-6, 3990), [0.0, 1e-12, 1e-7, np.pi / 2, np.pi - 1e-9] * 2])
    w = axis * angle[:, None]
    np.testing.assert_allclose(log_so3(exp_so3(w)), w, atol=1e-8)
    w_pi = log_so3(exp_so3(axis[:50] * np.pi))
    np.testing.assert_allclose(np.abs(np.sum(w_pi * axis[:50], axis=1)), np.pi, atol=1e-12)


def test_log_matches_drake():
    """log_so3 agrees with Drake's angle-axis of the same matrix, over
    seeded random rotations up to π (both branches of the kernel)."""
    rng = np.random.default_rng(2)
    w = rng.normal(size=(300, 3))
    w *= (rng.uniform(0, np.pi, 300) / np.linalg.norm(w, axis=1))[:, None]
    R = exp_so3(w)
    for Ri, wi in zip(R, log_so3(R)):
        aa = RotationMatrix(Ri).ToAngleAxis()
        np.testing.assert_allclose(wi, aa.axis() * aa.angle(), atol=1e-9)


def test_is_rotation_accepts_rotations_and_rejects_reflections_and_skew():
    """is_rotation holds for Drake's rotation matrices of seeded random
    quaternions, and fails for their reflections (det = −1) and for each
    matrix with one entry moved by 10× the tolerance (a row no longer of
    unit length or no longer orthogonal to another)."""
    rng = np.random.default_rng(3)
    tolerance = 1e-6
    for q in rng.normal(size=(200, 4)):
        R = RotationMatrix(Quaternion(q / np.linalg.norm(q))).matrix()
        assert is_rotation(R.ravel().tolist(), tolerance)
        assert not is_rotation((-R).ravel().tolist(), tolerance)
        bent = R.ravel().copy()
        bent[rng.integers(9)] += 10.0 * tolerance
        assert not is_rotation(bent.tolist(), tolerance)


def test_yaw_of_a_yaw_matrix():
    """yaw_of(rot_z(ψ)) = ψ for ψ in (−π, π)."""
    psi = np.linspace(-3.1, 3.1, 51)
    np.testing.assert_allclose(yaw_of(rot_z(psi)), psi, atol=1e-14)


# ---------------------------------------------------------------------------
# Eq. 7 solves
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("side", SIDES)
def test_round_trip_through_drake_fk(side, drake_fk):
    """For 1000 random reachable hand poses (Drake's FK of random angles
    inside the limits), a solve started 0.1 rad (rms per joint) away either
    reports a failure or gives angles whose Drake FK is within 0.1 mm and
    1e-3 rad of the target; and at least 95 % of the solves succeed."""
    lo, hi = _limits(side)
    rng = np.random.default_rng(3)
    q_true = rng.uniform(lo, hi, (1000, 7))
    targets = [drake_fk(side, q) for q in q_true]
    R_TH = np.array([t[0] for t in targets])
    p_TH = np.array([t[1] for t in targets])
    q_start = np.clip(q_true + rng.normal(0.0, 0.1, q_true.shape), lo, hi)

    sol = solve_arm_ik_batch(side, R_TH, p_TH, q_start, ArmIkParams(max_iterations=30))
    assert np.isfinite(sol.q).all()
    assert sol.ok.mean() >= 0.95
    for i in np.flatnonzero(sol.ok):
        R, p = drake_fk(side, sol.q[i])
        assert np.linalg.norm(p - p_TH[i]) < 1e-4
        assert _rotation_error(R, R_TH[i]) < 1e-3
    failed = ~sol.ok
    assert (sol.status[failed] != IkStatus.CONVERGED).all()
    assert np.all((sol.q >= lo) & (sol.q <= hi))


@pytest.mark.parametrize("side", SIDES)
def test_single_sample_matches_batch(side):
    """solve_arm_ik (plain floats) and solve_arm_ik_batch (arrays) take the
    same steps: same angles to 1e-9 rad, same status and iteration count."""
    lo, hi = _limits(side)
    rng = np.random.default_rng(4)
    q_true = rng.uniform(lo, hi, (100, 7))
    R_TH, p_TH = chain.arm_chain(side).forward(q_true)
    q_start = np.clip(q_true + rng.normal(0.0, 0.2, q_true.shape), lo, hi)
    params = ArmIkParams(max_iterations=12)
    batch = solve_arm_ik_batch(side, R_TH, p_TH, q_start, params)
    for i in range(100):
        one = solve_arm_ik(side, R_TH[i], p_TH[i], q_start[i], params)
        assert np.abs(one.q - batch.q[i]).max() < 1e-9
        assert one.status == batch.status[i] and one.iterations == batch.iterations[i]
        assert one.converged == batch.converged[i] and one.at_limit == batch.at_limit[i]


@pytest.mark.parametrize("side", SIDES)
def test_a_control_tick_converges_in_one_or_two_steps(side):
    """At 1 kHz the hand target moves at most a few mm and mrad per tick: from
    the last solution, one or two steps reach the 0.1 mm tolerance."""
    rng = np.random.default_rng(5)
    q = _nominal_arm(side)
    R0, p0 = chain.arm_chain(side).forward(q)
    for _ in range(200):
        R = exp_so3(rng.normal(0.0, 2e-3, 3)) @ R0
        p = p0 + rng.normal(0.0, 2e-3, 3)
        sol = solve_arm_ik(side, R, p, q)
        assert sol.ok and sol.iterations <= 2
        assert sol.position_error < 1e-4 and sol.rotation_error < 1e-3


def _track(side, R_TH, p_TH, params):
    """Solve every sample of a hand trajectory in turn, each from the last."""
    q = _nominal_arm(side)
    out = []
    for R, p in zip(R_TH, p_TH):
        sol = solve_arm_ik(side, R, p, q, params)
        q = sol.q
        out.append(sol)
    return out


def test_null_space_term_keeps_the_joints_inside_their_limits():
    """The right hand turns 1.5 rad clockwise about the vertical through its
    own centre over 3 s at 1 kHz, its position fixed. With k = 0 (and no
    clamping) the minimum-norm solution drives a joint past its limit; with
    the paper's k (move the joint nearest its limit away from it) every joint
    stays inside while the hand tracks to 0.1 mm."""
    side = "r"
    lo, hi = _limits(side)
    R0, p0 = chain.arm_chain(side).forward(_nominal_arm(side))
    n = 3000
    R_TH = rot_z(np.linspace(0.0, -1.5, n)) @ R0
    p_TH = np.broadcast_to(p0, (n, 3))

    free = ArmIkParams(null_space_gain=0.0, clamp_to_limits=False)
    q_free = np.array([s.q for s in _track(side, R_TH, p_TH, free)])
    assert np.any((q_free < lo) | (q_free > hi))

    guarded = ArmIkParams(clamp_to_limits=False)
    sols = _track(side, R_TH, p_TH, guarded)
    q = np.array([s.q for s in sols])
    assert np.all((q > lo) & (q < hi))
    assert all(s.ok and s.position_error < 1e-4 for s in sols)


@pytest.mark.parametrize("side", SIDES)
def test_a_comfortable_arm_with_a_fixed_target_holds_still(side):
    """With every joint outside the null-space band (the nominal posture) and
    the hand target fixed, a second of 1 kHz ticks leaves the arm where it is:
    no self-motion and no drift."""
    q = _nominal_arm(side)
    R_TH, p_TH = chain.arm_chain(side).forward(q)
    for _ in range(1000):
        sol = solve_arm_ik(side, R_TH, p_TH, q)
        assert sol.ok
        q = sol.q
    np.testing.assert_allclose(q, _nominal_arm(side), atol=1e-12)


def test_null_space_motion_leaves_the_hand_in_place():
    """With the target fixed and a joint inside the band near its limit,
    repeated ticks move that joint towards the middle of its range (the
    smallest normalized margin grows) while the hand stays within tolerance
    of the target."""
    side = "r"
    lo, hi = _limits(side)
    q = _nominal_arm(side).copy()
    q[4] = 1.6  # wrist yaw 0.2 rad from its upper limit
    R_TH, p_TH = chain.arm_chain(side).forward(q)

    def worst_margin(q):
        return np.min(np.minimum(q - lo, hi - q) / (hi - lo))

    before = worst_margin(q)
    for _ in range(1000):
        sol = solve_arm_ik(side, R_TH, p_TH, q)
        assert sol.ok
        q = sol.q
    assert worst_margin(q) > before + 0.05
    R, p = chain.arm_chain(side).forward(q)
    assert np.linalg.norm(p - p_TH) < 1e-4 and _rotation_error(R, R_TH) < 1e-3


@pytest.mark.parametrize("side", SIDES)
def test_clamping_keeps_the_solution_inside_the_limits(side):
    """With clamping on (the default) no solve ever leaves the joint limits,
    even when the target is out of reach; a hand pulled 2 m away stretches
    the arm until the elbow sits on its straight limit, reported at_limit."""
    lo, hi = _limits(side)
    rng = np.random.default_rng(6)
    q_start = rng.uniform(lo, hi, (300, 7))
    p_TH = rng.uniform(-1.5, 1.5, (300, 3))
    sol = solve_arm_ik_batch(side, np.eye(3), p_TH, q_start)
    assert np.all((sol.q >= lo) & (sol.q <= hi))
    q0 = _nominal_arm(side)
    R0, p0 = chain.arm_chain(side).forward(q0)
    far = solve_arm_ik(side, R0, p0 + [2.0, 0.0, 0.0], q0, ArmIkParams(max_iterations=30))
    assert far.at_limit and not far.ok and far.q[3] == hi[3] == 0.0


def _straight_arm(side):
    q = _nominal_arm(side).copy()
    q[3] = 0.0
    R, p = chain.arm_chain(side).forward(q)
    p_shoulder = chain.arm_chain(side).joint_frames(q)[1][0]
    return q, R, p, (p - p_shoulder) / np.linalg.norm(p - p_shoulder)


@pytest.mark.parametrize("beyond", [0.0, 0.01])
def test_straight_arm_is_a_singular_emergency(beyond):
    """With the elbow straight the 6×7 Jacobian loses rank (manipulability
    0): holding that pose, or reaching 1 cm further along the arm, is reported
    SINGULAR, and the damped step stays finite and small."""
    q, R, p, along = _straight_arm("r")
    sol = solve_arm_ik("r", R, p + beyond * along, q, ArmIkParams(max_iterations=30))
    assert sol.status == IkStatus.SINGULAR and sol.singular and not sol.ok
    assert np.isfinite(sol.q).all() and np.abs(sol.q - q).max() < 0.05


def test_damping_and_null_space_bend_the_arm_out_of_the_singularity():
    """From the straight-elbow singularity, a target 2 cm closer to the
    shoulder is reached: the null-space term pushes the elbow off its
    straight limit, and the damped inverse keeps the steps bounded. Without
    k the arm stays stuck in the singularity: a Newton step cannot shorten a
    straight arm, whose reach is stationary in the elbow angle.

    The straight elbow is an unstable fixed point of the k-free iteration, so
    rounding (1e-16, different in each BLAS kernel) is amplified by every
    damped step; the bound is on what matters: the elbow bends by less than
    1 % of the bend that reaching needs, and the hand stays about 2 cm off."""
    q, R, p, along = _straight_arm("r")
    target = p - 0.02 * along
    sol = solve_arm_ik("r", R, target, q, ArmIkParams(max_iterations=30))
    assert sol.ok and sol.q[3] < -0.1
    stuck = solve_arm_ik("r", R, target, q, ArmIkParams(max_iterations=30, null_space_gain=0.0))
    assert stuck.status == IkStatus.SINGULAR
    assert abs(stuck.q[3]) < 0.01 * abs(sol.q[3])
    _, p_stuck = chain.arm_chain("r").forward(stuck.q)
    assert np.linalg.norm(p_stuck - target) > 0.019


def test_non_finite_targets_in_a_batch_return_the_start():
    """In a batch, NaN or infinite targets return their q_start with status
    NON_FINITE_TARGET, and the other samples are solved as usual."""
    side = "l"
    q0 = _nominal_arm(side)
    R0, p0 = chain.arm_chain(side).forward(q0)
    p_TH = np.array([p0 + [0.01, 0, 0], [np.nan, 0, 0], p0, [0, np.inf, 0]])
    R_TH = np.array([R0, R0, np.full((3, 3), np.nan), R0])
    sol = solve_arm_ik_batch(side, R_TH, p_TH, q0)
    assert sol.status.tolist() == [IkStatus.CONVERGED] + [IkStatus.NON_FINITE_TARGET] * 3
    assert np.isfinite(sol.q).all()
    np.testing.assert_array_equal(sol.q[1:], np.broadcast_to(q0, (3, 7)))
    assert sol.sample(0).ok and not sol.sample(2).ok


# ---------------------------------------------------------------------------
# Emergency modes
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("mode", list(EmergencyMode))
@pytest.mark.parametrize("target", ["far", "nan"])
def test_out_of_reach_or_nan_target_is_an_emergency(mode, target):
    """A hand target 2 m away, or NaN, raises nothing, produces no NaN and
    puts the arm in its emergency: RELEASE holds the previous command with
    zero velocity, LIMP follows the encoders."""
    side = "r"
    q_prev = _nominal_arm(side)
    R0, p0 = chain.arm_chain(side).forward(q_prev)
    p = p0 + [2.0, 0.0, 0.0] if target == "far" else np.array([np.nan, 0.0, 0.0])
    sol = solve_arm_ik(side, R0, p, q_prev)
    assert not sol.ok and np.isfinite(sol.q).all()
    if target == "far":
        assert sol.status in (IkStatus.NOT_CONVERGED, IkStatus.SINGULAR)
    else:
        assert sol.status == IkStatus.NON_FINITE_TARGET

    q_meas = q_prev + 0.01
    v_meas = np.full(7, 0.2)
    cmd = arm_command(mode, sol, q_prev, q_meas, v_meas, DT)
    assert np.isfinite(cmd.q).all() and np.isfinite(cmd.v).all()
    assert cmd.engaged
    if mode is EmergencyMode.RELEASE:
        assert cmd.status == ArmStatus.RELEASED
        np.testing.assert_array_equal(cmd.q, q_prev)
        np.testing.assert_array_equal(cmd.v, 0.0)
    else:
        assert cmd.status == ArmStatus.LIMP
        np.testing.assert_array_equal(cmd.q, q_meas)
        np.testing.assert_array_equal(cmd.v, v_meas)


def test_limp_with_broken_encoders_holds_still():
    """LIMP with NaN encoder readings falls back to holding the last command."""
    side = "l"
    q_prev = _nominal_arm(side)
    sol = solve_arm_ik(side, np.eye(3), np.full(3, np.nan), q_prev)
    cmd = arm_command(EmergencyMode.LIMP, sol, q_prev, np.full(7, np.nan), np.zeros(7), DT)
    assert cmd.status == ArmStatus.LIMP
    np.testing.assert_array_equal(cmd.q, q_prev)
    np.testing.assert_array_equal(cmd.v, 0.0)


@pytest.mark.parametrize("mode", list(EmergencyMode))
def test_emergency_latches_until_the_target_is_reachable_again(mode):
    """A 1 kHz loop (the caller feeds each command back as the next q_start):
    the hand target jumps out of reach, the emergency engages once and holds
    for as long as the target stays there, then clears on the first tick the
    target is reachable from the held posture, and tracking resumes."""
    side = "r"
    q_cmd = _nominal_arm(side)
    R0, p0 = chain.arm_chain(side).forward(q_cmd)
    targets = [p0] * 5 + [p0 + [1.0, 0.0, 0.0]] * 20 + [p0 + [0.002, 0.0, 0.0]] * 5
    status = ArmStatus.OK
    history, engaged = [], 0
    for p in targets:
        sol = solve_arm_ik(side, R0, p, q_cmd)
        # The arm itself (encoders) rests where it was commanded.
        cmd = arm_command(mode, sol, q_cmd, q_cmd, np.zeros(7), DT, status)
        assert np.isfinite(cmd.q).all() and np.isfinite(cmd.v).all()
        engaged += cmd.engaged
        held = np.array_equal(cmd.q, q_cmd)
        status, q_cmd = cmd.status, cmd.q
        history.append((status, held))
    emergency = ArmStatus.RELEASED if mode is EmergencyMode.RELEASE else ArmStatus.LIMP
    assert [s for s, _ in history[:5]] == [ArmStatus.OK] * 5
    assert all(s == emergency and held for s, held in history[5:25])
    assert [s for s, _ in history[25:]] == [ArmStatus.OK] * 5
    assert engaged == 1
    R, p = chain.arm_chain(side).forward(q_cmd)
    assert np.linalg.norm(p - targets[-1]) < 1e-4


def test_ok_command_feeds_forward_the_velocity_within_limits():
    """While the IK succeeds the command is the solution, with the velocity
    (q − q_previous) / dt clipped to each joint's velocity limit."""
    side = "r"
    q_prev = _nominal_arm(side)
    R0, p0 = chain.arm_chain(side).forward(q_prev)
    small = solve_arm_ik(side, R0, p0 + [1e-3, 0, 0], q_prev)
    cmd = arm_command(EmergencyMode.RELEASE, small, q_prev, q_prev, np.zeros(7), DT)
    assert cmd.status == ArmStatus.OK and not cmd.engaged
    np.testing.assert_allclose(cmd.v, (small.q - q_prev) / DT)
    big = solve_arm_ik(side, R0, p0 + [0.05, 0, 0], q_prev, ArmIkParams(max_iterations=20))
    assert big.ok
    cmd = arm_command(EmergencyMode.LIMP, big, q_prev, q_prev, np.zeros(7), DT)
    limit = np.array([spec.JOINT_BY_NAME[f"{side}_{j}"].velocity for j in spec.ARM_JOINTS])
    assert np.all(np.abs(cmd.v) <= limit) and np.any(np.abs(cmd.v) == limit)


def _newton_on_drake(drake_arm, side, R_target, p_target, q_start, params):
    """The reference solve: minimum-norm Newton steps q ← q + J⁺ dx on Drake's
    kinematics, dx = [rotation vector of R* Rᵀ; p* − p], at least one step and
    then until |p* − p| and the angle of R* Rᵀ are within the tolerances, at
    most ``max_iterations`` steps. Returns the angles and the smallest
    normalized joint margin met on the way."""
    from scipy.spatial.transform import Rotation

    lower, upper = _limits(side)
    q = np.array(q_start, dtype=float)
    margin = np.inf
    for step in range(params.max_iterations):
        R, p, J = drake_arm(side, q)
        rot = Rotation.from_matrix(R_target @ R.T).as_rotvec()
        if step > 0 and np.linalg.norm(p_target - p) < params.position_tolerance \
                and np.linalg.norm(rot) < params.rotation_tolerance:
            break
        margin = min(margin, float((np.minimum(q - lower, upper - q) / (upper - lower)).min()))
        q = q + np.linalg.pinv(J) @ np.concatenate([rot, p_target - p])
    return q, margin


def test_the_tick_is_newtons_method_on_drakes_kinematics(drake_arm):
    """Away from the joint limits (every margin above the null-space band,
    so k = 0) and from singularities (no damping), each tick of
    arm_commands_tick, linearized at every step, is the minimum-norm Newton
    iteration of Eq. 7, here computed on Drake's forward kinematics and
    Jacobian, sharing no code with the arm IK: the same angles to 1e-9 rad
    (both are the same iteration in double precision; the steps differ by
    rounding, about 1e-15, amplified by |J⁺| ≈ 10 per step), the hand on its
    target by Drake's forward kinematics, and the velocity feed-forward
    (q − q_previous) / dt clipped to the joints' velocity limits. Seeded
    random starts about the nominal arms and targets up to about 0.1 rad of
    joint motion away."""
    rng = np.random.default_rng(17)
    # The band narrowed to 5 % of each range: the premise k = 0 then holds
    # for every start and step (asserted below).
    params = ArmIkParams(jacobian_reuse_rad=0.0, null_space_band=0.05)
    for trial in range(40):
        requests, expected = [], []
        for side in SIDES:
            q_prev = _nominal_arm(side) + rng.normal(0.0, 0.05, 7)
            R_t, p_t, _ = drake_arm(side, q_prev + rng.normal(0.0, 0.03, 7))
            q_ref, margin = _newton_on_drake(drake_arm, side, R_t, p_t, q_prev, params)
            assert margin > params.null_space_band  # the premise: k = 0 all the way
            expected.append((q_prev, R_t, p_t, q_ref))
            q_zero = [0.0] * 7
            requests.append(ArmRequest(side, EmergencyMode.RELEASE, R_t.ravel().tolist(), p_t.tolist(),
                                       q_prev.tolist(), q_zero, q_zero))
        for side, got, (q_prev, R_t, p_t, q_ref) in zip(SIDES, arm_commands_tick(requests, DT, params), expected):
            assert got.status == ArmStatus.OK and not got.engaged
            np.testing.assert_allclose(got.q, q_ref, rtol=0.0, atol=1e-9)
            R, p, _ = drake_arm(side, np.array(got.q))
            assert np.linalg.norm(p - p_t) < params.position_tolerance
            assert _rotation_error(R, R_t) < params.rotation_tolerance
            limit = np.array([spec.JOINT_BY_NAME[f"{side}_{j}"].velocity for j in spec.ARM_JOINTS])
            np.testing.assert_allclose(got.v, np.clip((q_ref - q_prev) / DT, -limit, limit), rtol=0.0, atol=1e-9 / DT)


@pytest.mark.parametrize("mode", list(EmergencyMode))
def test_an_unreachable_or_nan_target_gives_the_modes_closed_form_command(mode):
    """A target 1.5 m beyond the shoulder, or with a NaN, engages the
    emergency on the first tick (and only then) and commands, written out
    here from Sec. 5: RELEASE holds the last command with zero velocity; LIMP
    commands the measured angles and velocities, so the PD torque vanishes,
    and falls back to the hold when an encoder reads NaN. Never a NaN."""
    rng = np.random.default_rng(23)
    for trial in range(12):
        side = SIDES[trial % 2]
        q_prev = _nominal_arm(side) + rng.normal(0.0, 0.05, 7)
        R0, p0 = chain.arm_chain(side).forward(q_prev)
        p = p0 + [1.5, 0.0, 0.0]
        if trial % 3 == 1:
            p[trial % 3] = np.nan
        q_meas = q_prev + rng.normal(0.0, 1e-3, 7)
        v_meas = rng.normal(0.0, 0.1, 7)
        broken = trial % 3 == 2
        if broken:
            q_meas[4] = np.nan
        previous = ArmStatus.OK if trial < 6 else (ArmStatus.RELEASED if mode is EmergencyMode.RELEASE else ArmStatus.LIMP)
        (got,) = arm_commands_tick([ArmRequest(side, mode, R0.ravel().tolist(), p.tolist(), q_prev.tolist(),
                                               q_meas.tolist(), v_meas.tolist(), previous)], DT)
        assert got.engaged == (previous == ArmStatus.OK)
        assert got.status != ArmStatus.OK
        if mode is EmergencyMode.LIMP and not broken:
            np.testing.assert_array_equal(got.q, q_meas)
            np.testing.assert_array_equal(got.v, v_meas)
        else:
            np.testing.assert_array_equal(got.q, q_prev)
            np.testing.assert_array_equal(got.v, 0.0)


def test_a_solve_does_not_depend_on_the_solves_before_it():
    """The forward-kinematics memo is transparent: a solve gives bit-identical
    results whether or not the previous solve ended where it starts."""
    side = "r"
    q0 = _nominal_arm(side)
    R0, p0 = chain.arm_chain(side).forward(q0)
    first = solve_arm_ik(side, R0, p0 + [0.0, 1e-3, 0.0], q0)
    after = solve_arm_ik(side, R0, p0 + [0.0, 2e-3, 0.0], first.q)  # starts where `first` ended
    other = solve_arm_ik(side, R0, p0 - [0.0, 0.0, 3e-3], q0 - 0.1)
    again = solve_arm_ik(side, R0, p0 + [0.0, 2e-3, 0.0], first.q)  # the memo now holds another pose
    np.testing.assert_array_equal(after.q, again.q)
    assert (after.position_error, after.rotation_error, after.manipulability) == (
        again.position_error, again.rotation_error, again.manipulability)
    assert other.ok


# ---------------------------------------------------------------------------
# Arguments
# ---------------------------------------------------------------------------


def test_bad_arguments_raise_value_error():
    """Bad sides, shapes, start angles, parameters and modes are caught with a
    one-line ValueError."""
    q = _nominal_arm("r")
    with pytest.raises(ValueError, match="side"):
        solve_arm_ik("x", np.eye(3), np.zeros(3), q)
    with pytest.raises(ValueError, match="solve_arm_ik_batch"):
        solve_arm_ik("r", np.eye(3)[None], np.zeros((1, 3)), q)
    with pytest.raises(ValueError, match="q_start"):
        solve_arm_ik("r", np.eye(3), np.zeros(3), np.full(7, np.nan))
    with pytest.raises(ValueError, match="broadcast"):
        solve_arm_ik_batch("r", np.zeros((4, 3, 3)), np.zeros((5, 3)), q)
    with pytest.raises(ValueError, match="max_iterations"):
        ArmIkParams(max_iterations=0)
    with pytest.raises(ValueError, match="position_tolerance"):
        ArmIkParams(position_tolerance=-1.0)
    sol = solve_arm_ik("r", np.eye(3), np.full(3, math.nan), q)
    with pytest.raises(ValueError, match="mode"):
        arm_command("limp", sol, q, q, np.zeros(7), DT)
    with pytest.raises(ValueError, match="dt"):
        arm_command(EmergencyMode.LIMP, sol, q, q, np.zeros(7), 0.0)
    R9, p3, q7 = np.eye(3).ravel().tolist(), [0.3, -0.2, 0.1], q.tolist()
    with pytest.raises(ValueError, match="mode"):
        arm_commands_tick([ArmRequest("r", "limp", R9, p3, q7, q7, q7)], DT)
    with pytest.raises(ValueError, match="side"):
        arm_commands_tick([ArmRequest("x", EmergencyMode.LIMP, R9, p3, q7, q7, q7)], DT)
    with pytest.raises(ValueError, match="q_previous"):
        arm_commands_tick([ArmRequest("r", EmergencyMode.LIMP, R9, p3, [math.nan] * 7, q7, q7)], DT)
    with pytest.raises(ValueError, match="rotation"):
        arm_commands_tick([ArmRequest("r", EmergencyMode.LIMP, R9[:6], p3, q7, q7, q7)], DT)
    with pytest.raises(ValueError, match="dt"):
        arm_commands_tick([ArmRequest("r", EmergencyMode.LIMP, R9, p3, q7, q7, q7)], 0.0)
    with pytest.raises(ValueError, match="linearization"):
        arm_commands_tick([ArmRequest("r", EmergencyMode.LIMP, R9, p3, q7, q7, q7, ArmStatus.OK, [0.0] * 49)], DT)
    with pytest.raises(ValueError, match="jacobian_reuse_rad"):
        ArmIkParams(jacobian_reuse_rad=-0.1)


# ---------------------------------------------------------------------------
# Reusing J# across control ticks
# ---------------------------------------------------------------------------


def _circling_hand(side, ticks, radius=0.03, period=1.0):
    """Targets of a hand circling (radius m, period s) in the torso's x-z
    plane about its nominal pose while the wrist turns, one per 1 ms tick."""
    R0, p0 = chain.arm_chain(side).forward(_nominal_arm(side))
    for k in range(ticks):
        phase = 2.0 * math.pi * k * DT / period
        p = p0 + radius * np.array([math.cos(phase) - 1.0, 0.0, math.sin(phase)])
        R = exp_so3(np.array([0.0, 0.2 * math.sin(phase), 0.0])) @ R0
        yield R.ravel().tolist(), p.tolist()


def _run_ticks(side, params, thread_linearization, ticks=2000):
    """Commanded angles of ``ticks`` control ticks of one arm tracking
    :func:`_circling_hand`, each tick starting from the last; with the
    linearization carried from tick to tick (as the compensator does) or
    none. Also returns on how many ticks the first step formed a new J#."""
    q = _nominal_arm(side).tolist()
    lin = [0.0] * LINEARIZATION_SIZE if thread_linearization else None
    qs, fresh = [], 0
    for R, p in _circling_hand(side, ticks):
        request = ArmRequest(side, EmergencyMode.RELEASE, R, p, q, q, [0.0] * 7, ArmStatus.OK, lin)
        (tick,) = arm_commands_tick([request], DT, params)
        assert tick.ik_status == IkStatus.CONVERGED
        fresh += tick.linearization is not lin
        q, lin = tick.q, tick.linearization
        qs.append(q)
    return np.array(qs), fresh


def _tick(side, q, R9, p3, lin, params=ArmIkParams()):
    """One arm's control tick from angles q (the previous command)."""
    q = list(q)
    request = ArmRequest(side, EmergencyMode.RELEASE, R9, p3, q, q, [0.0] * 7, ArmStatus.OK, lin)
    return arm_commands_tick([request], DT, params)[0]


@pytest.mark.parametrize("side", SIDES)
def test_reusing_the_pseudo_inverse_tracks_as_the_exact_iteration(side):
    """With J# kept while the arm moves less than 0.01 rad, a brisk hand
    motion (a 3 cm circle at 0.19 m/s while the wrist turns at up to
    1.3 rad/s) converges every tick and forms J# on fewer than one tick in
    four; its angles stay within 50 µrad of those of Eq. 7 linearized at
    every step, and the hand within 5 µm and 10 µrad of where exact Eq. 7
    puts it."""
    params = ArmIkParams()
    exact, _ = _run_ticks(side, params, thread_linearization=False)
    reused, fresh = _run_ticks(side, params, thread_linearization=True)
    assert fresh < len(reused) / 4
    assert np.abs(reused - exact).max() < 5e-5
    fk = chain.arm_chain(side).forward
    for q_a, q_b in zip(reused[::10], exact[::10]):
        (R_a, p_a), (R_b, p_b) = fk(q_a), fk(q_b)
        assert np.linalg.norm(p_a - p_b) < 5e-6 and _rotation_error(R_a, R_b) < 1e-5


def test_with_no_reuse_the_tick_is_eq7_at_every_step():
    """jacobian_reuse_rad = 0 keeps J# only where it was computed, where it
    is exact: the carried linearization then changes the angles by rounding
    alone (J# b formed explicitly rather than solved for), and every tick
    forms a new J#."""
    params = ArmIkParams(jacobian_reuse_rad=0.0)
    exact, _ = _run_ticks("r", params, thread_linearization=False, ticks=300)
    carried, fresh = _run_ticks("r", params, thread_linearization=True, ticks=300)
    np.testing.assert_allclose(carried, exact, rtol=0.0, atol=1e-12)
    assert fresh == 300


def test_the_pseudo_inverse_is_reused_only_near_where_it_was_computed():
    """A stored J# is reused while every joint is within jacobian_reuse_rad
    of its linearization point and its manipulability is at least twice the
    damping onset; beyond either, the first step forms J# afresh where the
    tick starts. A stored linearization that is not finite counts as none."""
    side = "r"
    params = ArmIkParams()
    q0 = _nominal_arm(side)
    R0, p0 = chain.arm_chain(side).forward(q0)
    R9, p3 = R0.ravel().tolist(), (p0 + [1e-3, 0.0, 0.0]).tolist()

    stored = _tick(side, q0, R9, p3, [0.0] * LINEARIZATION_SIZE).linearization
    assert len(stored) == LINEARIZATION_SIZE and stored[:7] == q0.tolist()
    near = q0 + [0.0, 0.0, 0.0, 0.9 * params.jacobian_reuse_rad, 0.0, 0.0, 0.0]
    far = q0 + [0.0, 0.0, 0.0, 1.1 * params.jacobian_reuse_rad, 0.0, 0.0, 0.0]
    assert _tick(side, near, R9, p3, stored).linearization is stored
    assert _tick(side, far, R9, p3, stored).linearization[:7] == far.tolist()
    near_singular = [*stored[:-1], 1.5 * params.damping_onset]
    assert _tick(side, near, R9, p3, near_singular).linearization[:7] == near.tolist()
    poisoned = list(stored)
    poisoned[20] = math.nan
    tick = _tick(side, near, R9, p3, poisoned)
    assert tick.ik_status == IkStatus.CONVERGED and all(map(math.isfinite, tick.q))
    assert tick.linearization[:7] == near.tolist() and all(map(math.isfinite, tick.linearization))


def test_a_reused_pseudo_inverse_keeps_the_null_space_push_off_the_hand():
    """Near a joint limit the null-space push k acts. With a J# reused from
    9 mrad away, (I − J#_old J) k keeps the hand still only to first order in
    the staleness: the push still moves the joint away from its limit, the
    hand stays within 25 µm (the tolerance is 100 µm) where the exact
    iteration keeps it within 1 µm, and the tick converges."""
    side = "r"
    lower, upper = _limits(side)
    q0 = _nominal_arm(side)
    q0[2] = lower[2] + 0.05 * (upper[2] - lower[2])  # upper-arm yaw inside the band
    R0, p0 = chain.arm_chain(side).forward(q0)
    R9, p3 = R0.ravel().tolist(), p0.tolist()
    q_lin = q0 - 0.009
    stale = _tick(side, q_lin, R9, p3, [0.0] * LINEARIZATION_SIZE, ArmIkParams(max_iterations=1)).linearization
    assert stale[:7] == q_lin.tolist()
    for lin, bound in ((stale, 25e-6), (None, 1e-6)):
        tick = _tick(side, q0, R9, p3, lin)
        assert tick.ik_status == IkStatus.CONVERGED
        assert tick.linearization is lin  # reused (or untracked)
        assert tick.q[2] - q0[2] > 1e-5  # pushed away from the lower limit
        R, p = chain.arm_chain(side).forward(np.array(tick.q))
        assert np.linalg.norm(p - p0) < bound


def test_after_a_reused_first_step_every_step_linearizes_afresh():
    """A 2 cm jump from a J# 9 mrad stale: the first step reuses it, every
    later step solves its own linearization (one solve per step after the
    first), and the tick converges to the target as the exact iteration
    does."""
    from handwalk.kinematics import arm_ik

    side = "l"
    params = ArmIkParams(max_iterations=20)
    q_lin = _nominal_arm(side)
    R0, p0 = chain.arm_chain(side).forward(q_lin)
    stale = _tick(side, q_lin, R0.ravel().tolist(), p0.tolist(), [0.0] * LINEARIZATION_SIZE, params).linearization
    q_start = q_lin + 0.009
    target = p0 + [0.02, -0.01, 0.01]
    q, lin = q_start.copy(), np.array(stale)
    status, _, _, _, iterations, _, stored, solves = arm_ik._solve(
        *arm_ik._kernel_model(arm_ik._arm_model(side)), R0.ravel().copy(), target, q,
        arm_ik._parameter_vector(params), lin, True,
    )
    assert iterations >= 2 and solves == iterations - 1
    assert not stored and lin.tolist() == list(stale)  # the stale J# reused, not replaced
    exact = solve_arm_ik(side, R0, target, q_start, params)
    assert status == IkStatus.CONVERGED and exact.ok
    R, p = chain.arm_chain(side).forward(q)
    assert np.linalg.norm(p - target) < params.position_tolerance
    assert _rotation_error(R, R0) < params.rotation_tolerance
    np.testing.assert_allclose(q, exact.q, atol=1e-3)


def test_an_emergency_tick_only_probes_with_a_bounded_cost_and_jump():
    """While the arm is in an emergency each tick solves with
    recovery_iterations steps from the held posture: a target beyond reach
    costs that many linear solves (not max_iterations), and the emergency
    clears only for a target those steps reach, so the recovery jump is at
    most recovery_iterations · max_step per joint."""

    side = "r"
    params = ArmIkParams()
    q0 = _nominal_arm(side)
    R0, p0 = chain.arm_chain(side).forward(q0)
    def tick(p, status):
        q = q0.tolist()
        request = ArmRequest(side, EmergencyMode.RELEASE, R0.ravel().tolist(), list(p), q, q, [0.0] * 7, status)
        result = arm_commands_tick([request], DT, params)[0]
        return result, result.linear_solves

    far = p0 + [1.0, 0.0, 0.0]
    (ok_tick, ok_solves), (held, held_solves) = tick(far, ArmStatus.OK), tick(far, ArmStatus.RELEASED)
    assert ok_tick.status == held.status == ArmStatus.RELEASED
    assert ok_solves == params.max_iterations and held_solves == params.recovery_iterations
    # A target 12 cm away takes more than two 0.2 rad steps: it stays an
    # emergency from the held posture, though the normal iteration reaches it.
    jump = p0 + [0.0, 0.0, 0.12]
    assert solve_arm_ik(side, R0, jump, q0, params).ok
    assert tick(jump, ArmStatus.RELEASED)[0].status == ArmStatus.RELEASED
    near = p0 + [0.0, 0.0, 0.01]
    back, _ = tick(near, ArmStatus.RELEASED)
    assert back.status == ArmStatus.OK
    assert np.abs(np.array(back.q) - q0).max() <= params.recovery_iterations * params.max_step
