"""Tests of the WalkingPatternGenerator LeafSystem and its plan source."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from handwalk.systems.hand_pose_vector import pack_hands
from handwalk.systems.pattern_generator import FootstepListSource, WalkingPatternGenerator
from handwalk.systems.tick_timer import GenerationTimes
from handwalk.walking.bench import bench_hand_offsets
from handwalk.walking.gait import plan_steps, standing_footprint


def _short_walk():
    """Short steps that keep constant hands within reach."""
    left, right = standing_footprint("l", 0.0, 0.09, 0.0), standing_footprint("r", 0.0, -0.09, 0.0)
    targets = [("r", 0.05, -0.09, 0.0), ("l", 0.1, 0.09, 0.0), ("r", 0.1, -0.09, 0.0), ("l", 0.1, 0.09, 0.0)]
    return plan_steps(1.6, left, right, targets)


def _generator_rig(walk):
    """The footstep list of ``walk`` feeding a generator, constant hands in
    reach: (simulator, source, generator)."""
    R_BH, p_BH = bench_hand_offsets()
    hands = pack_hands(R_BH[0], p_BH[0] + [0.05, 0, 0], R_BH[1], p_BH[1] + [0.05, 0, 0])
    builder = DiagramBuilder()
    source = builder.AddSystem(FootstepListSource(walk))
    gen = builder.AddSystem(WalkingPatternGenerator(walk.left, walk.right, hands, walk.params))
    command = builder.AddSystem(ConstantVectorSource(hands))
    builder.Connect(source.get_output_port(), gen.step_plan_input())
    builder.Connect(command.get_output_port(), gen.desired_hand_poses_input())
    return Simulator(builder.Build()), source, gen


@pytest.fixture(scope="module")
def simulated():
    walk = _short_walk()
    sim, source, gen = _generator_rig(walk)
    gen.attach_generation_timer(timer := GenerationTimes())
    ctx = sim.get_mutable_context()
    gctx = gen.GetMyContextFromRoot(ctx)
    # Step tick by tick around every plan change and record the reference.
    history = []
    t = 0.0
    while t < 4.2:
        t = round(t + 1e-3, 9)
        sim.AdvanceTo(t)
        history.append((t, gen.reference(gctx)))
    gen.attach_generation_timer(None)
    return walk, source, gen, gctx, history, timer


def test_regenerates_only_when_a_new_plan_arrives(simulated):
    """The generator regenerates exactly once per plan, in the tick the plan
    appears (t = 0, then each step start), and leaves its reference
    untouched in every other tick."""
    walk, source, gen, gctx, history, timer = simulated
    log = gen.log(gctx)
    starts = [0.0] + [f.t_touchdown for f in walk.steps[:-1] if f.t_touchdown < 4.2]
    assert log.count == len(starts) and not log.failures
    np.testing.assert_allclose(log.window_start_s, starts, atol=1e-9)
    # Drake handles the update due at time s when it leaves s, so the
    # reference read after AdvanceTo(s) is the old one, after s + 1 ms the
    # new one: it changes over [s, s + 1 ms) and in no other tick.
    changes = [t for (t, a), (_, b) in zip(history[:-1], history[1:]) if a is not b]
    np.testing.assert_allclose(changes, starts[1:], atol=1e-9)
    stats = timer.stats_ms()  # wall times, measured outside the Context
    assert stats["count"] == log.count and stats["max"] >= stats["median"] > 0.0


def test_output_reference_is_continuous(simulated):
    """At each regeneration time the new reference starts where the old one
    was: torso position and velocity, joint angles, phase and step index."""
    walk, source, gen, gctx, history, timer = simulated
    for (t, a), (_, b) in zip(history[:-1], history[1:]):
        if a is b:
            continue
        sa, sb = a.sample(b.t0), b.sample(b.t0)
        np.testing.assert_allclose(sb.p_WT, sa.p_WT, atol=1e-9)
        np.testing.assert_allclose(sb.v_WT, sa.v_WT, atol=1e-9)
        np.testing.assert_allclose(sb.q, sa.q, atol=1e-9)
        assert sb.step_index == sa.step_index and sb.phase == sa.phase


def test_reference_output_port(simulated):
    """The reference port carries the state's reference, whose preview
    covers the plan's steps and ends standing."""
    walk, source, gen, gctx, history, timer = simulated
    ref = gen.reference_output().Eval(gctx)
    assert ref is gen.reference(gctx)
    assert ref.t_end == pytest.approx(ref.plan.t_end, abs=ref.dt)
    assert len(source.plans[0].steps) == 3


def test_bad_arguments_raise():
    """Wrong hand-vector sizes or previews under 2 steps raise ValueError."""
    walk = _short_walk()
    with pytest.raises(ValueError):
        WalkingPatternGenerator(walk.left, walk.right, np.zeros(5))
    with pytest.raises(ValueError):
        FootstepListSource(walk, preview_steps=1)


def test_the_log_reports_the_error_of_the_reference_it_returned(simulated):
    """Each generation's logged ZMP error is that of the trajectory the
    generator went on to hold (not the smallest over the passes): the
    largest distance between its multibody ZMP and the desired one, over the
    samples with a three-point stencil."""
    walk, source, gen, gctx, history, timer = simulated
    log = gen.log(gctx)
    held = []
    for _, ref in history:
        if not held or ref is not held[-1]:
            held.append(ref)
    generated = [ref for ref in held if ref.plan is not None]
    assert len(generated) == log.count
    for ref, logged in zip(generated, log.zmp_error_max):
        e = (ref.p_zmp_desired - ref.p_zmp)[1:-1]
        assert np.sqrt((e * e).sum(axis=1)).max() == pytest.approx(logged, rel=1e-12)


def test_with_a_short_lead_the_log_reports_the_held_trajectory():
    """With the first weight shift 0.5 s after standing still, the whole
    error is dominated by the start mode and is not smallest on the pass the
    loop returns (it judges passes on the correctable error): the log still
    gives the error of the held reference."""
    left, right = standing_footprint("l", 0.0, 0.09, 0.0), standing_footprint("r", 0.0, -0.09, 0.0)
    walk = plan_steps(0.5, left, right, [("r", 0.0, -0.09, 0.0), ("l", 0.0, 0.09, 0.0), ("r", 0.0, -0.09, 0.0)])
    sim, _, gen = _generator_rig(walk)
    sim.AdvanceTo(0.002)
    gctx = gen.GetMyContextFromRoot(sim.get_context())
    ref, log = gen.reference(gctx), gen.log(gctx)
    assert log.count == 1
    e = (ref.p_zmp_desired - ref.p_zmp)[1:-1]
    assert np.sqrt((e * e).sum(axis=1)).max() == pytest.approx(log.zmp_error_max[0], rel=1e-12)
    assert log.zmp_error_max[0] > 0.01 > 0.001 > log.zmp_error_correctable_max[0]


def _generator_alone(first):
    """A generator on its own, constant hands in reach, with ``first`` (a
    StepPlan) at its plan input: (generator, simulator, context)."""
    R_BH, p_BH = bench_hand_offsets()
    hands = pack_hands(R_BH[0], p_BH[0] + [0.05, 0, 0], R_BH[1], p_BH[1] + [0.05, 0, 0])
    gen = WalkingPatternGenerator(first.left, first.right, hands, first.params)
    simulator = Simulator(gen)
    context = simulator.get_mutable_context()
    gen.desired_hand_poses_input().FixValue(context, hands)
    gen.step_plan_input().FixValue(context, first)
    return gen, simulator, context


@pytest.mark.parametrize("shift", [(0.05, 0.0), (-0.03, 0.02), (0.0, -0.04)])
def test_a_plan_believing_a_foot_elsewhere_does_not_move_it(shift):
    """A plan maker that believes the foot that just landed stands a few
    centimetres from where the reference put it (a plan it made was not
    carried out as made) starts its next plan from that belief. The
    generator starts it from the feet where they stand: the reference's
    right foot is where the first plan landed it throughout that foot's
    stance (to the 5 ms samples' interpolation), and the next step still
    lands on the plan's footprint."""
    from handwalk.walking.gait import GaitParams
    from handwalk.walking.reference import REF

    params = GaitParams()
    left, right = standing_footprint("l", 0.0, 0.09, 0.0), standing_footprint("r", 0.0, -0.09, 0.0)
    first = plan_steps(1.6, left, right, [("r", 0.1, -0.09, 0.0), ("l", 0.2, 0.09, 0.0)], params)
    landed = first.steps[0]
    believed = standing_footprint("r", landed.x + shift[0], landed.y + shift[1], 0.0, landed.t_touchdown)
    second = plan_steps(landed.t_touchdown, left, believed, [("l", 0.2, 0.09, 0.0), ("r", 0.3, -0.09, 0.0)], params,
                        1)
    gen, simulator, context = _generator_alone(first)
    simulator.AdvanceTo(landed.t_touchdown - 0.5e-3)
    gen.step_plan_input().FixValue(context, second)
    simulator.AdvanceTo(landed.t_touchdown + 0.5e-3)
    reference = gen.reference(context)
    stance = np.arange(landed.t_touchdown, second.steps[1].t_lift, 1e-3)
    feet = np.array([reference.balance_sample(t)[REF.foot_p[1]] for t in stance])
    np.testing.assert_allclose(feet[:, :2], np.broadcast_to([landed.x, landed.y], (len(stance), 2)), atol=1e-9)
    final = reference.balance_sample(second.steps[1].t_touchdown + 0.1)
    np.testing.assert_allclose(final[REF.foot_p[1]][:2], [0.3, -0.09], atol=1e-9)


@pytest.mark.parametrize("move", [(0.06, 0.0), (-0.03, -0.04), (0.04, -0.02)])
def test_a_landing_moved_in_the_air_continues_the_swing_under_way(move):
    """A plan that moves the first step's landing while its foot is in the
    air (a plain footprint, as the step adjustment sends it): the
    generator's new reference swings that foot on from where the old one
    had it, with the same velocity, and lands it on the moved footprint;
    the stance foot stays where it stands."""
    import dataclasses

    from handwalk.walking.gait import GaitParams
    from handwalk.walking.reference import REF

    params = GaitParams()
    left, right = standing_footprint("l", 0.0, 0.09, 0.0), standing_footprint("r", 0.0, -0.09, 0.0)
    first = plan_steps(1.6, left, right, [("r", 0.1, -0.09, 0.0), ("l", 0.2, 0.09, 0.0)], params)
    step = first.steps[0]
    t_move = step.t_lift + 0.25
    moved = dataclasses.replace(step, x=step.x + move[0], y=step.y + move[1])
    second = dataclasses.replace(first, t_start=t_move, steps=(moved,) + first.steps[1:])
    gen, simulator, context = _generator_alone(first)
    simulator.AdvanceTo(t_move - 0.5e-3)
    old = gen.reference(context)
    gen.step_plan_input().FixValue(context, second)
    simulator.AdvanceTo(t_move + 0.5e-3)
    new = gen.reference(context)
    assert new is not old and not gen.log(context).failures
    # The 5 ms samples from the new window's start on, against the old
    # reference, with a 1 ms difference for the velocity.
    times = new.t0 + np.arange(3) * new.dt
    for t in times:
        np.testing.assert_allclose(new.balance_sample(t)[REF.foot_p[1]], old.balance_sample(t)[REF.foot_p[1]],
                                   atol=1e-6)  # the shift's quartic start over ≤ 10 ms
    def velocity(reference, t):
        return (np.array(reference.balance_sample(t + 1e-3)[REF.foot_p[1]])
                - np.array(reference.balance_sample(t)[REF.foot_p[1]])) / 1e-3
    np.testing.assert_allclose(velocity(new, new.t0), velocity(old, new.t0), atol=1e-3)
    landing = new.balance_sample(step.t_touchdown + 0.05)[REF.foot_p[1]]
    np.testing.assert_allclose(landing[:2], [moved.x, moved.y], atol=1e-9)
    stance = [new.balance_sample(t)[REF.foot_p[0]][:2] for t in np.arange(t_move, step.t_touchdown, 0.01)]
    np.testing.assert_allclose(stance, np.broadcast_to([left.x, left.y], (len(stance), 2)), atol=1e-9)
