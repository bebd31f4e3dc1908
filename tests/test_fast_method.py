"""Tests of the fast generation method (Sec. 3) on the bench plan."""

from __future__ import annotations

import numpy as np
import pytest

from handwalk.kinematics import arm_reach, chain
from handwalk.model import robot, spec
from handwalk.walking import bench, gait
from handwalk.walking import fast_method as fm
from handwalk.walking.gait import SIDES
from handwalk.walking.zmp import GRAVITY
from handwalk.walking.preview_control import preview_control
from handwalk.walking.reference import REF, pack_reference


@pytest.fixture(scope="module")
def walk():
    return bench.bench_walk()


@pytest.fixture(scope="module")
def online(walk):
    """The bench plan generated online, step by step."""
    refs, reports, stand, hands = bench.run_fast_method_online(walk)
    return refs, reports, stand, hands


def test_zmp_error_falls_with_each_iteration(walk, online):
    """On the bench plan, generated at once from standing, the largest
    multibody-ZMP error falls with each of the first four Eq. 5 corrections,
    from the LIPM's ~50 mm to under 1 mm."""
    _, _, stand, hands = online
    ref, rep = fm.generate(walk, hands, stand, 0.0, fm.FastMethodParams(max_iterations=4, tolerance=1e-6))
    e = np.array(rep.zmp_error_max)
    assert e.size == 5
    assert np.all(np.diff(e) < 0.0), e
    assert e[0] > 0.03 and e[-1] < 1e-3


def test_short_lead_leaves_only_the_start_mode():
    """Three steps in place, the first weight shift 0.5 s after standing
    still. The torso starts at rest, so the ZMP must first move away from the
    stance foot (the LIPM's anticipation); no correction that holds the start
    can remove that, but the loop keeps removing the rest: the returned error
    is the start mode plus less than the 1 mm tolerance (6 mm when the loop
    stopped on the largest error, after one correction), decaying like
    e^{−t/√a}, so that after 1 s the multibody ZMP is within 1 mm of the
    desired one. The start residual is the LIPM's own: of the same sign and
    within 30 % of the ZMP excursion of the ZmpPlanner plan."""
    left = gait.standing_footprint("l", 0.0, spec.HIP_Y, 0.0)
    right = gait.standing_footprint("r", 0.0, -spec.HIP_Y, 0.0)
    plan = gait.plan_steps(0.5, left, right, gait.walk_targets(3, 0.0, 0.0, "r", spec.HIP_Y), gait.GaitParams())
    R_BH, p_BH = bench.bench_hand_offsets()
    hands = fm.HandsOnWalkingFrame(plan, R_BH, p_BH)
    stand = fm.standing_reference(left, right, hands, 0.0, plan.params)
    ref, rep = fm.generate(plan, hands, stand, 0.0)
    assert rep.iterations >= 3 and rep.zmp_error_correctable_max[rep.best_iteration] < 1e-3, rep
    e = ref.p_zmp_desired - ref.p_zmp
    t = ref.dt * np.arange(ref.num_samples)
    d = np.linalg.norm(e, axis=1)
    assert d[1] > 0.01 and d[(t > 1.0) & (t < t[-1])].max() < 1e-3
    wb = fm.whole_body()
    a = wb.zmp(*wb.link_poses(fm.rot_z(ref.yaw_T), ref.p_WT, ref.q), ref.dt).eq5_coefficient
    k = int(round(0.5 / ref.dt))
    decay = np.exp(-0.5 / np.sqrt(a[1 : k + 1].mean()))
    assert abs(d[k + 1] / d[1] - decay) < 0.1 * decay
    c_ddot = np.gradient(ref.comd_lipm, ref.dt, axis=0)
    lipm_zmp = ref.com_lipm - fm.lipm_height(plan.params) / GRAVITY * c_ddot
    lipm_excursion = ref.p_zmp_desired[1, 1] - lipm_zmp[1, 1]
    assert 0.7 < e[1, 1] / lipm_excursion < 1.3, (e[1, 1], lipm_excursion)


def test_online_pattern_follows_the_desired_zmp(online):
    """The stitched online pattern (each step from its own regeneration with
    a 3-step preview) has a multibody ZMP within 2 mm of the desired ZMP."""
    refs, _, _, _ = online
    traj = bench.stitch(refs)
    _, emax, erms = bench.zmp_errors(traj["t"], traj["p_WT"], traj["yaw_T"], traj["q"], traj["p_des"])
    assert emax < 2e-3 and erms < 0.5e-3, (emax, erms)


def test_reference_is_continuous_across_regenerations(online):
    """Each regeneration starts on a sample of the previous reference with
    the same torso position and (first-interval) velocity, and the same
    joint angles."""
    refs, _, _, _ = online
    for a, b in zip(refs[:-1], refs[1:]):
        k = a.index_at(b.t0)
        assert a.t0 + k * a.dt == pytest.approx(b.t0)
        np.testing.assert_allclose(b.p_WT[0], a.p_WT[k], atol=1e-12)
        np.testing.assert_allclose((b.p_WT[1] - b.p_WT[0]) / b.dt, (a.p_WT[k + 1] - a.p_WT[k]) / a.dt, atol=1e-4)
        np.testing.assert_allclose(b.v_WT[0], a.v_WT[k], atol=1e-12)
        np.testing.assert_allclose(b.q[0], a.q[k], atol=1e-9)


def test_feet_and_hands_at_their_commanded_poses(online):
    """Forward kinematics of the generated joint angles puts every sole and
    every hand TCP at its commanded world pose within 0.1 mm (and 1e-3 rad)."""
    refs, _, _, _ = online
    for ref in refs:
        R_WT, p_WT = ref.R_WT, ref.p_WT
        for k, s in enumerate(SIDES):
            R_TF, p_TF = chain.leg_chain(s).forward(ref.q[:, robot.LEG[s]])
            p_WF = p_WT + np.einsum("nij,nj->ni", R_WT, p_TF)
            assert np.abs(p_WF - ref.p_WF[k]).max() < 1e-4
            yaw = np.arctan2((R_WT @ R_TF)[:, 1, 0], (R_WT @ R_TF)[:, 0, 0])
            assert np.abs(np.angle(np.exp(1j * (yaw - ref.yaw_F[k])))).max() < 1e-3
            R_TH, p_TH = chain.arm_chain(s).forward(ref.q[:, robot.ARM[s]])
            p_WH = p_WT + np.einsum("nij,nj->ni", R_WT, p_TH)
            assert np.abs(p_WH - ref.p_WH[k]).max() < 1e-4
            dR = np.einsum("nij,nkj->nik", R_WT @ R_TH, ref.R_WH[k])
            assert np.arccos(np.clip((np.trace(dR, axis1=1, axis2=2) - 1) / 2, -1, 1)).max() < 1e-3


def test_joint_angles_within_limits(online):
    """Every joint angle of every generated reference is inside its limits."""
    refs, _, _, _ = online
    lo, hi = robot.joint_limits()
    for ref in refs:
        assert np.all(ref.q >= lo - 1e-9) and np.all(ref.q <= hi + 1e-9)


def test_lipm_methods_miss_by_centimetres(walk, online):
    """The LIPM plans (ZmpPlanner, preview control) track their own cart-table
    ZMP, yet their whole-body multibody ZMP misses by centimetres: the
    reason for the Sec. 3 correction."""
    refs, _, stand, hands = online
    traj = bench.stitch(refs)
    t = traj["t"]
    height = fm.lipm_height(walk.params)
    c, _, p_cart = preview_control(traj["p_des"], height, stand.com_lipm[0])
    assert np.abs(p_cart - traj["p_des"]).max() < 0.01
    p_WT, targets, q, _ = bench._lipm_whole_body(walk, stand, hands, c, t)
    _, emax, _ = bench.zmp_errors(t, p_WT, targets.yaw_T, q, traj["p_des"])
    assert emax > 0.02


def test_reference_sampling(online):
    """sample(t) returns the stored samples on the grid, blends linearly in
    between, and holds the last sample (at rest) after the end."""
    ref = online[0][3]
    k = 57
    s = ref.sample(ref.t0 + k * ref.dt)
    np.testing.assert_allclose(s.p_WT, ref.p_WT[k], atol=1e-12)
    np.testing.assert_allclose(s.q, ref.q[k], atol=1e-12)
    np.testing.assert_allclose(s.R_WH, ref.R_WH[:, k], atol=1e-9)
    h = ref.sample(ref.t0 + (k + 0.25) * ref.dt)
    np.testing.assert_allclose(h.p_WT, 0.75 * ref.p_WT[k] + 0.25 * ref.p_WT[k + 1], atol=1e-12)
    end = ref.sample(ref.t_end + 1.0)
    np.testing.assert_allclose(end.p_WT, ref.p_WT[-1])
    assert np.all(end.v == 0.0)


def test_balance_sample_is_the_compensators_part_of_sample(online):
    """balance_sample(t), the compensator's fast path, equals the torso,
    sole, desired-ZMP and support entries of sample(t) bit for bit, on the
    grid, between samples, before the start and after the end."""
    ref = online[0][3]
    rng = np.random.default_rng(7)
    times = [ref.t0 - 0.1, ref.t0, ref.t_end, ref.t_end + 0.3, *rng.uniform(ref.t0, ref.t_end, 200)]
    for t in times:
        s = ref.sample(t)
        expected = pack_reference(
            s.p_WT, s.yaw_T, s.p_WF[0], s.yaw_F[0], s.p_WF[1], s.yaw_F[1], s.p_zmp, float(s.phase)
        )
        got = np.array(ref.balance_sample(t))
        assert got.shape == (REF.size,)
        np.testing.assert_array_equal(got, expected)


def test_hands_carried_on_until_the_plan_stops_stay_within_reach():
    """A fast walk (0.2 m steps at 0.7 s) with the hands moving with the
    body, regenerated three steps in. Predicted by the paper's one-step
    extrapolation, the hands stop while the plan's torso walks on and fall
    out of the arms' reach in the window (the generator plans them on its
    edge instead); carried on until the plan's last touchdown
    (prediction_horizon), they stay within reach on every sample, and the
    torso of the first step is closer to the one generated with the hands
    riding the plan's walking frame (a prediction-free reference)."""
    params = gait.GaitParams(period=0.7)
    R_BH, p_BH = bench.bench_hand_offsets()
    left, right = gait.standing_footprint("l", 0.0, 0.09, 0.0), gait.standing_footprint("r", 0.0, -0.09, 0.0)
    walk = gait.plan_steps(1.5, left, right, gait.walk_targets(8, 0.2, foot_y=0.09), params)
    stand = fm.standing_reference(left, right, fm.ConstantHands(R_BH, p_BH), 0.0, params)
    plan0 = gait.StepPlan(1.5, left, right, walk.steps[:3], params, 0)
    ref0, _ = fm.generate(plan0, fm.HandsOnWalkingFrame(plan0, R_BH, p_BH), stand, 0.0)
    feet = {"l": left, "r": right}
    for f in walk.steps[:3]:
        feet[f.side] = f
    t0 = walk.steps[2].t_touchdown
    plan = gait.StepPlan(t0, feet["l"], feet["r"], walk.steps[3:6], params, 3)
    riding = fm.HandsOnWalkingFrame(gait.StepPlan(1.5, left, right, walk.steps[:6], params), R_BH, p_BH)
    R, p = riding.poses(np.array([t0, t0 + 1e-3]))
    v = (p[:, 1] - p[:, 0]) / 1e-3
    reference, ref_report = fm.generate(plan, riding, ref0, t0)
    assert ref_report.arm_ik_ok
    n = int(params.period / reference.dt)
    deviation = {}
    for name, horizon in (("one step", params.period), ("to the stop", fm.prediction_horizon(plan, t0))):
        ref, report = fm.generate(plan, fm.ExtrapolatedHands(R[:, 0], p[:, 0], v, t0, horizon), ref0, t0)
        deviation[name] = (report.hands_clamped, report.arm_ik_ok,
                           float(np.abs(ref.p_WT[:n, :2] - reference.p_WT[:n, :2]).max()))
    assert fm.prediction_horizon(plan, t0) == pytest.approx(plan.t_last_touchdown - t0)
    assert deviation["one step"][0] > 0
    assert deviation["to the stop"][:2] == (0, True)
    assert deviation["to the stop"][2] < deviation["one step"][2]


@pytest.mark.parametrize(
    "stride, lateral, turn_deg, leaves_reach",
    [(0.25, 0.0, 0.0, True), (-0.15, 0.0, 0.0, True), (0.0, 0.1, 0.0, False), (0.1, 0.0, 20.0, True)],
    ids=["forward_0.25", "backward_0.15", "side_0.1", "turn_20"],
)
def test_still_hands_behind_a_walking_plan_are_planned_at_the_arms_reach(stride, lateral, turn_deg, leaves_reach):
    """The first plan of a walk arrives while the hands are still (the walk,
    and the hands' motion with it, has not started): predicted held in
    world, they fall behind a torso that walks three steps. The generator
    plans them on the edge of the arms' reach about the torso instead
    (hands_within_reach), so the generation succeeds across the gait range
    with the arm IK converged on every sample, the generated joint angles
    put the hands where the reference says (FK within 0.1 mm), those hands
    lie in the reach ellipsoid, and the multibody ZMP follows the desired
    one within the bench's 2 mm. Three side steps of 0.1 m stay inside the
    ellipsoid's 0.18 m sideways: nothing is moved there."""
    params = gait.GaitParams(period=1.0)
    R_BH, p_BH = bench.bench_hand_offsets()
    left, right = gait.standing_footprint("l", 0.0, 0.09, 0.0), gait.standing_footprint("r", 0.0, -0.09, 0.0)
    first = "l" if lateral > 0 or turn_deg > 0 else "r"
    targets = gait.walk_targets(6, stride, np.radians(turn_deg), first, foot_y=0.09, lateral_step=lateral)
    walk = gait.plan_steps(1.5, left, right, targets, params)
    hands = fm.ConstantHands(R_BH, p_BH)
    stand = fm.standing_reference(left, right, hands, 0.0, params)
    plan = gait.StepPlan(1.5, left, right, walk.steps[:3], params, 0)
    ref, report = fm.generate(plan, hands, stand, 0.0)
    assert (report.hands_clamped > 0) == leaves_reach
    assert report.arm_ik_ok
    assert report.zmp_error_max[report.best_iteration] < 2e-3
    for k, s in enumerate(SIDES):
        R_TH, p_TH = chain.arm_chain(s).forward(ref.q[:, robot.ARM[s]])
        p_WH = ref.p_WT + np.einsum("nij,nj->ni", ref.R_WT, p_TH)
        assert np.abs(p_WH - ref.p_WH[k]).max() < 1e-4
        # In the ellipsoid about the returned torso, up to the Eq. 5 shift of
        # the torso from the trajectory the hands were placed about (≤ 5 cm).
        p_TH_ref = np.einsum("nji,nj->ni", ref.R_WT, ref.p_WH[k] - ref.p_WT)
        u = (p_TH_ref - arm_reach.nominal_reach_centre_T(s)) / np.asarray(arm_reach.REACH_SEMI_AXES_M)
        assert np.linalg.norm(u, axis=1).max() < 1.0 + 0.05 / min(arm_reach.REACH_SEMI_AXES_M)


def test_a_low_far_fixed_hand_sinks_the_torso_until_the_wrist_is_within_reach():
    """Stepping in place with the right hand fixed at the forward-outward-low
    corner of the ±6 cm box: the sway to the left foot would straighten the
    elbow. The first plan sinks the torso (torso_lowering > 0, at most the
    cap), from the standing height with zero vertical velocity, to the
    gait's height less the lowering after lowering_blend_s; with it, every
    wrist centre of the generated joint angles up to the first touchdown is
    within WRIST_REACH_M of its shoulder, up to the Eq. 5 shifts of the
    torso after the lowering was chosen (< 5 mm). With the hands at their
    nominal points the plan keeps the gait's height exactly."""
    from handwalk.scenarios.posture import initial_posture
    from handwalk.systems.hand_pose_vector import HAND_SLOT

    posture = initial_posture()  # the scenarios' start: the nominal hand points
    R_BH = np.stack([posture.hand_poses[HAND_SLOT[s]][:9].reshape(3, 3) for s in SIDES])
    p_BH = np.stack([posture.hand_poses[HAND_SLOT[s]][9:12] for s in SIDES])
    params = gait.GaitParams()
    (xl, yl, _), (xr, yr, _) = posture.footprints
    left, right = gait.standing_footprint("l", xl, yl, 0.0), gait.standing_footprint("r", xr, yr, 0.0)
    walk = gait.plan_steps(1.5, left, right, gait.walk_targets(3, 0.0, 0.0, "r", 0.5 * abs(yl - yr),
                                                               start=(0.5 * (xl + xr), 0.5 * (yl + yr), 0.0)), params)
    method = fm.FastMethodParams()
    p_corner = np.array(p_BH, dtype=float)
    p_corner[SIDES.index("r")] += (0.06, -0.06, -0.06)
    for p_hands, lowers in ((p_BH, False), (p_corner, True)):
        hands = fm.ConstantHands(R_BH, p_hands)
        stand = fm.standing_reference(left, right, hands, 0.0, params)
        ref, report = fm.generate(walk, hands, stand, 0.0, method)
        z_gait, _ = gait.torso_height_yaw(walk, ref.t0 + ref.dt * np.arange(ref.p_WT.shape[0]))
        if not lowers:
            assert report.torso_lowering == 0.0
            np.testing.assert_array_equal(ref.p_WT[:, 2], z_gait)
            continue
        assert 0.0 < report.torso_lowering <= method.max_torso_lowering
        assert ref.p_WT[0, 2] == pytest.approx(stand.p_WT[0, 2], abs=1e-12)
        # Zero vertical velocity at the start: the first sample's change is the
        # cubic's quadratic term, 3 (dt / T)² Δ.
        first_change = 3.0 * (ref.dt / method.lowering_blend_s) ** 2 * report.torso_lowering
        assert ref.v_WT[0, 2] == 0.0 and abs(ref.p_WT[1, 2] - ref.p_WT[0, 2]) <= first_change + 1e-12
        settled = int(round(method.lowering_blend_s / ref.dt))
        np.testing.assert_allclose(ref.p_WT[settled:, 2], z_gait[settled:] - report.torso_lowering, atol=1e-12)
        n = int(np.searchsorted(ref.t0 + ref.dt * np.arange(ref.p_WT.shape[0]), walk.steps[0].t_touchdown))
        R_TH, p_TH = chain.arm_chain("r").forward(ref.q[settled:n, robot.ARM["r"]])
        d = arm_reach.wrist_centre_T(np.asarray(R_TH), np.asarray(p_TH)) - arm_reach.shoulder_centre_T("r")
        assert np.linalg.norm(d, axis=1).max() <= arm_reach.WRIST_REACH_M + 5e-3
        assert report.zmp_error_max[report.best_iteration] < 2e-3


def test_a_plan_that_starts_just_before_the_window_starts_it_a_sample_earlier(online):
    """A re-adjusted step's plan is re-timed to the tick it is made in and
    reaches the generator a control tick later; when that tick falls on a
    sample, the plan starts between that sample and the one before. The
    window then starts at the one before, continuous with the previous
    reference there; a plan starting further back is still refused."""
    import dataclasses

    refs, _, _, hands = online
    previous = refs[1]
    step = previous.plan.steps[0]
    k = previous.index_at(step.t_lift + 0.1)
    t_sample = previous.t0 + k * previous.dt
    plan = dataclasses.replace(previous.plan, t_start=t_sample - 0.001)  # in flight
    ref, _ = fm.generate(plan, hands, previous, t_sample)
    assert ref.t0 == pytest.approx(t_sample - previous.dt)
    np.testing.assert_allclose(ref.p_WT[0], previous.p_WT[k - 1], atol=1e-12)
    np.testing.assert_allclose(ref.q[0], previous.q[k - 1], atol=1e-9)
    late = dataclasses.replace(previous.plan, t_start=t_sample - previous.dt - 0.001)
    with pytest.raises(ValueError):
        fm.generate(late, hands, previous, t_sample)
