"""The dead-reckoning estimator system (handwalk.systems.estimator) against
ground truth on synthetic walks with known answers.

A walk is made up here: footprints on a plane (level or tilted), a torso
that sways over them and turns at a constant body rate, swing feet that lift
4 cm. The encoders are what the closed-form leg IK gives for the true torso
and foot poses, the IMU reads the true attitude and rate, the foot forces
follow the phases. The estimator must recover the true torso pose and the
true sole poses: exactly without noise, within a stated bound with the
default sensor noise.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from pydrake.math import RollPitchYaw, RotationMatrix

from handwalk.kinematics.attitude import attitude_error_std, attitude_gain
from handwalk.kinematics.dead_reckoning import quaternion_rotation
from handwalk.kinematics.leg_ik import solve_leg_ik
from handwalk.model import robot, spec
from handwalk.scenarios.posture import initial_posture
from handwalk.systems.estimator import CODE_SIDE, DeadReckoningEstimator
from handwalk.systems.hand_pose_vector import pack_pose

H = 1e-3
PERIOD, DOUBLE_SUPPORT = 0.8, 0.2  # s, fraction
TORSO_HEIGHT = robot.NOMINAL_TORSO_HEIGHT


def _quaternion(R: np.ndarray) -> np.ndarray:
    return RotationMatrix(R).ToQuaternion().wxyz()


def _exp(theta: np.ndarray) -> np.ndarray:
    """Rodrigues' formula, numpy (the test's own)."""
    angle = np.linalg.norm(theta)
    if angle == 0.0:
        return np.eye(3)
    k = theta / angle
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


class SyntheticWalk:
    """Ground truth of a walk of ``steps`` steps of ``length`` m on a plane
    through the origin tilted by ``tilt`` (roll, pitch; rad), starting with
    the right foot, standing 0.3 s before and after."""

    def __init__(self, steps: int = 4, length: float = 0.1, tilt=(0.0, 0.0), rate=(0.0, 0.0, 0.01)):
        self.R_WG = RollPitchYaw(tilt[0], tilt[1], 0.0).ToRotationMatrix().matrix()
        self.steps, self.length = steps, length
        self.w_T = np.asarray(rate, dtype=float)  # body rate of the torso (rad/s)
        posture = initial_posture()
        self.foot_y = 0.5 * abs(posture.footprints[0][1] - posture.footprints[1][1])
        self.start, self.end = 0.3, 0.3 + steps * PERIOD
        self.duration = self.end + 0.3
        # Footprints in the ground plane's frame G: x forward, y left.
        self.places = {"l": [0.0], "r": [0.0]}
        for i in range(steps):
            side = "r" if i % 2 == 0 else "l"
            self.places[side].append((i + 1) * length)
        self.R_WT0 = self.R_WG @ RollPitchYaw(0.01, -0.01, 0.0).ToRotationMatrix().matrix()

    def _on_ground(self, x: float, y: float, lift: float = 0.0) -> np.ndarray:
        return self.R_WG @ np.array([x, y, lift])

    def phase(self, t: float):
        """(step index or None, fraction of the swing or None)."""
        if t < self.start or t >= self.end:
            return None, None
        i = int((t - self.start) // PERIOD)
        s = (t - self.start - i * PERIOD) / PERIOD
        ds = DOUBLE_SUPPORT / 2
        if s < ds or s > 1 - ds:
            return i, None
        return i, (s - ds) / (1 - 2 * ds)

    def sole(self, side: str, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The true X_WF of the ``side`` sole at t."""
        y = self.foot_y if side == "l" else -self.foot_y
        places = self.places[side]
        i, swing = self.phase(t)
        done = 0 if t < self.start else (self.steps if t >= self.end else i)
        # Steps taken by this side before step i, and whether step i is its.
        moving = i is not None and (("r" if i % 2 == 0 else "l") == side)
        count = sum(1 for j in range(done) if ("r" if j % 2 == 0 else "l") == side)
        x = places[count]
        if moving:
            s = swing if swing is not None else (0.0 if (t - self.start - i * PERIOD) / PERIOD < 0.5 else 1.0)
            x = places[count] + s * (places[count + 1] - places[count])
            lift = 0.04 * math.sin(math.pi * s)
            return self.R_WG, self._on_ground(x, y, lift)
        return self.R_WG, self._on_ground(x, y)

    def forces(self, t: float) -> tuple[float, float]:
        i, swing = self.phase(t)
        if swing is None:
            return 275.0, 275.0
        return (0.0, 550.0) if i % 2 == 1 else (550.0, 0.0)

    def torso(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        R = self.R_WT0 @ _exp(self.w_T * t)
        (_, p_l), (_, p_r) = self.sole("l", t), self.sole("r", t)
        mid = 0.5 * (p_l + p_r)
        mid = self.R_WG @ np.array([(self.R_WG.T @ mid)[0], 0.0, 0.0])
        sway = 0.03 * math.sin(math.pi * max(0.0, t - self.start) / PERIOD)
        p = mid + self.R_WG @ np.array([0.0, sway, 0.0]) + np.array([0.0, 0.0, TORSO_HEIGHT])
        return R, p

    @functools.cached_property
    def samples(self) -> dict:
        """Every tick's truth: t, torso R_WT and p_WT, joint angles q (leg
        IK of the true torso and soles, batched), foot forces."""
        t = np.arange(round(self.duration / H)) * H
        torso = [self.torso(tk) for tk in t]
        R_WT = np.array([R for R, _ in torso])
        p_WT = np.array([p for _, p in torso])
        q = np.tile(robot.nominal_joint_angles(), (len(t), 1))
        for side in CODE_SIDE:
            soles = [self.sole(side, tk) for tk in t]
            R_WF = np.array([R for R, _ in soles])
            p_WF = np.array([p for _, p in soles])
            R_TW = np.swapaxes(R_WT, 1, 2)
            solution = solve_leg_ik(side, R_TW @ R_WF, np.einsum("nij,nj->ni", R_TW, p_WF - p_WT))
            assert np.all(solution.reachable)
            q[:, robot.LEG[side]] = solution.q
        forces = np.array([self.forces(tk) for tk in t])
        return {"t": t, "R_WT": R_WT, "p_WT": p_WT, "q": q, "forces": forces}


def _torso_velocity(walk: SyntheticWalk, t: np.ndarray) -> np.ndarray:
    """v_WT (N, 3, m/s) of the walk's true torso, by a central difference
    of 1 µs on its analytic position."""
    h = 1e-6
    return np.array([(walk.torso(tk + h)[1] - walk.torso(tk - h)[1]) / (2 * h) for tk in t])


def _run(walk: SyntheticWalk, noise=None, gain: float = 1.0, seed: int = 0, position_gains=(1.0, 1.0),
         accelerometer: bool = False, cops=None):
    """Runs the estimator over the walk; returns the torso position errors
    (N, 3, m), the final sole poses (believed, true), the touchdowns, the
    footprints, the ground plane and the torso velocity estimates (N, 3, m/s).
    With ``accelerometer`` the IMU also reads the specific force R_WTᵀ (a − g)
    of the tick's mean acceleration a (plus ``noise.accelerometer_m_s2``).
    With ``cops``, a function of t giving the feet's CoPs (4: x, y in each
    sole frame, left then right, m), the foot F/T's CoPs are connected."""
    rng = np.random.default_rng(seed)
    R0, p0 = walk.torso(0.0)
    footprints = []
    for side in CODE_SIDE:
        R_WF, p_WF = walk.sole(side, 0.0)
        footprints.append([p_WF[0], p_WF[1], math.atan2(R_WF[1, 0], R_WF[0, 0])])
    # Told the soles' positions and headings, not the floor's tilt.
    poses = np.concatenate([np.concatenate([np.eye(3).ravel(), walk.sole(s, 0.0)[1]]) for s in CODE_SIDE])
    est = DeadReckoningEstimator(np.array(footprints), pack_pose(R0, p0), attitude_gain=gain,
                                 initial_sole_poses=poses, position_gains=position_gains)
    context = est.CreateDefaultContext()
    errors, velocities = [], []
    step = None if noise is None else noise.encoder_step_rad
    truth = walk.samples
    if accelerometer:
        v_true = _torso_velocity(walk, truth["t"])
        a_true = np.vstack([np.zeros(3), np.diff(v_true, axis=0) / H])
    for k, t in enumerate(truth["t"]):
        q = truth["q"][k]
        R_WT = truth["R_WT"][k]
        if accelerometer:
            f_I = truth["R_WT"][k].T @ (a_true[k] - np.array([0.0, 0.0, -9.81]))
            if noise is not None:
                f_I = f_I + rng.normal(0.0, noise.accelerometer_m_s2, 3)
            est.GetInputPort("imu_linear_acceleration").FixValue(context, f_I)
        w = walk.w_T.copy()
        if noise is not None:
            q = q + rng.normal(0.0, noise.encoder_rad, q.size)
            q = np.round(q / step) * step
            R_WT = R_WT @ _exp(rng.normal(0.0, noise.imu_orientation_rad, 3))
            w = w + rng.normal(0.0, noise.gyro_rad_s, 3)
        est.GetInputPort("joint_positions").FixValue(context, q)
        est.GetInputPort("imu_orientation").FixValue(context, _quaternion(R_WT))
        est.GetInputPort("imu_angular_velocity").FixValue(context, w)
        est.GetInputPort("foot_forces").FixValue(context, truth["forces"][k])
        if cops is not None:
            est.GetInputPort("foot_cops").FixValue(context, cops(t))
        context.SetTime(t)
        context.SetDiscreteState(est.EvalUniquePeriodicDiscreteUpdate(context))
        pose = est.GetOutputPort("torso_pose").Eval(context)
        errors.append(pose[9:12] - truth["p_WT"][k])
        velocities.append(est.GetOutputPort("torso_velocity").Eval(context).copy())
    t_end = truth["t"][-1]
    believed = est.GetOutputPort("sole_poses").Eval(context).reshape(2, 12)
    true = np.array([np.concatenate([walk.sole(s, t_end)[0].ravel(), walk.sole(s, t_end)[1]]) for s in CODE_SIDE])
    touchdowns = int(est.GetOutputPort("touchdowns").Eval(context)[0])
    footprints = est.GetOutputPort("footprints").Eval(context).reshape(2, 3)
    ground = est.GetOutputPort("ground_plane").Eval(context)
    return np.array(errors), believed, true, touchdowns, footprints, ground, np.array(velocities)


@pytest.mark.parametrize("tilt_deg", [(0.0, 0.0), (3.0, -3.0)])
def test_noise_free_readings_give_the_true_torso_and_soles_through_the_steps(tilt_deg):
    """Without noise the estimator is exact (to 1e-9 m) through four steps
    forward, on a level floor and on one tilted 3° in roll and −3° in pitch,
    told only the soles' starting positions (level orientations): the
    floor's slope is learnt from the chain and the IMU in the first stance,
    the soles' heights and tilts follow; the torso turns slowly; every step
    is one touchdown, and the footprints are the soles' x, y and heading."""
    walk = SyntheticWalk(tilt=tuple(math.radians(a) for a in tilt_deg))
    errors, believed, true, touchdowns, footprints, ground, _ = _run(walk)
    assert np.abs(errors).max() < 1e-9
    np.testing.assert_allclose(believed, true, atol=1e-9)
    assert touchdowns == walk.steps
    for k in range(2):
        R = true[k, :9].reshape(3, 3)
        np.testing.assert_allclose(footprints[k], [true[k, 9], true[k, 10], math.atan2(R[1, 0], R[0, 0])],
                                   atol=1e-9)
    if any(tilt_deg):  # the slope really raised the feet that walked forward
        assert abs(true[0, 11]) > 0.01
    # The floor learnt in the first stance: normal R_WG e_z through the origin.
    np.testing.assert_allclose(ground, [*walk.R_WG[:, 2], 0.0], atol=1e-9)


@pytest.mark.parametrize("tilt_deg", [(3.0, 0.0), (-3.0, 0.0), (0.0, 3.0), (3.0, -3.0)])
def test_a_cop_at_the_edge_while_the_floor_is_learnt_turns_no_sole(tilt_deg):
    """In the first stance the standing soles lie on the floor being learnt:
    a CoP read at a corner of the contact area then (the start's settling on
    a floor of unknown slope) is no roll. The estimator, told level soles on
    a tilted floor, stays exact (1e-9 m) through the steps, as it does with
    the CoPs unconnected; rolling the level sole about that corner to its
    measured tilt would have moved its origin by the corner's lever times
    the tilt, millimetres. After the first stance the CoPs sit at the sole
    centres, where no foot rolls."""
    box = spec.sole_contact_box()
    walk = SyntheticWalk(tilt=tuple(math.radians(a) for a in tilt_deg))
    corners = np.array([box[1], box[2], box[0], box[3]])  # left at its front-right, right at its back-left

    def cops(t):
        return corners if t < walk.start else np.zeros(4)

    errors, believed, true, touchdowns, *_ = _run(walk, cops=cops)
    assert np.abs(errors).max() < 1e-9
    np.testing.assert_allclose(believed, true, atol=1e-9)
    assert touchdowns == walk.steps


def test_with_default_noise_the_filtered_estimate_stays_within_its_bound():
    """With the default noise (encoders 0.2 mrad and 2^17 counts, IMU
    orientation 2 mrad, gyro 5 mrad/s), over four steps:

    * with the attitude filter, the torso position error's RMS per axis is
      under 0.4 mm: the filtered attitude error (attitude_error_std, 0.1 mrad)
      times the 0.7 m leg adds under 0.1 mm, and the encoders (0.2 mrad on six
      joints of levers under 0.7 m) under 0.35 mm; the final sole poses are
      within 1 mm of the truth;
    * with the IMU orientation taken as it is (K = 1), the RMS is at least
      twice as large: 2 mrad × 0.7 m = 1.4 mm of white error alone.
    """
    from handwalk.systems.sensors import SensorNoise

    noise = SensorNoise(encoder_rad=2e-4, encoder_counts_per_rev=2**17, imu_orientation_rad=2e-3, gyro_rad_s=5e-3)
    gain = attitude_gain(noise.gyro_rad_s, noise.imu_orientation_rad, H)
    assert attitude_error_std(gain, noise.gyro_rad_s, noise.imu_orientation_rad, H) * 0.7 < 1e-4
    walk = SyntheticWalk()
    filtered, believed, true, touchdowns, _, ground, _ = _run(walk, noise, gain, seed=41)
    raw, *_ = _run(walk, noise, 1.0, seed=41)
    rms_filtered = np.sqrt(np.mean(filtered**2, axis=0))
    rms_raw = np.sqrt(np.mean(raw**2, axis=0))
    assert np.all(rms_filtered < 4e-4)
    assert np.all(np.abs(believed[:, 9:] - true[:, 9:]) < 1e-3)
    assert touchdowns == walk.steps
    assert np.all(rms_raw[:2] > 2 * rms_filtered[:2]), (rms_raw, rms_filtered)
    # The floor's normal, averaged over the first 0.3 s of stance: within
    # 4 × the filtered attitude error (0.1 mrad) of vertical.
    assert math.acos(min(1.0, ground[2])) < 4e-4


def test_the_torso_tracker_cuts_the_velocity_noise_without_lag():
    """With the default noise (accelerometer 0.05 m/s² included), over two
    steps, the torso position tracked with the accelerometer by the
    steady-state Kalman gains for the encoders' noise through the leg chain
    (torso_position_noise) and the prediction's error (the accelerometer's
    noise, gravity tilted by the IMU's orientation noise, 0.02 m/s² of model
    error, as the scenarios set them):

    * its velocity error against the truth is within twice the Kalman
      filter's predicted σ_v (the Riccati solution, scipy): the prediction
      integrates the measured acceleration, so the walk's accelerations
      (up to tens of m/s² at its phase changes) leave no lag;
    * that is at least 20 × smaller than the raw difference quotient's
      error, √2 σ / T for σ of position noise;
    * the position error's RMS is no larger than the raw chain's, and the
      sole poses, placed from the raw chain, are within 1 mm.
    """
    from scipy.linalg import solve_discrete_are

    from handwalk.kinematics.dead_reckoning import torso_position_noise
    from handwalk.systems.sensors import SensorNoise
    from handwalk.walking.filters import alpha_beta_gains

    noise = SensorNoise(encoder_rad=2e-4, encoder_counts_per_rev=2**17, imu_orientation_rad=2e-3, gyro_rad_s=5e-3,
                        accelerometer_m_s2=0.05)
    gain = attitude_gain(noise.gyro_rad_s, noise.imu_orientation_rad, H)
    sigma = torso_position_noise(noise.encoder_rad, initial_posture().joints[robot.LEG["l"]])
    accel = math.sqrt(noise.accelerometer_m_s2**2 + (9.81 * noise.imu_orientation_rad) ** 2 + 0.02**2)
    gains = alpha_beta_gains(sigma, accel, H)
    walk = SyntheticWalk(steps=2)
    tracked, believed, true, *_, v_tracked = _run(walk, noise, gain, seed=43, position_gains=gains,
                                                   accelerometer=True)
    raw, *_, v_raw = _run(walk, noise, gain, seed=43)
    t = walk.samples["t"]
    v_true = _torso_velocity(walk, t)
    settled = t > 0.2

    def rms(x):
        return np.sqrt(np.mean(x[settled] ** 2, axis=0))

    F = np.array([[1.0, H], [0.0, 1.0]])
    G = np.array([[0.5 * H * H], [H]])
    P = solve_discrete_are(F.T, np.array([[1.0], [0.0]]), accel**2 * G @ G.T, np.array([[sigma**2]]))
    bound = 2.0 * math.sqrt(P[1, 1])
    assert np.all(rms(v_tracked - v_true) <= bound), (rms(v_tracked - v_true), bound)
    assert np.all(rms(v_raw - v_true)[:2] > 20.0 * bound), (rms(v_raw - v_true), bound)
    assert np.all(rms(tracked) <= rms(raw)), (rms(tracked), rms(raw))
    assert np.all(np.abs(believed[:, 9:] - true[:, 9:]) < 1e-3)


def test_quaternion_rotation_matches_drake_for_unnormalized_readings():
    from pydrake.common.eigen_geometry import Quaternion

    rng = np.random.default_rng(21)
    for _ in range(200):
        wxyz = rng.normal(size=4) * rng.uniform(0.5, 2.0)
        expected = Quaternion(wxyz / np.linalg.norm(wxyz)).rotation()
        np.testing.assert_allclose(np.reshape(quaternion_rotation(wxyz.tolist()), (3, 3)), expected, atol=1e-14)
    assert np.isnan(quaternion_rotation([0.0, 0.0, 0.0, 0.0])).all()


def test_a_landing_bounce_is_not_a_step():
    """Standing on the left, the right foot leaves the ground and lands: a
    swing of 0.3 s counts one touchdown; the same foot lifting for 30 ms
    right after (a bounce) and landing again counts none; a swing of 0.12 s
    counts again."""
    posture = initial_posture()
    X = posture.X_WT
    est = DeadReckoningEstimator(posture.footprints, pack_pose(X.rotation().matrix(), X.translation()))
    context = est.CreateDefaultContext()
    est.GetInputPort("joint_positions").FixValue(context, posture.joints)
    est.GetInputPort("imu_orientation").FixValue(context, X.rotation().ToQuaternion().wxyz())
    est.GetInputPort("imu_angular_velocity").FixValue(context, np.zeros(3))
    dt = 1e-3

    def run(t0, t1, right_n):
        est.GetInputPort("foot_forces").FixValue(context, [550.0 - right_n, right_n])
        for tick in range(round(t0 / dt), round(t1 / dt)):
            context.SetTime(tick * dt)
            context.SetDiscreteState(est.EvalUniquePeriodicDiscreteUpdate(context))
        return int(est.GetOutputPort("touchdowns").Eval(context)[0])

    assert run(0.0, 0.1, 275.0) == 0  # double support
    assert run(0.1, 0.4, 0.0) == 0  # the right foot swings for 0.3 s ...
    assert run(0.4, 0.5, 275.0) == 1  # ... and lands: one step
    assert run(0.5, 0.53, 0.0) == 1  # a 30 ms bounce ...
    assert run(0.53, 0.6, 275.0) == 1  # ... and its landing: no step
    # The support went to the left foot, which stood through the bounce.
    assert CODE_SIDE[int(est.GetOutputPort("support").Eval(context)[0])] == "l"
    assert run(0.6, 0.72, 0.0) == 1  # a swing just over MIN_SWING_S (0.1 s) ...
    assert run(0.72, 0.8, 275.0) == 2  # ... is a step again


def test_bad_settings_raise():
    posture = initial_posture()
    X = posture.X_WT
    pose = pack_pose(X.rotation().matrix(), X.translation())
    with pytest.raises(ValueError, match="attitude_gain"):
        DeadReckoningEstimator(posture.footprints, pose, attitude_gain=0.0)
    with pytest.raises(ValueError, match="lift-off"):
        DeadReckoningEstimator(posture.footprints, pose, touchdown_force_n=10.0, liftoff_force_n=20.0)
    with pytest.raises(ValueError, match="initial_support"):
        DeadReckoningEstimator(posture.footprints, pose, initial_support="x")
