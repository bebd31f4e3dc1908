"""Builders for the simulated plant and the controllers' nominal model.

The simulated plant is the "real robot": discrete at 1 ms with the SAP contact
solver (TAMSI ignores implicit PD gains, see DESIGN.md), four contact points
per sole, implicit PD servos with reflected rotor inertia. It may differ from
the nominal model by a :class:`ModelError`, which is how the sensor feedback
is exercised.

The nominal model is a separate MultibodyPlant with its own context, owned by
the controllers; it never sees the simulated plant's state.
"""


import dataclasses
import xml.etree.ElementTree as ET

import numpy as np
from pydrake.geometry import (
    Box,
    CollisionFilterDeclaration,
    HalfSpace,
    ProximityProperties,
    SceneGraph,
    AddContactMaterial,
)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.tree import SpatialInertia
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CoulombFriction,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import JointActuatorIndex, ModelInstanceIndex, PdControllerGains, RevoluteSpring
from pydrake.systems.framework import DiagramBuilder

from handwalk.model import spec
from handwalk.model.robot import RobotIndex, add_robot_model, make_parser
from handwalk.model.urdf import DRAKE_NS, urdf_text

#: Coulomb friction of soles and ground (rubber on floor).
GROUND_FRICTION = CoulombFriction(static_friction=1.0, dynamic_friction=0.9)


@dataclasses.dataclass
class LegFlexibility:
    """Passive elasticity in series with each leg: an unactuated
    spring-damper joint about pitch and one about roll between the torso and
    each hip, which the encoders do not see (the H7's "low rigidity of the
    links", paper Sec. 7.1). Only the IMU and the F/T sensors feel it.

    stiffness: of each joint (N·m/rad); 0 keeps the legs rigid (no joints).
    damping: of each joint (N·m·s/rad).
    """

    stiffness: float = 0.0
    damping: float = 0.0


#: The flex joints' names (pitch, roll) of each side, torso to hip.
FLEX_JOINTS = {s: (f"{s}_hip_flex_pitch", f"{s}_hip_flex_roll") for s in spec.SIDES}
#: Mass (kg) and inertia (kg·m², about each axis) of the two small links
#: between the flex joints and the hip (a massless link would leave the
#: mass matrix singular).
_FLEX_LINK_MASS, _FLEX_LINK_INERTIA = 0.01, 1e-6


@dataclasses.dataclass
class ModelError:
    """How the simulated robot differs from the nominal model.

    mass_scale: every link's mass is multiplied by this.
    com_offset: added to every link's centre of mass, in its link frame (m).
    torso_mass_kg: an extra payload on the torso (a 5 cm solid sphere) ...
    torso_com_offset: ... centred here in the torso frame (m).
    gain_scale: every servo's Kp and Kd are multiplied by this.
    flex: passive leg flexibility (:class:`LegFlexibility`).
    """

    mass_scale: float = 1.0
    com_offset: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    torso_mass_kg: float = 0.0
    torso_com_offset: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    gain_scale: float = 1.0
    flex: LegFlexibility = dataclasses.field(default_factory=LegFlexibility)

    @property
    def changes_mass(self) -> bool:
        """Whether the mass part (:func:`apply_mass_error`) changes any link."""
        return self.mass_scale != 1.0 or any(self.com_offset) or self.torso_mass_kg > 0.0


def flexible_urdf_text(flex: LegFlexibility) -> str:
    """The robot's URDF with two unactuated joints, pitch then roll, between
    the torso and each hip yaw joint, at the hip centre, with ``flex``'s
    damping (the stiffness is a RevoluteSpring, :func:`_add_flex_springs`).
    The actuated joints, and so the controllers' 30 joints, are unchanged."""
    ET.register_namespace("drake", DRAKE_NS)
    root = ET.fromstring(urdf_text().split("\n", 1)[1])
    joints = {j.get("name"): j for j in root.findall("joint")}  # not the transmissions' joints
    for side in spec.SIDES:
        hip = joints[f"{side}_hip_yaw"]
        origin = hip.find("origin")
        parent = hip.find("parent").get("link")
        links = [f"{side}_hip_flex_pitch_link", f"{side}_hip_flex_roll_link"]
        for name in links:
            link = ET.SubElement(root, "link", name=name)
            inertial = ET.SubElement(link, "inertial")
            ET.SubElement(inertial, "mass", value=f"{_FLEX_LINK_MASS:g}")
            i = f"{_FLEX_LINK_INERTIA:g}"
            ET.SubElement(inertial, "inertia", ixx=i, iyy=i, izz=i, ixy="0", ixz="0", iyz="0")
        for name, (p, c), axis, xyz in zip(
            FLEX_JOINTS[side], ((parent, links[0]), (links[0], links[1])), ("0 1 0", "1 0 0"),
            (origin.get("xyz"), "0 0 0"),
        ):
            joint = ET.SubElement(root, "joint", name=name, type="revolute")
            ET.SubElement(joint, "parent", link=p)
            ET.SubElement(joint, "child", link=c)
            ET.SubElement(joint, "origin", xyz=xyz, rpy="0 0 0")
            ET.SubElement(joint, "axis", xyz=axis)
            ET.SubElement(joint, "limit", lower="-0.5", upper="0.5", effort="0", velocity="100")
            ET.SubElement(joint, "dynamics", damping=f"{flex.damping:.6g}")
        hip.find("parent").set("link", links[1])
        origin.set("xyz", "0 0 0")
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _add_flex_springs(plant: MultibodyPlant, model: ModelInstanceIndex, flex: LegFlexibility) -> None:
    for names in FLEX_JOINTS.values():
        for name in names:
            plant.AddForceElement(RevoluteSpring(plant.GetJointByName(name, model), 0.0, flex.stiffness))


@dataclasses.dataclass(frozen=True)
class SimulatedRobot:
    plant: MultibodyPlant
    scene_graph: SceneGraph
    model: ModelInstanceIndex
    index: RobotIndex


def _apply_gain_error(plant: MultibodyPlant, model: ModelInstanceIndex, err: ModelError) -> None:
    if err.gain_scale == 1.0:
        return
    for i in range(plant.num_actuators()):
        actuator = plant.get_joint_actuator(JointActuatorIndex(i))
        if actuator.model_instance() != model:
            continue
        g = actuator.get_controller_gains()
        actuator.set_controller_gains(PdControllerGains(p=g.p * err.gain_scale, d=g.d * err.gain_scale))


def apply_mass_error(plant: MultibodyPlant, plant_context, model: ModelInstanceIndex, err: ModelError) -> None:
    """Writes the mass part of ``err`` into the plant context's parameters.

    Drake keeps mass properties as context parameters, so the error is set on
    the simulated plant's context after the Diagram is built. An error that
    changes no mass (:attr:`ModelError.changes_mass`) leaves them untouched.
    """
    if not err.changes_mass:
        return
    offset = np.asarray(err.com_offset, dtype=float)
    for link in spec.LINKS:
        body = plant.GetBodyByName(link.name, model)
        M = body.default_spatial_inertia()
        I_central = M.Shift(M.get_com()).CalcRotationalInertia()
        M_new = SpatialInertia.MakeFromCentralInertia(
            M.get_mass() * err.mass_scale,
            M.get_com() + offset,
            I_central * err.mass_scale,
        )
        if link.name == spec.ROOT_LINK and err.torso_mass_kg > 0.0:
            # A solid payload sphere of 5 cm radius centred at torso_com_offset.
            payload = SpatialInertia.SolidSphereWithMass(err.torso_mass_kg, 0.05)
            M_new += payload.Shift(-np.asarray(err.torso_com_offset, dtype=float))
        body.SetSpatialInertiaInBodyFrame(plant_context, M_new)


def add_ground(plant: MultibodyPlant, tilt_rpy: tuple[float, float] = (0.0, 0.0), friction: float = 1.0) -> None:
    """A rigid ground half-space through the world origin, optionally tilted
    by roll and pitch (rad) about the world x and y axes. ``friction``
    scales its Coulomb friction (1: rubber soles on a dry floor,
    :data:`GROUND_FRICTION`)."""
    X_WG = RigidTransform(RollPitchYaw(tilt_rpy[0], tilt_rpy[1], 0.0), np.zeros(3))
    props = ProximityProperties()
    mu = CoulombFriction(GROUND_FRICTION.static_friction() * friction, GROUND_FRICTION.dynamic_friction() * friction)
    AddContactMaterial(friction=mu, properties=props)
    plant.RegisterCollisionGeometry(plant.world_body(), X_WG, HalfSpace(), "ground", props)
    # Meshcat draws no half-space, so the floor is shown as a thin slab.
    X_WSlab = X_WG @ RigidTransform([0.0, 0.0, -0.01])
    plant.RegisterVisualGeometry(
        plant.world_body(), X_WSlab, Box(12.0, 12.0, 0.02), "ground_visual", np.array([0.80, 0.80, 0.78, 1.0])
    )


def _filter_self_collisions(plant: MultibodyPlant, scene_graph: SceneGraph, model) -> None:
    """The robot does not collide with itself: only with the world."""
    bodies = [plant.get_body(b) for b in plant.GetBodyIndices(model)]
    geometries = plant.CollectRegisteredGeometries(bodies)
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeWithin(geometries)
    )


def add_simulated_robot(
    builder: DiagramBuilder,
    model_error: ModelError | None = None,
    ground_tilt_rad: tuple[float, float] = (0.0, 0.0),
    time_step: float = 1e-3,
    add_world=None,
    ground_friction: float = 1.0,
) -> SimulatedRobot:
    """Adds the simulated humanoid, the ground and (via ``add_world``, a
    callable taking the plant) any scenario objects, then finalizes.
    ``ground_friction`` scales the floor's friction (see :func:`add_ground`).

    The plant is discrete at ``time_step`` seconds with SAP (lagged
    approximation) and point contact.
    """
    config = MultibodyPlantConfig(
        time_step=time_step,
        discrete_contact_approximation="lagged",
        contact_model="point",
        penetration_allowance=1e-4,
    )
    plant, scene_graph = AddMultibodyPlant(config, builder)
    err = model_error or ModelError()
    if err.flex.stiffness > 0.0:
        parser = make_parser(plant)
        (model,) = parser.AddModelsFromString(flexible_urdf_text(err.flex), "urdf")
        _add_flex_springs(plant, model, err.flex)
    else:
        model = add_robot_model(plant)
    _apply_gain_error(plant, model, err)
    add_ground(plant, ground_tilt_rad, ground_friction)
    if add_world is not None:
        add_world(plant)
    plant.Finalize()
    _filter_self_collisions(plant, scene_graph, model)
    return SimulatedRobot(plant, scene_graph, model, RobotIndex.from_plant(plant, model))


@dataclasses.dataclass
class NominalModel:
    """The controllers' own model of the robot: a plant and its context.

    Only controllers and offline analysis touch it. It has no contact and no
    world, just the robot with a floating torso.
    """

    plant: MultibodyPlant
    model: ModelInstanceIndex
    index: RobotIndex

    def new_context(self):
        return self.plant.CreateDefaultContext()


def make_nominal_model() -> NominalModel:
    plant = MultibodyPlant(time_step=0.0)
    model = add_robot_model(plant)
    plant.Finalize()
    return NominalModel(plant, model, RobotIndex.from_plant(plant, model))
