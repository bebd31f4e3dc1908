"""The dead-reckoning estimator's 1 kHz tick as one compiled kernel.

:func:`estimator_tick` is the whole update of
:class:`handwalk.systems.estimator.DeadReckoningEstimator` on arrays: the
attitude filter (:func:`handwalk.kinematics.attitude.attitude_kernel`), the
contacts and the support foot
(:func:`handwalk.kinematics.dead_reckoning.support_kernel`), the sole poses
and the torso position (:func:`~handwalk.kinematics.dead_reckoning.place_feet_kernel`,
the legs by :func:`handwalk.kinematics.chain.axis_chain_frames`), the floor
learnt while the robot first stands (:mod:`handwalk.kinematics.ground`) and
the torso position's alpha-beta tracker
(:func:`handwalk.walking.filters.alpha_beta_kernel`). Each is the one
implementation that the Python API calls too; this module orders them. The
system around it reads the input ports and hands it the Context's state
arrays, which it updates in place.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from handwalk.constants import GRAVITY
from handwalk.kinematics.attitude import attitude_kernel, gain_at_kernel, quat_is_normalizable, quat_normalized
from handwalk.kinematics.chain import axis_chain_frames
from handwalk.kinematics.dead_reckoning import (
    footprint_kernel,
    place_feet_kernel,
    quaternion_rotation_kernel,
    sole_in_world_kernel,
    support_kernel,
)
from handwalk.kinematics.ground import lay_on_plane_kernel, level_within_kernel, mean_plane_kernel, plane_of_sole
from handwalk.util.jit import kernel
from handwalk.walking.filters import alpha_beta_kernel

#: What :func:`estimator_tick` returns.
TICK_OK, IMU_NOT_A_QUATERNION = range(2)


@dataclasses.dataclass(frozen=True)
class EstimatorLayout:
    """The constant arrays :func:`estimator_tick` reads: each leg's columns
    in the 30 joints and its axis chain (torso to sole), left then right."""

    leg_cols: np.ndarray  # (2, 6)
    axis: np.ndarray  # (2, 6)
    sign: np.ndarray  # (2, 6)
    offsets: np.ndarray  # (2, 6, 3), m
    tip: np.ndarray  # (2, 3), m
    contact_box: tuple  # (x_min, x_max, y_min, y_max) of the soles' contact area, m
    edge_margin: float  # m: a CoP this near the contact area's edge rolls its foot


@kernel
def _footprints(poses, footprints):
    """The footprint (x, y, yaw) of each sole pose (2, 12) into footprints (6)."""
    for j in range(2):
        x, y, yaw = footprint_kernel(poses[j, 0], poses[j, 3], poses[j, 9], poses[j, 10])
        footprints[3 * j], footprints[3 * j + 1], footprints[3 * j + 2] = x, y, yaw


@kernel
def estimator_tick(t, q, q_imu, gyro, forces, accel, has_accel, cops, has_cops,
                   pose, velocity, support, sole_poses, footprints, contact, fixed, sums, counts, touchdowns,
                   ground, ground_sum, ground_count, both_stood, lifted_at, attitude, last_gyro, ticks,
                   on_n, off_n, min_swing_s, gain, start_ticks, alpha, beta, dt, level_floor_rad,
                   leg_cols, axis, sign, offsets, tip, contact_box, edge_margin):
    """One tick at time ``t`` (s) from the encoders ``q`` (30), the IMU
    (quaternion, gyro, and the accelerometer when ``has_accel``), the
    foot normal forces (2) and, when ``has_cops``, the feet's CoPs in their
    sole frames (4: x, y left, then right; the rolling contact of
    :mod:`handwalk.kinematics.dead_reckoning`), updating the state arrays
    in place (their meaning: :class:`handwalk.systems.estimator.DeadReckoningEstimator`).
    Returns :data:`TICK_OK`, or :data:`IMU_NOT_A_QUATERNION` (nothing
    changed) for an IMU orientation without a finite, non-zero norm."""
    # 1. The attitude: the first tick takes the IMU as it is, the next ones
    #    the start-up gain 1/k until it falls to K.
    q_measured = (q_imu[0], q_imu[1], q_imu[2], q_imu[3])
    if not quat_is_normalizable(q_measured):
        return IMU_NOT_A_QUATERNION
    tick = int(ticks[0]) + 1
    if tick > 1:
        att = attitude_kernel((attitude[0], attitude[1], attitude[2], attitude[3]),
                              (last_gyro[0], last_gyro[1], last_gyro[2]), (gyro[0], gyro[1], gyro[2]), q_measured,
                              gain_at_kernel(tick, gain), dt)
    else:
        att = quat_normalized(q_measured)
    if tick <= start_ticks:
        ticks[0] = tick
    attitude[0], attitude[1], attitude[2], attitude[3] = att
    last_gyro[:] = gyro
    R_WT = quaternion_rotation_kernel(att)

    # 2. Contacts and the support foot.
    was_left, was_right = contact[0] > 0.5, contact[1] > 0.5
    k, left, right, touchdown = support_kernel(
        int(support[0]), was_left, was_right, forces[0], forces[1], on_n, off_n,
        t - lifted_at[0] >= min_swing_s, t - lifted_at[1] >= min_swing_s,
    )
    if left != was_left or right != was_right:
        if was_left and not left:
            lifted_at[0] = t
        if was_right and not right:
            lifted_at[1] = t
        contact[0], contact[1] = 1.0 if left else 0.0, 1.0 if right else 0.0
    if touchdown:
        touchdowns[0] += 1.0
    support[0] = k

    # 3. Sole poses (the leg chains) and the torso position, on the floor.
    soles_R, soles_p = np.empty((2, 9)), np.empty((2, 3))
    legs, axes, origins = np.empty(6), np.empty((6, 3)), np.empty((6, 3))
    for j in range(2):
        for i in range(6):
            legs[i] = q[leg_cols[j, i]]
        axis_chain_frames(axis[j], sign[j], offsets[j], tip[j], legs, soles_R[j], soles_p[j], axes, origins)
    poses = sole_poses.reshape((2, 12))
    floor = (ground[0], ground[1], ground[2], ground[3])
    # The feet roll only once the floor is held: in the first stance the
    # standing soles are laid onto the floor being learnt (step 4), and the
    # start's settling (the soles meeting a floor of unknown slope, a CoP
    # flickering to an edge) is no roll about a fixed point.
    rolls = has_cops and ground_count[0] < 0.0
    p_WT, anchor = place_feet_kernel(R_WT, soles_R, soles_p, was_left, was_right, left, right, k, poses, fixed,
                                     sums.reshape((2, 12)), counts, floor, True, cops.reshape((2, 2)), contact_box,
                                     edge_margin, rolls)

    # 4. The ground plane: the mean over the first stance (until a foot first
    #    lifts) of the plane through the anchor sole, its normal from this
    #    tick's attitude and leg chain; then held. Meanwhile the standing
    #    feet are laid onto it. Until both feet have read their load, the
    #    first tick (neither foot loaded yet, the soles where they were
    #    placed) gives a provisional plane, which steers the compensator's
    #    feet but places no sole; the mean starts afresh on the first tick
    #    on both feet.
    if ground_count[0] >= 0.0:
        starting = not left and not right and both_stood[0] == 0.0 and ground_count[0] == 0.0
        if left and right and both_stood[0] == 0.0:
            both_stood[0] = 1.0
            ground_sum[:] = 0.0
            ground_count[0] = 0.0
        if (left and right) or starting:
            r, p = soles_R[anchor], soles_p[anchor]
            R_WS, _ = sole_in_world_kernel(R_WT, p_WT, (r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8]),
                                           (p[0], p[1], p[2]))
            plane = plane_of_sole(R_WS[2], R_WS[5], R_WS[8], poses[anchor, 9], poses[anchor, 10], poses[anchor, 11])
            for i in range(4):
                ground_sum[i] += plane[i]
            ground_count[0] += 1.0
            learnt = level_within_kernel(
                mean_plane_kernel(ground_sum[0], ground_sum[1], ground_sum[2], ground_sum[3], ground_count[0]),
                level_floor_rad)
            ground[0], ground[1], ground[2], ground[3] = learnt
            if not starting:
                for j in range(2):
                    R_j, p_j = lay_on_plane_kernel(
                        learnt, (poses[j, 0], poses[j, 1], poses[j, 2], poses[j, 3], poses[j, 4], poses[j, 5],
                                 poses[j, 6], poses[j, 7], poses[j, 8]), (poses[j, 9], poses[j, 10], poses[j, 11]))
                    for i in range(9):
                        poses[j, i] = R_j[i]
                    for i in range(3):
                        poses[j, 9 + i] = p_j[i]
        elif (left or right) and both_stood[0] > 0.0:
            ground_count[0] = -1.0  # a step began: held from now on
    _footprints(poses, footprints)

    # 5. The torso position's tracker, predicting with the accelerometer
    #    (a_WT = R_WT f_I + g: the specific force in world, gravity added back).
    a_WT = np.zeros(3)
    if has_accel:
        for i in range(3):
            a_WT[i] = R_WT[3 * i] * accel[0] + R_WT[3 * i + 1] * accel[1] + R_WT[3 * i + 2] * accel[2]
        a_WT[2] -= GRAVITY
    alpha_beta_kernel(pose[9:12], velocity, np.array([p_WT[0], p_WT[1], p_WT[2]]), a_WT, dt, alpha, beta)
    for i in range(9):
        pose[i] = R_WT[i]
    return TICK_OK
