"""Dead-reckoning estimator of the torso pose, discrete at 1 kHz.

It reads only sensors: the leg encoders, the IMU (orientation, gyro and
accelerometer) and the foot normal forces. The math is in :mod:`handwalk.kinematics.attitude`
(the attitude filter) and :mod:`handwalk.kinematics.dead_reckoning` (the
support foot, the sole poses, the torso position); every value that changes
lives in the Context's discrete state.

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

from handwalk.constants import CONTROL_PERIOD_S, GRAVITY
from handwalk.kinematics.attitude import attitude_gain_at, attitude_step, quaternion_normalized
from handwalk.kinematics.ground import ground_plane_of_sole, lay_on_plane, level_within, mean_plane
from handwalk.kinematics.dead_reckoning import (
    footprint_of_pose,
    level_sole_pose,
    place_feet,
    quaternion_rotation,
    sole_in_torso_scalar,
    sole_in_world,
    support_after,
)
from handwalk.model import robot as robot_model
from handwalk.walking.filters import alpha_beta_step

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


class DeadReckoningEstimator(LeafSystem):
    """Inputs: ``joint_positions`` (30, actuator order, rad),
    ``imu_orientation`` (quaternion w x y z of R_WI, I = T the torso frame),
    ``imu_angular_velocity`` (w_WI_I, rad/s), ``foot_forces`` (normal force
    on the left and right sole, N); optional ``imu_linear_acceleration``
    (R_IW (a_WI − g), m/s², the accelerometer; unconnected, the tracker
    predicts a constant velocity).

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
        self._leg_l, self._leg_r = (robot_model.as_slice(robot_model.LEG[side]) for side in CODE_SIDE)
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
        self._q = self.DeclareVectorInputPort("joint_positions", n)
        self._imu = self.DeclareVectorInputPort("imu_orientation", 4)
        self._gyro = self.DeclareVectorInputPort("imu_angular_velocity", 3)
        self._forces = self.DeclareVectorInputPort("foot_forces", 2)
        self._accel = self.DeclareVectorInputPort("imu_linear_acceleration", 3)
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

    @staticmethod
    def _footprints_of(poses) -> list[float]:
        left = footprint_of_pose(poses[0:9], poses[9:12])
        right = footprint_of_pose(poses[12:21], poses[21:24])
        return [*left, *right]

    def _update(self, context, discrete_state):
        """One 1 ms update on plain floats (numpy costs more per call than
        the arithmetic on 3-vectors), the state updated in place."""
        q = self._q.Eval(context).tolist()
        q_imu = self._imu.Eval(context).tolist()
        w = self._gyro.Eval(context).tolist()
        f_left, f_right = self._forces.Eval(context).tolist()

        # 1. The attitude: the first tick takes the IMU as it is, the next
        #    ones the start-up gain 1/k until it falls to K.
        attitude_value = discrete_state.get_mutable_value(self._attitude)
        gyro_value = discrete_state.get_mutable_value(self._last_gyro)
        ticks_value = discrete_state.get_mutable_value(self._ticks)
        tick = int(ticks_value[0]) + 1
        if tick > 1:
            attitude = attitude_step(
                attitude_value.tolist(), gyro_value.tolist(), w, q_imu,
                attitude_gain_at(tick, self._gain), CONTROL_PERIOD_S,
            )
        else:
            attitude = quaternion_normalized(q_imu)
        if tick <= self._start_ticks:
            ticks_value[0] = tick
        attitude_value[:] = attitude
        gyro_value[:] = w
        R_WT = quaternion_rotation(attitude)

        # 2. Contacts and the support foot.
        support_value = discrete_state.get_mutable_value(self._support)
        contact_value = discrete_state.get_mutable_value(self._contact)
        old = int(support_value[0])
        left, right = contact_value.tolist()
        was = (left > 0.5, right > 0.5)
        t = context.get_time()
        lifted_value = discrete_state.get_mutable_value(self._lifted_at)
        lifted = lifted_value.tolist()
        swung = (t - lifted[0] >= self._min_swing, t - lifted[1] >= self._min_swing)
        support, contact, touchdown = support_after(
            CODE_SIDE[old], was, f_left, f_right, self._on, self._off, swung
        )
        if contact != was:
            contact_value[:] = contact
            lifted_value[:] = [t if w_ and not c else x for w_, c, x in zip(was, contact, lifted)]
        if touchdown:
            discrete_state.get_mutable_value(self._touchdowns)[0] += 1.0
        k = CODE_SIDE.index(support)
        support_value[0] = SIDE_CODE[support]

        # 3. Sole poses and the torso position.
        soles = (sole_in_torso_scalar("l", q[self._leg_l]), sole_in_torso_scalar("r", q[self._leg_r]))
        poses_value = discrete_state.get_mutable_value(self._sole_poses)
        fixed_value = discrete_state.get_mutable_value(self._fixed)
        sums_value = discrete_state.get_mutable_value(self._sums)
        counts_value = discrete_state.get_mutable_value(self._counts)
        flat = poses_value.tolist()
        sums = sums_value.tolist()
        p_WT, poses, fixed, sums, counts, anchor = place_feet(
            R_WT, soles, was, contact, k, (flat[0:12], flat[12:24]),
            [f > 0.5 for f in fixed_value.tolist()], (sums[0:12], sums[12:24]), counts_value.tolist(),
            floor=discrete_state.get_mutable_value(self._ground).tolist(),
        )
        flat = [*poses[0], *poses[1]]
        poses_value[:] = flat
        fixed_value[:] = [1.0 if f else 0.0 for f in fixed]
        sums_value[:] = [*sums[0], *sums[1]]
        counts_value[:] = counts
        discrete_state.get_mutable_value(self._footprints)[:] = self._footprints_of(flat)
        # 4. The ground plane: the mean over the first stance (until a foot
        #    first lifts) of the plane through the anchor sole, its normal
        #    from this tick's attitude and leg chain; then held.
        #    Meanwhile the standing feet are laid onto it: only their x, y,
        #    heading and the anchor's height are given at the start, their
        #    tilt is learnt. The robot starts standing on both feet, but
        #    before the plant's first step the forces read zero and in the
        #    first ticks a foot may read less than the touchdown load: until
        #    both feet have read it, the first tick (neither foot loaded yet,
        #    the soles where they were placed) gives a provisional plane, a
        #    tick with a foot unloaded neither learns nor holds, and the mean
        #    starts afresh on the first tick on both. Waiting for both
        #    instead, a foot that the compensator lifts off a slope it does
        #    not know yet never loads.
        ground_count = discrete_state.get_mutable_value(self._ground_count)
        if ground_count[0] >= 0.0:
            both_stood = discrete_state.get_mutable_value(self._ground_both_stood)
            # The start: the first tick, the feet where they were placed.
            starting = not any(contact) and both_stood[0] == 0.0 and ground_count[0] == 0.0
            sums = discrete_state.get_mutable_value(self._ground_sum)
            if all(contact) and both_stood[0] == 0.0:
                # The first tick on both feet: the start's planes served
                # until now, the mean is of standing samples only.
                both_stood[0] = 1.0
                sums[:] = [0.0, 0.0, 0.0, 0.0]
                ground_count[0] = 0.0
            if all(contact) or starting:
                R_WS = sole_in_world(R_WT, p_WT, *soles[anchor])[0]
                sums[:] = [a + b for a, b in zip(sums.tolist(), ground_plane_of_sole(R_WS, poses[anchor][9:12]))]
                ground_count[0] += 1.0
                ground = level_within(mean_plane(sums.tolist(), ground_count[0]), LEVEL_FLOOR_RAD)
                discrete_state.get_mutable_value(self._ground)[:] = ground
                # The provisional plane steers the compensator's feet; only
                # the standing mean places the soles.
                if not starting:
                    for j in (0, 1):
                        R_j, p_j = lay_on_plane(ground, poses[j][:9], poses[j][9:12])
                        poses_value[12 * j : 12 * j + 12] = (*R_j, *p_j)
                    discrete_state.get_mutable_value(self._footprints)[:] = self._footprints_of(
                        poses_value.tolist())
            elif any(contact) and both_stood[0] > 0.0:
                ground_count[0] = -1.0  # a step began: held from now on
        # 5. The torso position's tracker.
        pose_value = discrete_state.get_mutable_value(self._pose)
        velocity_value = discrete_state.get_mutable_value(self._velocity)
        a_WT = None
        if self._accel.HasValue(context):
            # a_WT = R_WT f_I + g: the specific force in world, gravity added back.
            f0, f1, f2 = self._accel.Eval(context).tolist()
            a_WT = (R_WT[0] * f0 + R_WT[1] * f1 + R_WT[2] * f2,
                    R_WT[3] * f0 + R_WT[4] * f1 + R_WT[5] * f2,
                    R_WT[6] * f0 + R_WT[7] * f1 + R_WT[8] * f2 - GRAVITY)
        p_tracked, v_tracked = alpha_beta_step(
            pose_value[9:12].tolist(), velocity_value.tolist(), p_WT, CONTROL_PERIOD_S, self._alpha, self._beta,
            a_WT)
        pose_value[:] = (*R_WT, *p_tracked)
        velocity_value[:] = v_tracked
