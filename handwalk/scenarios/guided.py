"""The force-guided walk (paper Sec. 7.3, Fig. 7): wiring and measurement.

The person (:func:`handwalk.scenarios.world.add_person`) is part of the
plant; the guided hand's wrist F/T reading feeds :class:`ForceGuidance`,
whose twist drives the teleop hand command. After the run, ground truth
gives the task metrics: how far the robot's hand trails the person's, the
force between them, and the part of that force at the gait's frequencies,
the sway the person feels.
"""

from __future__ import annotations


import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from handwalk.scenarios.schema import GuidedConfig, build_from
from handwalk.scenarios.world import (
    ArmImpedance,
    Person,
    PersonPath,
    add_person,
    bushing_force_on_robot,
    connect_person_drive,
)
from handwalk.systems.force_guidance import ForceGuidance
from handwalk.kinematics.twist import TwistLimits
from handwalk.systems.hand_pose_vector import HAND_SLOT
from handwalk.systems.teleop import TeleopHandCommand
from handwalk.walking.force_guidance import AdmittanceParams


def admittance_params(g: GuidedConfig) -> AdmittanceParams:
    return build_from(
        AdmittanceParams, g,
        translation_axes=tuple(int(a) for a in g.translation_axes),
        rotation_axes=tuple(int(a) for a in g.rotation_axes),
    )


def person_path(g: GuidedConfig) -> PersonPath:
    return build_from(PersonPath, g)


def arm_impedance(g: GuidedConfig) -> ArmImpedance:
    return ArmImpedance(g.arm_stiffness_n_m, g.arm_damping_n_s_m, g.arm_torque_stiffness_nm_rad,
                        g.arm_torque_damping_nm_s_rad)


def person_adder(g: GuidedConfig, hand_poses: np.ndarray, people: list, then=None):
    """An ``add_world`` callable for :func:`add_simulated_robot` that adds the
    person gripping hand ``g.side`` at its start pose (from ``hand_poses``,
    the 24-vector of the initial posture), appends it to ``people``, and
    then calls ``then`` (another ``add_world``, or None)."""
    pose = hand_poses[HAND_SLOT[g.side]]
    X_WH0 = RigidTransform(RotationMatrix(pose[:9].reshape(3, 3)), pose[9:12])

    def add(plant):
        frame = plant.GetFrameByName(f"{g.side}_hand_tcp")
        people.append(add_person(plant, frame, X_WH0, person_path(g), arm_impedance(g)))
        if then is not None:
            then(plant)

    return add


def guided_hand_command(g: GuidedConfig, start_hand_poses: np.ndarray) -> TeleopHandCommand:
    """The hand command of a guided walk: the teleop source with its control
    point at hand ``g.side``'s TCP, its twist saturated where the
    admittance's is. The other hand moves rigidly with it, so that it stays
    in reach while the robot walks."""
    limits = TwistLimits(max_linear_m_s=g.max_speed_m_s, max_angular_rad_s=g.max_rate_rad_s)
    return TeleopHandCommand(start_hand_poses, driven=("l", "r"), anchor=g.side, limits=limits)


def add_guidance(builder, g: GuidedConfig, robot, sensors, person: Person, hand_command) -> dict:
    """The person's drive and the force guidance of hand ``g.side``, which
    reads that hand's wrist F/T and the teleop ``hand_command``'s poses and
    drives its twist (connect the guidance's ``torso_pose`` input to keep it
    within the arm's reach). Returns the systems by name: ``person`` (the
    :class:`Person`), ``person_walker`` and ``force_guidance``."""
    hand_poses_port = hand_command.GetOutputPort("desired_hand_poses")
    walker = connect_person_drive(builder, robot.plant, person)
    guidance = builder.AddSystem(
        ForceGuidance(g.side, admittance_params(g), tare_start_s=g.tare_start_s, tare_duration_s=g.tare_duration_s)
    )
    builder.Connect(sensors.wrist_ft[g.side], guidance.GetInputPort("wrist_ft"))
    builder.Connect(hand_poses_port, guidance.GetInputPort("desired_hand_poses"))
    builder.Connect(guidance.GetOutputPort("twist_W"), hand_command.twist_input())
    return {"person": person, "person_walker": walker, "force_guidance": guidance}


# ---------------------------------------------------------------------------
# Measurement (ground truth; after the run)
# ---------------------------------------------------------------------------


def periodic_band_rms(x: np.ndarray, dt: float, f0: float, half_width_hz: float, f_max: float) -> float:
    """The RMS of the part of ``x`` ``(N, ...)``, sampled every ``dt`` (s),
    that lies in bands ``|f − k f0| ≤ half_width_hz`` around the harmonics
    k = 1, 2, ... of ``f0`` (Hz) up to ``f_max``: by Parseval, from the
    one-sided power of the mean-removed signal's FFT in those bands, summed
    over the components of ``x``. Units of ``x``.

    The signal is Hann-windowed first, so that a slow trend (a walk
    speeding up and slowing down) does not leak into the bands, and the
    power is divided by the window's mean square, which keeps a stationary
    tone's power exact when the band spans its main lobe (±1 bin)."""
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    n = len(x)
    if n < 4 or not (f0 > 0.0 and half_width_hz > 0.0 and f_max > f0):
        raise ValueError("periodic_band_rms: need >= 4 samples, f0 > 0, a band width > 0 and f_max > f0")
    window = _hann(n)
    y = (x - x.mean(axis=0)) * window
    spectrum = np.fft.rfft(y, axis=0)
    freq = np.fft.rfftfreq(n, dt)
    # Power per bin such that sum over all bins = mean of y² / mean of w²
    # (Parseval).
    power = np.abs(spectrum) ** 2 / (n**2 * np.mean(window**2))
    power[1 : (n + 1) // 2] *= 2.0  # one-sided: every bin but DC (and Nyquist for even n) twice
    harmonics = np.arange(1, int(f_max / f0) + 1) * f0
    in_band = np.any(np.abs(freq[:, None] - harmonics[None, :]) <= half_width_hz, axis=1)
    return float(np.sqrt(power[in_band].sum()))


def _hann(n: int) -> np.ndarray:
    """The periodic Hann window ``(n, 1)``: 0.5 − 0.5 cos(2π k / n)."""
    return (0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(n) / n))[:, None]


def force_spectrum(x: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The amplitude spectrum of the mean-removed, Hann-windowed force
    ``(N, 3)``: frequencies (Hz) and the norm over components of each bin's
    amplitude (N; a tone on a bin shows its amplitude)."""
    n = len(x)
    window = _hann(n)
    y = (np.asarray(x, dtype=float) - np.mean(x, axis=0)) * window
    amplitude = np.abs(np.fft.rfft(y, axis=0)) * 2.0 / (n * np.mean(window))
    return np.fft.rfftfreq(n, dt), np.linalg.norm(amplitude, axis=1)


def guided_series(built, context, series: dict) -> dict:
    """Ground truth of the guided walk at the 1 kHz log's samples: the
    person's grip position ``p_person`` (N, 3), the bushing force on the
    robot's hand ``force_true`` (N, 3, world), and the tared wrist reading's
    force ``force_ft`` (N, 3, world) as the guidance saw it."""
    person = built.systems["person"]
    plant = built.robot.plant
    scratch = plant.CreateDefaultContext()
    scratch.SetTimeStateAndParametersFrom(plant.GetMyContextFromRoot(context))
    data = built.logs["state"].FindLog(context).data().T
    n = len(series["t"])
    p_person = np.empty((n, 3))
    force = np.empty((n, 3))
    grip = plant.GetFrameByName("person_grip", person.model)
    for k in range(n):
        plant.SetPositionsAndVelocities(scratch, data[k])
        p_person[k] = grip.CalcPoseInWorld(scratch).translation()
        force[k] = bushing_force_on_robot(plant, scratch, person)
    wrench = built.logs["guidance_wrench"].FindLog(context).data().T[:n]
    guidance = built.systems["force_guidance"]
    rejected = guidance.GetOutputPort("rejected").Eval(guidance.GetMyContextFromRoot(context))[0]
    g = built.scenario.guided
    walker = built.systems["person_walker"]
    clock = walker.GetOutputPort("clock").Eval(walker.GetMyContextFromRoot(context))
    return {
        "person_clock_end_s": float(clock[0]),
        "p_person": p_person,
        "force_true": force,
        "force_ft": wrench[:, 3:],
        "rejected_ft_readings": int(rejected),
        "measure_from_s": g.tare_start_s + g.tare_duration_s,
        "stride_frequency_hz": stride_frequency_hz(built.scenario),
    }


def stride_frequency_hz(scenario) -> float:
    """The gait's fundamental frequency (Hz): one stride is two steps."""
    return 0.5 / scenario.walking.period_s


def _stats(x: np.ndarray) -> dict:
    norm = np.linalg.norm(x, axis=1)
    return {"rms": round(float(np.sqrt(np.mean(norm**2))), 3), "max": round(float(norm.max()), 3)}


def guided_task_metrics(scenario, built, context, series: dict) -> dict:
    """The guided walk's share of the ``task`` block (from ground truth,
    after the tare window; empty for other scenarios):

    follow_error_m: |p_person − p_robot hand| (m), max and final;
    interaction_force_N: the arm's force on the robot's hand, ground truth
        (``true``) and from the tared wrist F/T (``ft``), rms and max (N);
    sway_force_N: the RMS (N) of the ground-truth force in bands of ±15 % of
        the stride frequency around its harmonics up to 10 Hz. The stride
        (two steps) is the gait's period: the torso sways sideways once per
        stride and bobs forward once per step, so the harmonics of half the
        step frequency hold both;
    person_path_m: the person's hand's travel (m);
    person_waited_s: how long in all the person waited for the robot (s):
        the run's end less the person's clock (:mod:`person_walker`);
    person_arrived: the person walked the whole path.
    """
    g = scenario.guided
    if g is None:
        return {}
    guided = series["guided"]
    t = series["t"]
    after = t >= guided["measure_from_s"]
    p_robot = series["hand_true"][g.side]
    error = np.linalg.norm(guided["p_person"] - p_robot, axis=1)[after]
    dt = float(t[1] - t[0])
    f_stride = guided["stride_frequency_hz"]
    true = guided["force_true"][after]
    return {
        "follow_error_m": {"max": round(float(error.max()), 4), "final": round(float(error[-1]), 4)},
        "interaction_force_N": {"true": _stats(true), "ft": _stats(guided["force_ft"][after])},
        "sway_force_N": round(periodic_band_rms(true, dt, f_stride, 0.15 * f_stride, 10.0), 3),
        "stride_frequency_hz": round(f_stride, 4),
        "person_path_m": round(float(np.sum(np.linalg.norm(np.diff(guided["p_person"], axis=0), axis=1))), 3),
        "person_waited_s": round(float(t[-1]) - guided["person_clock_end_s"], 3),
        "person_arrived": bool(guided["person_clock_end_s"] >= g.start_s + person_path(g).duration_s),
        "rejected_ft_readings": guided["rejected_ft_readings"],
    }
