"""The gravity feed-forward of the arm, neck and gripper servos."""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator

from handwalk.model import robot as robot_model
from handwalk.model import spec
from handwalk.model.robot import add_robot_model
from handwalk.model.plant import make_nominal_model
from handwalk.systems.gravity_feedforward import (
    FEEDFORWARD_COLUMNS,
    REFRESH_PERIOD_S,
    feedforward_gains,
    make_gravity_feedforward,
)


def _feedforward(q, gains):
    diagram = make_gravity_feedforward(make_nominal_model())
    context = diagram.CreateDefaultContext()
    diagram.GetInputPort("desired_state").FixValue(context, np.concatenate([q, np.zeros(robot_model.NUM_JOINTS)]))
    diagram.GetInputPort("gains").FixValue(context, gains)
    Simulator(diagram, context).AdvanceTo(1e-3)  # the first sample is at t = 0
    return diagram.GetOutputPort("feedforward_torque").Eval(context).copy()


def test_feedforward_is_the_gravity_torque_of_the_commanded_posture():
    """On seeded random postures, u_ff equals −τ_g from the nominal model on
    the arms, neck and grippers, is zero on the legs, and a limp arm's gate
    removes exactly that arm's torques."""
    nominal = make_nominal_model()
    context = nominal.plant.CreateDefaultContext()
    lo, hi = robot_model.joint_limits()
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(lo, hi)
        nominal.plant.SetPositions(context, nominal.index.positions(RigidTransform(), q))
        tau_g = nominal.plant.CalcGravityGeneralizedForces(context)[nominal.index.v_joint]
        expected = np.zeros(robot_model.NUM_JOINTS)
        expected[FEEDFORWARD_COLUMNS] = -tau_g[FEEDFORWARD_COLUMNS]
        np.testing.assert_allclose(_feedforward(q, feedforward_gains()), expected, atol=1e-12)
        limp = _feedforward(q, feedforward_gains(limp_right=True))
        np.testing.assert_array_equal(limp[robot_model.ARM["r"]], 0.0)
        np.testing.assert_allclose(limp[robot_model.ARM["l"]], expected[robot_model.ARM["l"]], atol=1e-12)
    assert np.abs(expected[robot_model.ARM["r"]]).max() > 1.0  # an arm weighs something


def test_feedforward_alone_holds_the_arms_still():
    """The static balance it is for: on the robot with its torso welded
    upright and no servo at all, only u_ff applied, the arms in the nominal
    posture start with zero joint acceleration."""
    plant = MultibodyPlant(time_step=0.0)
    model = add_robot_model(plant)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(spec.ROOT_LINK, model))
    plant.Finalize()
    joints = [plant.GetJointByName(name, model) for name in spec.ACTUATED_JOINTS]
    q = robot_model.nominal_joint_angles()
    context = plant.CreateDefaultContext()
    positions = np.zeros(plant.num_positions())
    positions[[j.position_start() for j in joints]] = q
    plant.SetPositions(context, positions)
    plant.get_actuation_input_port(model).FixValue(context, _feedforward(q, feedforward_gains()))
    vdot = plant.EvalTimeDerivatives(context).get_generalized_velocity().CopyToVector()
    v_joint = np.array([j.velocity_start() for j in joints])
    for side in "lr":
        np.testing.assert_allclose(vdot[v_joint[robot_model.ARM[side]]], 0.0, atol=1e-9)


def test_feedforward_is_refreshed_every_ten_milliseconds():
    """A new posture reaches the torque at the next 10 ms sample, not before."""
    diagram = make_gravity_feedforward(make_nominal_model())
    context = diagram.CreateDefaultContext()
    q = robot_model.nominal_joint_angles()
    port = diagram.GetInputPort("desired_state")
    port.FixValue(context, np.concatenate([q, np.zeros(robot_model.NUM_JOINTS)]))
    diagram.GetInputPort("gains").FixValue(context, feedforward_gains())
    simulator = Simulator(diagram, context)
    simulator.AdvanceTo(1e-3)
    first = diagram.GetOutputPort("feedforward_torque").Eval(context).copy()
    bent = q.copy()
    bent[robot_model.ARM["r"][1]] += 0.5  # a shoulder joint moves by 0.5 rad
    port.FixValue(context, np.concatenate([bent, np.zeros(robot_model.NUM_JOINTS)]))
    simulator.AdvanceTo(REFRESH_PERIOD_S - 1e-3)
    np.testing.assert_array_equal(diagram.GetOutputPort("feedforward_torque").Eval(context), first)
    simulator.AdvanceTo(REFRESH_PERIOD_S + 1e-3)
    assert np.abs(diagram.GetOutputPort("feedforward_torque").Eval(context) - first).max() > 0.1


def test_a_limp_arm_loses_its_feedforward_at_the_next_sample():
    """Gains switched to 'right arm limp' just after a sample: the right arm's
    torque is still there before the next 10 ms sample and zero after it,
    while the left arm keeps its own."""
    diagram = make_gravity_feedforward(make_nominal_model())
    context = diagram.CreateDefaultContext()
    q = robot_model.nominal_joint_angles()
    diagram.GetInputPort("desired_state").FixValue(context, np.concatenate([q, np.zeros(robot_model.NUM_JOINTS)]))
    gains = diagram.GetInputPort("gains")
    gains.FixValue(context, feedforward_gains())
    simulator = Simulator(diagram, context)
    simulator.AdvanceTo(1e-3)
    gains.FixValue(context, feedforward_gains(limp_right=True))
    simulator.AdvanceTo(REFRESH_PERIOD_S - 1e-3)
    held = diagram.GetOutputPort("feedforward_torque").Eval(context).copy()
    assert np.abs(held[robot_model.ARM["r"]]).max() > 1.0
    simulator.AdvanceTo(REFRESH_PERIOD_S + 1e-3)
    cut = diagram.GetOutputPort("feedforward_torque").Eval(context)
    np.testing.assert_array_equal(cut[robot_model.ARM["r"]], 0.0)
    np.testing.assert_array_equal(cut[robot_model.ARM["l"]], held[robot_model.ARM["l"]])
