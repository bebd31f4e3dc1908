"""Passive leg flexibility in the simulated plant (model_error.flex)."""

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

from handwalk.errors import ScenarioError
from handwalk.model import spec
from handwalk.model.plant import FLEX_JOINTS, LegFlexibility, ModelError, add_simulated_robot
from handwalk.model.robot import nominal_joint_angles, nominal_torso_pose

K, D = 1500.0, 20.0


def _robots():
    rigid = add_simulated_robot(DiagramBuilder())
    flexible = add_simulated_robot(DiagramBuilder(), ModelError(flex=LegFlexibility(K, D)))
    return rigid, flexible


def test_the_flexible_robot_has_the_same_30_actuated_joints_and_four_passive_ones():
    """The controllers' joint vector is unchanged: the same 30 names in
    actuator order, no actuator on a flex joint, and 4 more DOF."""
    rigid, flexible = _robots()
    assert flexible.plant.num_actuators() == rigid.plant.num_actuators() == len(spec.ACTUATED_JOINTS)
    assert flexible.plant.num_positions() == rigid.plant.num_positions() + 4
    for k, name in enumerate(spec.ACTUATED_JOINTS):
        joint = flexible.plant.GetJointByName(name, flexible.model)
        assert joint.position_start() == flexible.index.q_joint[k]
    actuated = {flexible.plant.get_joint_actuator(a).joint().name() for a in flexible.plant.GetJointActuatorIndices()}
    flex_names = {n for names in FLEX_JOINTS.values() for n in names}
    assert not actuated & flex_names
    assert not set(flexible.index.q_joint) & {
        flexible.plant.GetJointByName(n, flexible.model).position_start() for n in flex_names
    }


@pytest.mark.parametrize("name", [n for names in FLEX_JOINTS.values() for n in names])
def test_a_deflected_flex_joint_feels_its_spring_and_has_its_damping(name):
    """At a deflection θ the force elements put −K θ on that joint and on no
    other joint's coordinate; the joint's damping is D."""
    from pydrake.multibody.tree import MultibodyForces

    _, flexible = _robots()
    plant = flexible.plant
    ctx = plant.CreateDefaultContext()
    q = plant.GetPositions(ctx)
    flexible.index.write_positions(q, nominal_torso_pose(), nominal_joint_angles())
    joint = plant.GetJointByName(name, flexible.model)
    theta = 0.03
    q[joint.position_start()] = theta
    plant.SetPositions(ctx, q)
    forces = MultibodyForces(plant)
    plant.CalcForceElementsContribution(ctx, forces)
    tau = forces.generalized_forces()
    assert tau[joint.velocity_start()] == pytest.approx(-K * theta, rel=1e-9)
    others = np.delete(tau, joint.velocity_start())
    assert np.abs(others).max() == 0.0
    assert joint.default_damping() == pytest.approx(D)


def test_bad_flex_values_name_the_key(tmp_path):
    from handwalk.scenarios.schema import load_scenario

    for text, key in (
        ("name: x\nmodel_error: {flex: {stiffness: 10.0}}\n", "model_error.flex.stiffness"),
        ("name: x\nmodel_error: {flex: {stiffness: 1000.0, damping: -1.0}}\n", "model_error.flex.damping"),
        ("name: x\nmodel_error: {flex: {stifness: 1000.0}}\n", "stifness"),
    ):
        path = tmp_path / "bad.yaml"
        path.write_text(text)
        with pytest.raises(ScenarioError, match=key):
            load_scenario(path)


def _flexible_run(stiffness: float, feedback: bool, num_steps: int = 4) -> dict:
    """fixed_hand_flexible (the right hand fixed in world, stepping in place)
    with its hips' stiffness set, cut to ``num_steps`` steps and run 0.4 s
    past the last planned touchdown; its metrics (ground truth)."""
    import dataclasses

    from handwalk.model.robot import diagrams_dir
    from handwalk.scenarios.run import run_scenario
    from handwalk.scenarios.schema import load_scenario

    s = load_scenario(diagrams_dir() / "fixed_hand_flexible.yaml")
    w = dataclasses.replace(s.walking, num_steps=num_steps)
    flex = dataclasses.replace(s.model_error.flex, stiffness=stiffness)
    s = dataclasses.replace(
        s, walking=w, duration_s=w.start_s + num_steps * w.period_s + 0.4,
        model_error=dataclasses.replace(s.model_error, flex=flex),
        compensator=dataclasses.replace(s.compensator, feedback=feedback),
    )
    return run_scenario(s, out_dir=None, record=False).metrics


@pytest.mark.parametrize("stiffness", [6000.0, 10000.0])
def test_the_feedback_walks_the_flexible_robot_within_the_papers_oscillation(stiffness):
    """Hips that give 6000 or 10000 N·m/rad, which the encoders do not see:
    with the feedback every planned step is taken, without a fall, and the
    fixed hand's ground-truth oscillation stays within the paper's 30 mm
    (Sec. 7.1: 20-30 mm on the real H7, whose links are not rigid)."""
    m = _flexible_run(stiffness, feedback=True)
    assert m["fell"] is False and m["steps"] == 4
    assert m["hand_error_mm"]["right"]["p2p"] <= 30.0, m["hand_error_mm"]["right"]


def test_without_the_feedback_the_flexible_robot_falls():
    """The same robot at the shipped 6000 N·m/rad with the feedback off
    falls within its four steps: the hips' give, unseen by the encoders,
    is what the sensor feedback is for."""
    m = _flexible_run(6000.0, feedback=False)
    assert m["fell"] is True
