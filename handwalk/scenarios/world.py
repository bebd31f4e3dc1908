"""Objects of the world around the robot, one small ``add_*`` function each.

Each function adds its bodies and geometry to the simulated plant before it
is finalized (the ``add_world`` hook of :func:`add_simulated_robot`). The
controllers never see these objects: they reach them only through the
robot's own sensors.

The person (:func:`add_person`) leads the robot by the hand (paper Sec. 7.3,
Fig. 7): the person's hand is a body driven along a walking path by stiff
servos, and the person's arm is a spring-damper, a Drake
``LinearBushingRollPitchYaw`` between the person's hand and the robot's hand
TCP. The force is physical, so the robot's wrist F/T sensor reads it.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.geometry import Box, ProximityProperties, Sphere
from pydrake.math import RigidTransform
from pydrake.multibody.plant import CoulombFriction, MultibodyPlant
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    LinearBushingRollPitchYaw,
    PdControllerGains,
    PrismaticJoint,
    RevoluteJoint,
    SpatialInertia,
    UnitInertia,
)
from pydrake.geometry import AddContactMaterial
from pydrake.systems.framework import DiagramBuilder

from handwalk.model.plant import GROUND_FRICTION
from handwalk.model import spec

CHAIR_BODY = "chair"
_GREY = np.array([0.35, 0.35, 0.38, 1.0])
_WOOD = np.array([0.62, 0.45, 0.28, 1.0])


@dataclasses.dataclass(frozen=True)
class ChairGeometry:
    """An office chair seen from behind: a seat, a backrest the hands push
    on, four legs ending in low-friction feet (m, kg). The chair frame K
    sits on the floor below the backrest's rear face, x forward."""

    mass_kg: float = 6.0
    seat_size: tuple[float, float, float] = (0.45, 0.5, 0.05)
    seat_height: float = 0.45
    backrest_size: tuple[float, float, float] = (0.03, 0.6, 0.4)
    backrest_bottom: float = 0.58
    foot_radius: float = 0.015

    def parts(self) -> list[tuple[str, tuple[float, float, float], np.ndarray, float]]:
        """(name, box size, centre p_K, mass fraction) of each solid part."""
        sx, sy, sz = self.seat_size
        bx, by, bz = self.backrest_size
        leg = (0.03, 0.03, self.seat_height - 0.5 * sz - 2 * self.foot_radius)
        legs = [
            (f"leg_{i}", leg, np.array([x, y, 2 * self.foot_radius + 0.5 * leg[2]]), 0.05)
            for i, (x, y) in enumerate(self.foot_points())
        ]
        return [
            ("seat", self.seat_size, np.array([0.5 * sx, 0.0, self.seat_height]), 0.5),
            ("backrest", self.backrest_size, np.array([0.5 * bx, 0.0, self.backrest_bottom + 0.5 * bz]), 0.3),
            *legs,
        ]

    def foot_points(self) -> list[tuple[float, float]]:
        sx, sy, _ = self.seat_size
        return [(x, y) for x in (0.03, sx - 0.03) for y in (0.5 * sy - 0.03, -0.5 * sy + 0.03)]


def chair_contact_friction(combined: float, ground: CoulombFriction = GROUND_FRICTION) -> CoulombFriction:
    """The feet's friction that makes Drake's combined coefficient with the
    ground, 2 μ₁μ₂ / (μ₁ + μ₂), equal ``combined`` when sliding (static: at
    least as much)."""
    def foot(mu_g: float) -> float:
        if not 0.0 < combined < 2.0 * mu_g:
            raise ValueError(f"a combined friction of {combined} is not reachable against the ground's {mu_g}")
        return combined * mu_g / (2.0 * mu_g - combined)
    dynamic = foot(ground.dynamic_friction())
    return CoulombFriction(max(foot(ground.static_friction()), dynamic), dynamic)


def add_chair(plant: MultibodyPlant, X_WK: RigidTransform, geometry: ChairGeometry = ChairGeometry(),
              friction: float = 0.1):
    """A free chair (Sec. 7.2, Fig. 6) at X_WK: its mass properties from its
    boxes, point-contact feet of combined friction ``friction`` with the
    ground, and a backrest and seat that the robot touches. Returns the body;
    its default pose is X_WK."""
    total = geometry.mass_kg
    parts = geometry.parts()
    mass = np.array([m for *_, m in parts])
    mass = total * mass / mass.sum()
    com = sum(m * p for m, (_, _, p, _) in zip(mass, parts)) / total
    # Each box's central inertia, moved to the chair's CoM (parallel axes).
    I = np.zeros((3, 3))
    for m, (_, size, p, _) in zip(mass, parts):
        a, b, c = size
        d = p - com
        I += m * (np.diag([b * b + c * c, a * a + c * c, a * a + b * b]) / 12.0 + (d @ d) * np.eye(3) - np.outer(d, d))
    G = I / total
    instance = plant.AddModelInstance(CHAIR_BODY)
    body = plant.AddRigidBody(
        CHAIR_BODY, instance, SpatialInertia(total, np.zeros(3), UnitInertia(G[0, 0], G[1, 1], G[2, 2], G[0, 1], G[0, 2], G[1, 2]))
    )
    # Geometry is placed in the body frame B, at the CoM, K = B shifted by com.
    X_BK = RigidTransform(-com)
    solid = ProximityProperties()
    AddContactMaterial(friction=CoulombFriction(0.6, 0.5), properties=solid)
    for (name, size, p, _), colour in zip(parts, [_GREY, _WOOD] + [_GREY] * 4):
        X_BP = X_BK @ RigidTransform(p)
        plant.RegisterVisualGeometry(body, X_BP, Box(*size), f"chair_{name}_visual", colour)
        if name in ("seat", "backrest"):
            plant.RegisterCollisionGeometry(body, X_BP, Box(*size), f"chair_{name}", solid)
    feet = ProximityProperties()
    AddContactMaterial(friction=chair_contact_friction(friction), properties=feet)
    for i, (x, y) in enumerate(geometry.foot_points()):
        X_BF = X_BK @ RigidTransform([x, y, geometry.foot_radius])
        plant.RegisterCollisionGeometry(body, X_BF, Sphere(geometry.foot_radius), f"chair_foot_{i}", feet)
        plant.RegisterVisualGeometry(body, X_BF, Sphere(geometry.foot_radius), f"chair_foot_{i}_visual", _GREY)
    plant.SetDefaultFloatingBaseBodyPose(body, X_WK @ RigidTransform(com))
    return body


def hand_front_x(hand_poses: np.ndarray) -> float:
    """The forward-most world x (m) of the two hands' collision boxes (palm
    and finger), for hand TCP poses in the 24-vector layout: where a
    backrest just touches them. The finger slides along the hand's y axis,
    which leaves its front where it is."""
    from handwalk.systems.hand_pose_vector import unpack_hand

    gripper = next(j for j in spec.JOINTS if j.name == "r_gripper")
    boxes = []  # (half size, centre in the hand frame)
    for name, p_HL in (("r_hand", np.zeros(3)), ("r_finger", np.asarray(gripper.p_PJ, dtype=float))):
        link = next(k for k in spec.LINKS if k.name == name)
        boxes.append((0.5 * np.asarray(link.shape.size, dtype=float), p_HL + np.asarray(link.p_LS, dtype=float)))
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    tcp_H = np.array([0.0, 0.0, -spec.HAND_TCP])
    xs = []
    for s in ("l", "r"):
        R_WH, p_WTcp = unpack_hand(np.asarray(hand_poses, dtype=float), s)  # the TCP frame has the hand's axes
        p_WH = p_WTcp - R_WH @ tcp_H
        for half, centre in boxes:
            xs.append((p_WH + (centre + signs * half) @ R_WH.T)[:, 0].max())
    return float(max(xs))


@dataclasses.dataclass(frozen=True)
class ArmImpedance:
    """The impedance of the person's arm at the hand, isotropic.

    Human hand stiffness in a maintained posture is a few hundred N/m and
    the hand's viscosity 5–30 N·s/m (Mussa-Ivaldi, Hogan and Bizzi 1985,
    J. Neurosci. 5(10): stiffness ellipses of roughly 200–800 N/m; Tsuji,
    Morasso, Goto and Ito 1995, Biol. Cybern. 72: stiffness of the same
    order and viscosity about 5–30 N·s/m); the wrist's rotational stiffness
    is of the order of 1–10 N·m/rad, higher when gripping (Formica, Charles,
    Zipp, Hogan and Krebs 2012, J. Neurophysiol. 107: passive wrist
    stiffness about 1 N·m/rad).

    stiffness_n_m, damping_n_s_m: translational (N/m, N·s/m).
    torque_stiffness_nm_rad, torque_damping_nm_s_rad: rotational, per
        roll-pitch-yaw angle of the bushing (N·m/rad, N·m·s/rad).
    """

    stiffness_n_m: float = 300.0
    damping_n_s_m: float = 20.0
    torque_stiffness_nm_rad: float = 8.0
    torque_damping_nm_s_rad: float = 0.3


@dataclasses.dataclass(frozen=True)
class PersonPath:
    """The person's hand path in world, from its start pose: ``forward_m``
    straight along the start heading (world +x), a turn of ``turn_deg``
    (positive to the left) along an arc of ``turn_radius_m``, then
    ``then_m`` straight, and a stop. The arc length follows one
    minimum-jerk profile (Flash and Hogan 1985) from ``start_s``, whose
    peak speed is ``peak_speed_m_s`` (the mean is 8/15 of it); the hand's
    yaw follows the path's heading.

    The person waits for the robot (:func:`person_pace`): the profile runs
    on a clock of the person's own, which slows down while the pull of the
    arm is above ``yield_force_n`` and stops at ``stop_force_n`` (N), as a
    person leading someone by the hand slows for a partner who lags. With
    ``stop_force_n`` infinite the person walks the profile on time,
    whatever the robot does.
    """

    forward_m: float = 2.0
    turn_deg: float = 90.0
    turn_radius_m: float = 0.5
    then_m: float = 1.0
    peak_speed_m_s: float = 0.25
    start_s: float = 2.0
    yield_force_n: float = 10.0
    stop_force_n: float = 25.0

    @property
    def length_m(self) -> float:
        return self.forward_m + abs(math.radians(self.turn_deg)) * self.turn_radius_m + self.then_m

    @property
    def duration_s(self) -> float:
        """The walk's duration: the minimum-jerk peak speed is 15/8 of the mean."""
        return 15.0 / 8.0 * self.length_m / self.peak_speed_m_s


def minimum_jerk(t: np.ndarray, duration_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The minimum-jerk progress from 0 to 1 over ``duration_s`` (s):
    σ = 10τ³ − 15τ⁴ + 6τ⁵ with τ = t / T clipped to [0, 1], and dσ/dt (1/s)."""
    tau = np.clip(np.asarray(t, dtype=float) / duration_s, 0.0, 1.0)
    sigma = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
    rate = 30.0 * tau**2 * (1.0 - tau) ** 2 / duration_s
    return sigma, rate


def path_pose(s: np.ndarray, path: PersonPath) -> tuple[np.ndarray, np.ndarray]:
    """Offset (x, y, yaw) from the start pose (m, m, rad; world axes, start
    heading +x) at arc length ``s`` (m) along ``path``, and its derivative
    with respect to s (the unit tangent and the curvature)."""
    s = np.clip(np.asarray(s, dtype=float), 0.0, path.length_m)
    turn = math.radians(path.turn_deg)
    r = path.turn_radius_m
    arc = abs(turn) * r
    side = math.copysign(1.0, turn) if turn != 0.0 else 0.0
    a = np.clip(s - path.forward_m, 0.0, arc)  # along the arc
    b = np.clip(s - path.forward_m - arc, 0.0, None)  # after it
    heading = side * a / r if r > 0.0 else np.zeros_like(s)
    heading = np.where(s > path.forward_m + arc, turn, heading)
    # The arc about the centre (forward_m, side · r).
    x = np.minimum(s, path.forward_m) + r * np.sin(np.abs(heading))
    y = side * r * (1.0 - np.cos(heading))
    x = x + b * math.cos(turn)
    y = y + b * math.sin(turn)
    on_arc = (s > path.forward_m) & (s <= path.forward_m + arc)
    d_heading = np.where(on_arc, side / r if r > 0.0 else 0.0, 0.0)
    pose = np.stack([x, y, heading], axis=-1)
    d_pose = np.stack([np.cos(heading), np.sin(heading), d_heading], axis=-1)
    return pose, d_pose


def person_pace(felt_force_n: float, path: PersonPath) -> float:
    """How fast the person's clock runs (1 = the profile on time, 0 =
    waiting) for the pull ``felt_force_n`` (N) of the arm: 1 up to
    ``path.yield_force_n``, falling linearly to 0 at ``path.stop_force_n``."""
    f0, f1 = path.yield_force_n, path.stop_force_n
    if felt_force_n <= f0 or math.isinf(f1):
        return 1.0
    if felt_force_n >= f1:
        return 0.0
    return (f1 - felt_force_n) / (f1 - f0)


def person_hand_offsets(t: np.ndarray, path: PersonPath) -> tuple[np.ndarray, np.ndarray]:
    """The person's hand offset (x, y, yaw) from its start pose at times
    ``t`` (s), ``(N, 3)``, and its time derivative (m/s, rad/s)."""
    sigma, rate = minimum_jerk(np.asarray(t, dtype=float) - path.start_s, path.duration_s)
    pose, d_pose = path_pose(sigma * path.length_m, path)
    return pose, d_pose * (rate * path.length_m)[..., None]


@dataclasses.dataclass(frozen=True)
class Person:
    """Handles to a person added by :func:`add_person`."""

    model: object  # ModelInstanceIndex
    hand_body_name: str
    bushing: LinearBushingRollPitchYaw
    path: PersonPath
    X_WH0: RigidTransform  # the robot's and the person's hand at the start


#: Servo gains of the person's hand drive (prismatic x, y in N/m, N·s/m;
#: yaw in N·m/rad, N·m·s/rad): stiff enough that the arm's force of some
#: 10 N moves the hand less than a millimetre off its path.
PERSON_DRIVE_GAINS = ((2.0e4, 4.0e2), (2.0e4, 4.0e2), (4.0e2, 8.0))


def add_person(
    plant: MultibodyPlant,
    robot_hand_frame,
    X_WH0: RigidTransform,
    path: PersonPath = PersonPath(),
    impedance: ArmImpedance = ArmImpedance(),
) -> Person:
    """Adds the person to ``plant`` (not yet finalized): the hand, a 0.5 kg
    body on a servoed x–y–yaw carriage at the height of ``X_WH0`` (world),
    and the arm, a bushing from the person's hand frame (at ``X_WH0`` at
    the start) to ``robot_hand_frame`` (the robot's hand TCP, also at
    ``X_WH0`` when the robot stands in its initial posture), so the arm
    starts relaxed. Drive it with :func:`connect_person_drive`."""
    model = plant.AddModelInstance("person")
    carriage_inertia = SpatialInertia(1.0, np.zeros(3), UnitInertia.SolidSphere(0.02))
    bx = plant.AddRigidBody("person_carriage_x", model, carriage_inertia)
    by = plant.AddRigidBody("person_carriage_y", model, carriage_inertia)
    hand = plant.AddRigidBody("person_hand", model, SpatialInertia.SolidBoxWithMass(0.5, 0.08, 0.1, 0.03))
    X_WP = RigidTransform(X_WH0.translation())  # world-aligned, at the start point
    anchor = plant.AddFrame(_fixed_frame("person_anchor", plant.world_frame(), X_WP))
    jx = plant.AddJoint(PrismaticJoint("person_x", anchor, bx.body_frame(), [1.0, 0.0, 0.0]))
    jy = plant.AddJoint(PrismaticJoint("person_y", bx.body_frame(), by.body_frame(), [0.0, 1.0, 0.0]))
    jyaw = plant.AddJoint(RevoluteJoint("person_yaw", by.body_frame(), hand.body_frame(), [0.0, 0.0, 1.0]))
    for joint, (kp, kd) in zip((jx, jy, jyaw), PERSON_DRIVE_GAINS):
        actuator = plant.AddJointActuator(f"{joint.name()}_drive", joint)
        actuator.set_controller_gains(PdControllerGains(p=kp, d=kd))
    # The grip: frame A on the person's hand, oriented as the robot's TCP.
    grip = plant.AddFrame(
        _fixed_frame("person_grip", hand.body_frame(), RigidTransform(X_WH0.rotation(), np.zeros(3)))
    )
    k, d = impedance.stiffness_n_m, impedance.damping_n_s_m
    kr, dr = impedance.torque_stiffness_nm_rad, impedance.torque_damping_nm_s_rad
    bushing = plant.AddForceElement(
        LinearBushingRollPitchYaw(grip, robot_hand_frame, [kr] * 3, [dr] * 3, [k] * 3, [d] * 3)
    )
    plant.RegisterVisualGeometry(hand, RigidTransform(), Sphere(0.04), "person_hand_visual",
                                 np.array([0.93, 0.75, 0.60, 1.0]))
    plant.RegisterVisualGeometry(hand, RigidTransform([0.0, 0.0, 0.25]), Box(0.05, 0.05, 0.45),
                                 "person_forearm_visual", np.array([0.30, 0.45, 0.70, 0.6]))
    return Person(model, "person_hand", bushing, path, X_WH0)


def _fixed_frame(name, parent, X_PF):
    return FixedOffsetFrame(name, parent, X_PF)


def connect_person_drive(builder: DiagramBuilder, plant: MultibodyPlant, person: Person):
    """Feeds the person's servos [q_d; v_d] along its path, at the pace the
    arm's pull allows (:class:`handwalk.systems.person_walker.PersonWalker`).
    Returns the walker."""
    from handwalk.systems.person_walker import PersonWalker

    grip, tcp = person.bushing.frameA(), person.bushing.frameC()
    walker = builder.AddSystem(PersonWalker(
        grip.body(), tcp.body(), grip.GetFixedPoseInBodyFrame().translation(),
        tcp.GetFixedPoseInBodyFrame().translation(), person.bushing.force_stiffness_constants()[0], person.path,
    ))
    builder.Connect(plant.get_body_poses_output_port(), walker.GetInputPort("body_poses"))
    builder.Connect(walker.GetOutputPort("desired_state"), plant.get_desired_state_input_port(person.model))
    return walker


def person_hand_pose(plant: MultibodyPlant, plant_context, person: Person) -> RigidTransform:
    """X_WA: the person's grip frame in world (ground truth, for metrics)."""
    return plant.GetFrameByName("person_grip", person.model).CalcPoseInWorld(plant_context)


def bushing_force_on_robot(plant: MultibodyPlant, plant_context, person: Person) -> np.ndarray:
    """The force (N, world) that the person's arm exerts on the robot's hand."""
    F = person.bushing.CalcBushingSpatialForceOnFrameC(plant_context)
    R_WC = person.bushing.frameC().CalcRotationMatrixInWorld(plant_context)
    return R_WC.matrix() @ F.translational()
