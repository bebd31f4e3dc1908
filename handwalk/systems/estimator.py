"""Dead-reckoning estimator of the torso pose, discrete at 1 kHz.

It reads only sensors: the leg encoders, the IMU (orientation, gyro and
accelerometer), the foot normal forces and the feet's centres of pressure.
The math is in :mod:`handwalk.kinematics.attitude` (the attitude filter) and :mod:`handwalk.kinematics.dead_reckoning` (the
support foot, the sole poses, the torso position), ordered into one
compiled tick by :mod:`handwalk.kinematics.dead_reckoning_tick`; every value
that changes lives in the Context's discrete state.

The torso position that the chain gives carries the encoders' white noise
(a tenth of a millimetre at datasheet levels), which a controller that
differentiates it would amplify by 1/dt. It is tracked by the steady-state
Kalman (alpha-beta) filter of :mod:`handwalk.walking.filters` for that noise
and the torso's acceleration, which the IMU's accelerometer measures when
it is connected (the prediction then integrates it, and lags nothing it
saw): ``torso_pose`` carries the tracked position, ``torso_velocity`` its
velocity. The sole poses are placed from the chain's
own, unfiltered position, so the filter never enters the footprints.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from handwalk.constants import CONTROL_PERIOD_S
from handwalk.kinematics.chain import AxisChain, leg_axis_chain
from handwalk.kinematics.dead_reckoning import footprint_of_pose, level_sole_pose
from handwalk.kinematics.dead_reckoning_tick import IMU_NOT_A_QUATERNION, EstimatorLayout, estimator_tick
from handwalk.kinematics.ground import ground_plane_of_sole
from handwalk.model import robot as robot_model
from handwalk.model import spec

#: A foot touches down above this normal force (N) and lifts off below the
#: second; the gap keeps a foot sharing the load from flickering, and the
#: lift-off level stays clear of an untared sensor's offset (a few N).
TOUCHDOWN_N, LIFTOFF_N = 150.0, 25.0
#: By default a foot must have been off the ground this long (s) for its
#: landing to count as a step: a landing's bounce lifts it for some tens of
#: ms, a swing for hundreds. A fast gait passes a shorter one.
MIN_SWING_S = 0.1
#: A learnt floor within this angle of level (rad, 1°) is taken as level: a
#: sole that rocks onto its toes or an edge under load (a CoM error, the
#: ankle servos' give) reads as a few mrad of slope that is not there.
LEVEL_FLOOR_RAD = math.radians(1.0)
SIDE_CODE = {"l": 0.0, "r": 1.0}
CODE_SIDE = ("l", "r")
#: A standing foot whose CoP comes this near its contact area's edge (m)
#: rolls about it (:mod:`handwalk.kinematics.dead_reckoning`): within the
#: foot F/T's CoP noise of the edge it rolls on (a millimetre at a few
#: hundred newtons), and outside the CoP's reach in walking on flat feet
#: (its ZMP margin, centimetres).
ROLL_EDGE_MARGIN_M = 0.01


class DeadReckoningEstimator(LeafSystem):
    """Inputs: ``joint_positions`` (30, actuator order, rad),
    ``imu_orientation`` (quaternion w x y z of R_WI, I = T the torso frame),
    ``imu_angular_velocity`` (w_WI_I, rad/s), ``foot_forces`` (normal force
    on the left and right sole, N); optional ``imu_linear_acceleration``
    (R_IW (a_WI − g), m/s², the accelerometer; unconnected, the tracker
    predicts a constant velocity); optional ``foot_cops`` (4: each foot's
    CoP x, y in its sole frame, left then right, m; connected, a standing
    foot rolls about its CoP once the floor is held (after the first
    stance), :mod:`handwalk.kinematics.dead_reckoning`; unconnected, a
    standing foot keeps its pose).

    Outputs (held in discrete state, sampled every 1 ms):
    ``torso_pose`` X_WT (12: R row-major, p, m), ``support`` (0 left,
    1 right), ``touchdowns`` (the number of touchdowns detected so far),
    ``footprints`` (x, y, yaw of the left then the right sole, as the robot
    believes them), ``sole_poses`` (24: X_WF of the left then the right sole,
    R row-major then p, full 3-D: on a slope they are tilted and raised),
    ``attitude`` (4: the filtered quaternion of R_WT), ``ground_plane`` (4:
    n_x, n_y, n_z, d of the floor n · p = d, :mod:`handwalk.kinematics.ground`):
    the mean, over the first stance on both feet, of the plane through the
    standing sole whose normal is the sole's z axis from the attitude and
    the leg chain (the IMU's gravity direction), level if within
    :data:`LEVEL_FLOOR_RAD`; held once a foot first lifts. It is learnt while the robot stands still and then held, so that
    a foot rolling on its toes under load cannot tilt it: a planar floor.

    ``torso_velocity``: v_WT (3, m/s) of the tracked torso position.
    ``contact`` (2): 1 for a foot that stands (its normal force rose above
    the touchdown force and has not fallen below the lift-off force), else
    0; left, right.

    ``position_gains``: (α, β) of the torso position's tracker
    (:func:`handwalk.walking.filters.alpha_beta_gains`); (1, 1) passes the
    chain's position and its difference quotient.
    ``attitude_gain``: the attitude filter's K per tick
    (:func:`handwalk.kinematics.attitude.attitude_gain`); 1 takes the IMU
    orientation as it is. ``initial_sole_poses`` (24), if given, replaces the
    level poses of ``initial_footprints``: of these, only the x, y, heading
    and the initial support sole's height are kept, the floor's tilt being
    learnt in the first stance.
    """

    def __init__(
        self,
        initial_footprints: np.ndarray,
        initial_torso_pose: np.ndarray,
        initial_support: str = "l",
        touchdown_force_n: float = TOUCHDOWN_N,
        liftoff_force_n: float = LIFTOFF_N,
        min_swing_s: float = MIN_SWING_S,
        attitude_gain: float = 1.0,
        initial_sole_poses: np.ndarray | None = None,
        position_gains: tuple[float, float] = (1.0, 1.0),
    ):
        super().__init__()
        self.set_name("estimator")
        n = robot_model.NUM_JOINTS
        if initial_support not in SIDE_CODE:
            raise ValueError(f"initial_support must be 'l' or 'r', got {initial_support!r}")
        if not 0.0 < liftoff_force_n < touchdown_force_n:
            raise ValueError(
                f"need 0 < lift-off < touchdown force, got {liftoff_force_n!r} and {touchdown_force_n!r} N"
            )
        self._on = float(touchdown_force_n)
        self._off = float(liftoff_force_n)
        if not min_swing_s >= 0.0:
            raise ValueError(f"min_swing_s must be >= 0 s, got {min_swing_s!r}")
        self._min_swing = float(min_swing_s)
        if not 0.0 < attitude_gain <= 1.0:
            raise ValueError(f"attitude_gain must be in (0, 1], got {attitude_gain!r}")
        self._gain = float(attitude_gain)
        alpha, beta = (float(g) for g in position_gains)
        if not (0.0 < alpha <= 1.0 and 0.0 < beta < 4.0 - 2.0 * alpha):
            # The alpha-beta filter is stable for 0 < α, 0 < β < 4 − 2α.
            raise ValueError(f"position_gains must give a stable tracker, got {position_gains!r}")
        self._alpha, self._beta = alpha, beta
        # Ticks of the start-up gain 1/k, after which K holds (the count stops).
        self._start_ticks = math.ceil(1.0 / self._gain) + 1
        self._layout = estimator_layout()
        self._no_accel = np.zeros(3)
        self._q = self.DeclareVectorInputPort("joint_positions", n)
        self._imu = self.DeclareVectorInputPort("imu_orientation", 4)
        self._gyro = self.DeclareVectorInputPort("imu_angular_velocity", 3)
        self._forces = self.DeclareVectorInputPort("foot_forces", 2)
        self._accel = self.DeclareVectorInputPort("imu_linear_acceleration", 3)
        self._cops = self.DeclareVectorInputPort("foot_cops", 4)
        self._no_cops = np.zeros(4)
        if initial_sole_poses is None:
            fp = np.asarray(initial_footprints, dtype=float).reshape(2, 3)
            poses = np.concatenate([np.concatenate(level_sole_pose(f.tolist())) for f in fp])
        else:
            poses = np.asarray(initial_sole_poses, dtype=float).reshape(24)
        pose0 = np.asarray(initial_torso_pose, dtype=float).reshape(12)
        self._pose = self.DeclareDiscreteState(BasicVector(pose0))
        self._velocity = self.DeclareDiscreteState(3)
        self._support = self.DeclareDiscreteState(BasicVector([SIDE_CODE[initial_support]]))
        self._sole_poses = self.DeclareDiscreteState(BasicVector(poses))
        self._footprints = self.DeclareDiscreteState(BasicVector(self._footprints_of(poses.tolist())))
        self._contact = self.DeclareDiscreteState(BasicVector([1.0, 1.0]))  # both feet down
        self._fixed = self.DeclareDiscreteState(BasicVector([1.0, 1.0]))  # both poses known
        self._sums = self.DeclareDiscreteState(24)
        self._counts = self.DeclareDiscreteState(2)
        self._touchdowns = self.DeclareDiscreteState(1)
        k0 = CODE_SIDE.index(initial_support)
        self._ground = self.DeclareDiscreteState(BasicVector(ground_plane_of_sole(
            poses[12 * k0 : 12 * k0 + 9].tolist(), poses[12 * k0 + 9 : 12 * k0 + 12].tolist())))
        self._ground_sum = self.DeclareDiscreteState(4)
        self._ground_count = self.DeclareDiscreteState(1)  # −1 once held
        self._ground_both_stood = self.DeclareDiscreteState(1)  # 1 once a sample had both feet loaded
        self._lifted_at = self.DeclareDiscreteState(BasicVector([-math.inf, -math.inf]))  # s, per foot
        # The attitude filter: estimate, last gyro reading, ticks since the
        # start (counted while the start-up gain 1/k exceeds K).
        self._attitude = self.DeclareDiscreteState(BasicVector([1.0, 0.0, 0.0, 0.0]))
        self._last_gyro = self.DeclareDiscreteState(3)
        self._ticks = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(CONTROL_PERIOD_S, 0.0, self._update)
        self.DeclareStateOutputPort("torso_pose", self._pose)
        self.DeclareStateOutputPort("torso_velocity", self._velocity)
        self.DeclareStateOutputPort("support", self._support)
        self.DeclareStateOutputPort("footprints", self._footprints)
        self.DeclareStateOutputPort("sole_poses", self._sole_poses)
        self.DeclareStateOutputPort("touchdowns", self._touchdowns)
        self.DeclareStateOutputPort("attitude", self._attitude)
        self.DeclareStateOutputPort("ground_plane", self._ground)
        self.DeclareStateOutputPort("contact", self._contact)

    @staticmethod
    def _footprints_of(poses) -> list[float]:
        left = footprint_of_pose(poses[0:9], poses[9:12])
        right = footprint_of_pose(poses[12:21], poses[21:24])
        return [*left, *right]

    def _update(self, context, discrete_state):
        """One 1 ms update: the inputs and the Context's state arrays handed
        to the compiled :func:`~handwalk.kinematics.dead_reckoning_tick.estimator_tick`,
        which updates the state in place."""
        state = discrete_state.get_mutable_value
        has_accel = self._accel.HasValue(context)
        has_cops = self._cops.HasValue(context)
        L = self._layout
        q_imu = self._imu.Eval(context)
        code = estimator_tick(
            context.get_time(), self._q.Eval(context), q_imu, self._gyro.Eval(context), self._forces.Eval(context),
            self._accel.Eval(context) if has_accel else self._no_accel, has_accel,
            self._cops.Eval(context) if has_cops else self._no_cops, has_cops,
            state(self._pose), state(self._velocity), state(self._support), state(self._sole_poses),
            state(self._footprints), state(self._contact), state(self._fixed), state(self._sums), state(self._counts),
            state(self._touchdowns), state(self._ground), state(self._ground_sum), state(self._ground_count),
            state(self._ground_both_stood), state(self._lifted_at), state(self._attitude), state(self._last_gyro),
            state(self._ticks),
            self._on, self._off, self._min_swing, self._gain, self._start_ticks, self._alpha, self._beta,
            CONTROL_PERIOD_S, LEVEL_FLOOR_RAD, L.leg_cols, L.axis, L.sign, L.offsets, L.tip, L.contact_box,
            L.edge_margin,
        )
        if code == IMU_NOT_A_QUATERNION:
            raise ValueError(f"not a quaternion of finite, non-zero norm: {tuple(q_imu.tolist())!r}")


def estimator_layout() -> EstimatorLayout:
    """The estimator tick's constant arrays (:class:`EstimatorLayout`)."""
    axis, sign, offsets, tip = AxisChain.stacked([leg_axis_chain(side) for side in CODE_SIDE])
    return EstimatorLayout(
        leg_cols=np.array([robot_model.LEG[side] for side in CODE_SIDE], dtype=np.int64),
        axis=axis, sign=sign, offsets=offsets, tip=tip, contact_box=spec.sole_contact_box(),
        edge_margin=ROLL_EDGE_MARGIN_M,
    )


def warm_up() -> None:
    """Compile (or load) the tick's kernel: one tick of a standing estimator."""
    from handwalk.scenarios.posture import initial_posture
    from handwalk.systems.hand_pose_vector import pack_pose

    posture = initial_posture()
    X = posture.X_WT
    system = DeadReckoningEstimator(posture.footprints, pack_pose(X.rotation().matrix(), X.translation()))
    context = system.CreateDefaultContext()
    system.GetInputPort("joint_positions").FixValue(context, posture.joints)
    system.GetInputPort("imu_orientation").FixValue(context, [1.0, 0.0, 0.0, 0.0])
    system.GetInputPort("imu_angular_velocity").FixValue(context, np.zeros(3))
    system.GetInputPort("foot_forces").FixValue(context, [300.0, 300.0])
    system.GetInputPort("imu_linear_acceleration").FixValue(context, [0.0, 0.0, 9.81])
    system.EvalUniquePeriodicDiscreteUpdate(context)
