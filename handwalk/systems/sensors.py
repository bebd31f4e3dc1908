"""The simulated robot's sensors: encoders, torso IMU, wrist and foot F/T, ZMP.

Controllers never read the simulated plant; they read these ports. One call,
:func:`add_sensors`, wires all of them to a :class:`SimulatedRobot`.

Sampling
--------
The plant is discrete (1 ms, DESIGN.md), and every reading here is a function
of the plant's discrete state, of its *sampled* reaction forces
(``use_sampled_output_ports``) and of the tick index, so every port is already
a zero-order-held sample at the plant rate. No extra ZeroOrderHold is inserted:
it would add one tick of latency and read zeros until its first sample. At a
1 ms event a controller sees the state that the plant's previous step produced
and the joint reaction forces of that same step. The F/T and ZMP read zero
until the plant has taken its first step (Drake initialises sampled reaction
forces to zero).

Frames and units (monogram notation: ``p_WZ`` is the position of Z in W)
------------------------------------------------------------------------
* Encoders: joint positions (rad; m for the grippers) and velocities (rad/s;
  m/s) of the 30 actuated joints, in actuator order :data:`spec.ACTUATED_JOINTS`.
* IMU, frame I = ``imu`` on the torso: ``orientation`` is the quaternion
  (w, x, y, z) of R_WI; ``angular_velocity`` is w_WI_I, the angular velocity of
  I in W expressed in I (what a gyro measures), rad/s; ``linear_acceleration``
  is the specific force of I's origin expressed in I, R_IW (a_WI − g), m/s²
  (what an accelerometer measures: +9.81 along the upward axis at rest).
* F/T, sensor frame S (``{s}_wrist_ft_site``, ``{s}_foot_ft_site``): the
  6-vector [τ; f] (N·m; N) of the wrench that the outboard side (hand, or foot
  plate and whatever touches it) exerts on the sensor body, about So,
  expressed in S. A foot standing on the ground reads +z force (the robot's
  weight minus the plate below the sensor); a hand pushed by f reads f plus
  the hand's weight, which the user tares.
* ZMP: p_WZ (m) in world, from the two foot sensors and the foot poses that
  the controllers *believe* (an input port; never ground truth).

Noise
-----
White Gaussian noise with the standard deviations of :class:`SensorNoise`,
one fresh sample per tick; the encoders' readings are also rounded to whole
counts of an absolute encoder (:func:`encoder_reading`), and each F/T channel
carries a constant offset drawn once from the seed (what a tare removes:
:mod:`handwalk.systems.measurement_filters`). Sample k of a channel is a pure function of
(scenario seed, sensor stream, k) (:class:`GaussianSequence`), so readings are
reproducible from any Context, whatever the order in which the systems were
built, with no seeding step; Drake's RandomSource would need
``SetRandomContext`` on every new Context, and its default seeds depend on how
many sources the process has constructed.

Cost
----
Every call from C++ into Python has a fixed cost in a running Diagram, so
the Python sensors make one a reading: the encoders' noise and
quantization compute [q; v] in one port, which a C++ Demultiplexer splits,
and no logger reads it (a logger publishes at a later time than the
controllers read, so the time-dependent reading would be computed twice a
tick; the metrics replay :class:`EncoderModel` on the logged state);
the IMU's noise is one port (:data:`IMU_NOISE_SIZES`) added to the C++
Gyroscope's and Accelerometer's readings; the F/T compute the stacked
``wrenches`` port once per tick, split into the single sensors' ports by a
C++ Demultiplexer (:mod:`handwalk.systems.bundled`), because pydrake
converts the plant's reaction-force list to Python whole. The ZMP's arithmetic is one compiled kernel
(:mod:`handwalk.walking.foot_zmp`). ``python examples/bench_sensors.py``
measures what each reading costs, and ``handwalk bench --only overhead``
where a scenario's time goes.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import (
    Diagram,
    DiagramBuilder,
    InputPort,
    LeafSystem,
    OutputPort,
)
from pydrake.systems.primitives import Adder, Demultiplexer, MatrixGain
from pydrake.systems.sensors import Accelerometer, Gyroscope

from handwalk.kinematics.attitude import quaternion_exp, quaternion_multiply
from handwalk.model import spec
from handwalk.model.plant import SimulatedRobot
from handwalk.systems.bundled import BundledOutputs
from handwalk.util.jit import c_array, kernel
from handwalk.walking.foot_zmp import geometry_array, zmp_of_feet

#: Below this total normal force (N) the robot is taken to be in the air and
#: the ZMP is undefined; p_WZ then reports the midpoint between the soles.
MIN_NORMAL_FORCE_N = 10.0

# Noise streams: each sensor draws from its own independent sequence.
_STREAM_ENCODERS = 1
_STREAM_IMU = 2
_STREAM_FORCE_TORQUE = 3
_STREAM_FORCE_TORQUE_BIAS = 4
_STREAM_ACCELEROMETER = 5

#: The parts of :class:`ImuNoise`'s ``noise``: orientation increment, gyro, accelerometer.
IMU_NOISE_SIZES = (4, 3, 3)

#: F/T sensors: (name, weld joint whose child is the outboard body, sensor frame).
FT_SENSORS = tuple(
    (f"{s}_{where}_ft", f"{s}_{weld}", f"{s}_{where}_ft_site")
    for where, weld in (("wrist", "hand_weld"), ("foot", "sole_weld"))
    for s in spec.SIDES
)


# ---------------------------------------------------------------------------
# Configuration
# ---------------------------------------------------------------------------


@dataclasses.dataclass
class SensorNoise:
    """The sensors' errors: white noise (one sample per tick), the encoders'
    quantization and a constant F/T bias.

    encoder_rad: joint positions (rad; m for the grippers), white.
    encoder_rad_s: joint velocities (rad/s; m/s), white.
    encoder_counts_per_rev: counts per turn of the revolute joints' absolute
        encoders; a reading is the noisy angle rounded to the nearest count
        (step 2π / counts). 0: no quantization. The grippers are not
        quantized.
    imu_orientation_rad: attitude, per body axis of I (rad), white.
    gyro_rad_s: angular velocity, per axis of I (rad/s), white.
    accelerometer_m_s2: specific force, per axis of I (m/s²), white.
    force_n, torque_nm: every F/T channel, per axis of S (N; N·m), white.
    force_bias_n, torque_bias_nm: standard deviations of each F/T channel's
        constant offset (N; N·m), drawn once from the seed: the unloaded
        reading that a tare removes.
    """

    encoder_rad: float = 0.0
    encoder_rad_s: float = 0.0
    encoder_counts_per_rev: int = 0
    imu_orientation_rad: float = 0.0
    gyro_rad_s: float = 0.0
    accelerometer_m_s2: float = 0.0
    force_n: float = 0.0
    torque_nm: float = 0.0
    force_bias_n: float = 0.0
    torque_bias_nm: float = 0.0

    def __post_init__(self):
        self.validate()

    def validate(self) -> None:
        """Raises ValueError naming the first field that is not a finite,
        non-negative number (YAML loading may bypass ``__post_init__``)."""
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if field.name == "encoder_counts_per_rev":
                if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
                    raise ValueError(f"SensorNoise.{field.name} must be an integer >= 0, got {value!r}")
                continue
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0.0:
                raise ValueError(
                    f"SensorNoise.{field.name} must be a finite standard deviation >= 0, got {value!r}"
                )

    @property
    def encoder_step_rad(self) -> float:
        """The quantization step 2π / counts (rad), 0 without quantization."""
        return 2.0 * math.pi / self.encoder_counts_per_rev if self.encoder_counts_per_rev else 0.0


class GaussianSequence:
    """Sample k of an n-channel white Gaussian sequence, zero mean, with
    per-channel standard deviations ``std``.

    Sample k is a pure function of (seed, stream, k): it is drawn in chunks of
    :attr:`CHUNK` samples from a generator keyed by (seed, stream, chunk). The
    last chunk is memoised; the memo is a cache of that pure function, not
    simulation state, so rewinding or cloning a Context gives the same noise.
    """

    CHUNK = 1024

    def __init__(self, std, seed: int, stream: int):
        self._std = np.asarray(std, dtype=float)
        if self._std.ndim != 1 or np.any(self._std < 0.0) or not np.all(np.isfinite(self._std)):
            raise ValueError(f"std must be a 1-D array of finite values >= 0, got {std!r}")
        self._key = (_check_seed(seed), int(stream))
        self._chunk_index = -1
        self._chunk = np.empty((0, self._std.size))

    @property
    def size(self) -> int:
        return self._std.size

    def sample(self, k: int) -> np.ndarray:
        """Sample k >= 0 (read-only view, shape (n,))."""
        chunk, row = divmod(int(k), self.CHUNK)
        if chunk != self._chunk_index:
            rng = np.random.default_rng([*self._key, chunk])
            self._chunk = rng.standard_normal((self.CHUNK, self.size)) * self._std
            self._chunk.flags.writeable = False
            self._chunk_index = chunk
        return self._chunk[row]


def _check_seed(seed) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    return int(seed)


def _tick(time_s: float, period_s: float) -> int:
    """Index k of the sample held over [k·h, (k+1)·h); the 1e-6 absorbs the
    rounding of event times."""
    return int(math.floor(time_s / period_s + 1e-6))


# ---------------------------------------------------------------------------
# Pure math: quaternions, wrenches, centre of pressure, ZMP
# ---------------------------------------------------------------------------


def quaternion_right_matrix(q_BC: np.ndarray) -> np.ndarray:
    """The 4×4 matrix M with q_AB ⊗ q_BC = M · q_AB (quaternions w, x, y, z).

    It makes q_WI = q_WT ⊗ q_TI a fixed linear map of the state's q_WT.
    """
    w, x, y, z = np.asarray(q_BC, dtype=float)
    return np.array([[w, -x, -y, -z], [x, w, z, -y], [y, -z, w, x], [z, y, -x, w]])


@kernel
def encoder_reading(x, rows, noise, step, out):
    """What the encoders read: ``out[i]`` = x[rows[i]] + noise[i], rounded
    to the nearest multiple of ``step[i]`` (half to even: an absolute
    encoder's count) where ``step[i]`` > 0, as is where it is 0. The
    rounding's error is uniform on ±step/2: standard deviation step/√12."""
    for i in range(rows.shape[0]):
        y = x[rows[i]] + noise[i]
        h = step[i]
        out[i] = np.rint(y / h) * h if h > 0.0 else y


def warm_up() -> None:
    """Compile (or load) this module's kernels, for the argument types the
    encoders pass (a read-only noise sample)."""
    noise = np.zeros(2)
    noise.flags.writeable = False
    encoder_reading(np.zeros(3), np.array([0, 2], dtype=np.int64), noise, np.array([0.1, 0.0]), np.empty(2))


def _skew(p: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])


def sensor_wrench_map(X_SJc: RigidTransform) -> np.ndarray:
    """The 6×6 matrix A with [τ; f]_S = A · [τ; f]_Jc.

    Input: a weld joint's reaction wrench, i.e. the wrench on its child body C
    at the child joint frame Jc, about Jco, expressed in Jc (Drake's
    ``get_reaction_forces_output_port``). Output: the opposite wrench, the one
    C exerts on the sensor body, about the sensor origin So, expressed in S.
    """
    R = X_SJc.rotation().matrix()
    A = np.zeros((6, 6))
    A[:3, :3] = -R
    A[:3, 3:] = -_skew(X_SJc.translation()) @ R  # moment about So of -f at Jco
    A[3:, 3:] = -R
    return A


def foot_cop(wrench_S: np.ndarray, sensor_height: float, min_normal_force: float = 1.0) -> np.ndarray:
    """Centre of pressure p_FZ (m) in the sole frame F of the contact wrench
    [τ; f]_S read by a sensor at S, ``sensor_height`` m straight above Fo with
    S parallel to F.

    p_x = (−τ_y − d f_x)/f_z, p_y = (τ_x − d f_y)/f_z, p_z = 0. With
    f_z < ``min_normal_force`` (a foot in the air) the CoP is undefined and
    Fo (zeros) is returned.
    """
    tau_x, tau_y, _, f_x, f_y, f_z = np.asarray(wrench_S, dtype=float)
    if f_z < min_normal_force:
        return np.zeros(3)
    d = float(sensor_height)
    return np.array([(-tau_y - d * f_x) / f_z, (tau_x - d * f_y) / f_z, 0.0])


@dataclasses.dataclass(frozen=True)
class FootSensorGeometry:
    """Where a foot F/T sensor sits, from the nominal model (not the plant).

    sensor_height: height of So above the sole origin Fo (m); S is parallel
    to F and straight above Fo. plate_mass: mass below the sensor (kg), at
    p_SPcm (m, in S).
    """

    sensor_height: float
    plate_mass: float
    p_SPcm: tuple[float, float, float]

    @classmethod
    def from_spec(cls, side: str) -> "FootSensorGeometry":
        if side not in spec.SIDES:
            raise ValueError(f"side must be one of {spec.SIDES}, got {side!r}")
        site = spec.FRAME_BY_NAME[f"{side}_foot_ft_site"]
        weld = spec.JOINT_BY_NAME[f"{side}_sole_weld"]
        plate = spec.LINK_BY_NAME[weld.child]
        sole = spec.FRAME_BY_NAME[f"{side}_sole"]
        if site.link != weld.parent or sole.link != weld.child or any(site.rpy_LF) or any(sole.rpy_LF):
            raise ValueError(f"the {side} foot sensor is not laid out as S above the sole F")
        # Every frame is parallel to its link (spec conventions).
        p_SPo = np.subtract(weld.p_PJ, site.p_LF)
        p_SF = p_SPo + np.asarray(sole.p_LF)
        if abs(p_SF[0]) > 1e-12 or abs(p_SF[1]) > 1e-12 or p_SF[2] >= 0.0:
            raise ValueError(f"the {side} sole frame is not straight below its F/T sensor: p_SF={p_SF}")
        p_SPcm = p_SPo + np.asarray(plate.p_LS)
        return cls(float(-p_SF[2]), float(plate.mass), tuple(float(c) for c in p_SPcm))


def measured_zmp(
    readings_S,
    R_WF,
    p_WF,
    feet,
    min_normal_force: float = MIN_NORMAL_FORCE_N,
) -> tuple[np.ndarray, float, list[float]]:
    """The ZMP p_WZ (m), the total normal force (N) and each foot's normal
    force (N, along its sole normal) from the feet's F/T readings
    (:func:`handwalk.walking.foot_zmp.zmp_of_feet`).

    ``readings_S`` (n, 6): each foot sensor's [τ; f] about So, in S.
    ``R_WF`` (n, 3, 3), ``p_WF`` (n, 3): the sole poses (the controllers'
    belief). ``feet``: n :class:`FootSensorGeometry`.
    """
    readings = c_array(np.reshape(readings_S, (-1, 6)))
    rotations = np.reshape(np.asarray(R_WF, dtype=float), (-1, 9))
    positions = np.reshape(np.asarray(p_WF, dtype=float), (-1, 3))
    if not len(readings) == len(rotations) == len(positions) == len(feet):
        raise ValueError("measured_zmp needs one reading, one pose and one geometry per foot")
    p_WZ, normals = np.empty(3), np.empty(len(feet))
    f_z = zmp_of_feet(readings, c_array(np.hstack([rotations, positions])), geometry_array(feet),
                      float(min_normal_force), p_WZ, normals, np.empty((len(feet), 2)))
    return p_WZ, f_z, normals.tolist()


# ---------------------------------------------------------------------------
# LeafSystems
# ---------------------------------------------------------------------------


class EncoderModel:
    """What the joint encoders read, as a pure function of the time and the
    plant's state: [q_J; v_J] (the entries ``q_rows`` and ``v_rows`` of the
    plant's [q; v]) through :func:`encoder_reading`, with sample ⌊t/h⌋ of a
    :class:`GaussianSequence` of standard deviations ``std`` (2n: positions
    then velocities; None: no noise) and the per-joint quantization ``step``
    of the positions (n; 0 for none).

    :class:`EncoderReadout` reads the simulation through it, and
    :meth:`joint_positions_at` replays it on a logged state after the run:
    the same readings, without a logger that would make the readout compute
    twice a tick (a 1 kHz logger publishes at a time after the controllers'
    update, and the readings depend on the time).
    """

    def __init__(self, num_states: int, q_rows, v_rows, std, step, seed: int, stream: int, period_s: float):
        q_rows, v_rows = np.asarray(q_rows, dtype=np.int64), np.asarray(v_rows, dtype=np.int64)
        step = np.asarray(step, dtype=float)
        n = q_rows.size
        self._rows = np.concatenate([q_rows, v_rows])
        self._noise = None if std is None else GaussianSequence(std, seed, stream)
        if q_rows.shape != (n,) or v_rows.shape != (n,):
            raise ValueError(f"an encoder model needs as many position rows as velocity rows, got {q_rows.size} "
                             f"and {v_rows.size}")
        if np.any(self._rows < 0) or np.any(self._rows >= num_states):
            raise ValueError(f"an encoder model's state rows must be in [0, {num_states}), got {self._rows.tolist()}")
        if step.shape != (n,) or not np.all(np.isfinite(step)) or np.any(step < 0.0):
            raise ValueError(f"an encoder model needs {n} finite quantization steps >= 0, got {step.tolist()}")
        if self._noise is not None and self._noise.size != 2 * n:
            raise ValueError(f"an encoder model needs {2 * n} standard deviations, got {self._noise.size}")
        self._n = n
        self._num_states = int(num_states)
        self._step = np.concatenate([step, np.zeros(n)])  # the velocities are not quantized
        self._zeros = np.zeros(2 * n)
        self._zeros.flags.writeable = False  # the noise samples' array type
        self._period = _check_period(period_s)

    @property
    def num_states(self) -> int:
        return self._num_states

    @property
    def num_joints(self) -> int:
        return self._n

    @property
    def rows(self) -> np.ndarray:
        """The entries of [q; v] read: positions, then velocities (2n)."""
        return self._rows.copy()

    @property
    def exact(self) -> bool:
        """Whether a reading is [q_J; v_J] itself: no noise, no quantization."""
        return self._noise is None and not np.any(self._step > 0.0)

    def reading(self, time_s: float, x: np.ndarray) -> np.ndarray:
        """[q; v] (2n; rad and rad/s, m and m/s for the grippers) as read at
        ``time_s`` (s) of the plant state ``x`` (num_states)."""
        x = c_array(x)
        if x.shape != (self._num_states,):
            raise ValueError(f"an encoder reading needs a state of {self._num_states} entries, got shape {x.shape}")
        noise = self._zeros if self._noise is None else self._noise.sample(_tick(time_s, self._period))
        y = np.empty(self._rows.size)
        encoder_reading(x, self._rows, noise, self._step, y)
        return y

    def joint_positions_at(self, times, states) -> np.ndarray:
        """The joint positions (N, n; rad, m for the grippers) read at each
        of the N logged ``times`` (s) of the plant states ``states`` (N,
        num_states)."""
        times, states = np.asarray(times, dtype=float), np.asarray(states, dtype=float)
        if times.ndim != 1 or states.shape != (times.size, self._num_states):
            raise ValueError(f"joint_positions_at needs N times and (N, {self._num_states}) states, got shapes "
                             f"{times.shape} and {states.shape}")
        return np.array([self.reading(t, x)[: self._n] for t, x in zip(times, states)]).reshape(-1, self._n)


class EncoderReadout(LeafSystem):
    """Joint encoders with white noise and quantization, in one callback.

    Input ``plant_state`` (the plant's [q; v]). Output ``measured_state``
    (2n): the :class:`EncoderModel`'s reading now. One port for both
    halves: every call from C++ into Python costs microseconds, and a
    Demultiplexer (C++) splits them for the readers.
    """

    def __init__(self, model: EncoderModel):
        super().__init__()
        self._model = model
        self._x = self.DeclareVectorInputPort("plant_state", model.num_states)
        self.DeclareVectorOutputPort(
            "measured_state", 2 * model.num_joints, self._calc,
            prerequisites_of_calc={self.time_ticket(), self._x.ticket()},
        )

    def _calc(self, context, output):
        output.SetFromVector(self._model.reading(context.get_time(), self._x.Eval(context)))


class ImuNoise(LeafSystem):
    """IMU noise to be added to the noise-free readings, in one callback.

    Input ``orientation`` (4): quaternion (w, x, y, z) of R_WI.
    Output ``noise`` (10): the orientation increment (4) that turns q_WI
    into q_WI ⊗ q(δ), a rotation by δ ~ N(0, σ²·I) about the body axes of
    I, so the noisy quaternion stays unit; then the gyro's (3, rad/s, in I)
    and the accelerometer's (3, m/s², in I; its own stream, so that the
    other two do not change with it). :data:`IMU_NOISE_SIZES` splits it.
    """

    def __init__(self, orientation_rad: float, gyro_rad_s: float, seed: int, period_s: float,
                 accelerometer_m_s2: float = 0.0):
        super().__init__()
        self._noise = GaussianSequence([orientation_rad] * 3 + [gyro_rad_s] * 3, seed, _STREAM_IMU)
        self._accel_noise = GaussianSequence([accelerometer_m_s2] * 3, seed, _STREAM_ACCELEROMETER)
        self._period = _check_period(period_s)
        self._q = self.DeclareVectorInputPort("orientation", 4)
        self.DeclareVectorOutputPort(
            "noise", sum(IMU_NOISE_SIZES), self._calc, prerequisites_of_calc={self.time_ticket(), self._q.ticket()}
        )

    def _calc(self, context, output):
        # On plain floats: numpy's call overhead on 4-vectors exceeds the arithmetic.
        k = _tick(context.get_time(), self._period)
        q = self._q.Eval(context).tolist()
        sample = self._noise.sample(k).tolist()
        noisy = quaternion_multiply(q, quaternion_exp(sample[:3]))
        output.SetFromVector([a - b for a, b in zip(noisy, q)] + sample[3:] + self._accel_noise.sample(k).tolist())


class ForceTorqueReadout(LeafSystem):
    """The four F/T readings, stacked into one output ``wrenches`` (24),
    computed once a tick; :class:`ForceTorqueSensors` is the system to use,
    and documents it."""

    def __init__(self, plant: MultibodyPlant, model, noise: tuple[float, float], seed: int,
                 period_s: float | None, bias: tuple[float, float]):
        """``noise`` and ``bias``: the (force (N), torque (N·m)) standard
        deviations of :class:`ForceTorqueSensors`."""
        super().__init__()
        self.set_name("force_torque_readout")
        (force_n, torque_nm), (force_bias_n, torque_bias_nm) = noise, bias
        if not plant.is_finalized():
            raise ValueError("the F/T sensors need a finalized plant")
        self._period = _check_period(period_s if period_s is not None else plant.time_step())
        context = plant.CreateDefaultContext()  # welds: X_SJc is the same in every pose
        self._joints = []
        A = np.zeros((6 * len(FT_SENSORS), 6 * len(FT_SENSORS)))
        for i, (name, weld_name, site_name) in enumerate(FT_SENSORS):
            weld = plant.GetJointByName(weld_name, model)
            site = plant.GetFrameByName(site_name, model)
            if weld.type_name() != "weld" or weld.frame_on_parent().body().index() != site.body().index():
                raise ValueError(f"{weld_name} must be a weld whose parent is the body of {site_name}")
            X_SJc = plant.CalcRelativeTransform(context, site, weld.frame_on_child())
            A[6 * i : 6 * i + 6, 6 * i : 6 * i + 6] = sensor_wrench_map(X_SJc)
            self._joints.append(int(weld.index()))
        self._A = A
        std = np.tile([torque_nm] * 3 + [force_n] * 3, len(FT_SENSORS))
        self._noise = GaussianSequence(std, seed, _STREAM_FORCE_TORQUE) if np.any(std > 0) else None
        # Each channel's constant offset: one draw from its own stream.
        bias_std = np.tile([torque_bias_nm] * 3 + [force_bias_n] * 3, len(FT_SENSORS))
        self._bias = GaussianSequence(bias_std, seed, _STREAM_FORCE_TORQUE_BIAS).sample(0).copy()

        self._forces = self.DeclareAbstractInputPort(
            "reaction_forces", AbstractValue.Make([SpatialForce()])
        )
        # Noise makes the readings depend on the tick, hence on time.
        self.DeclareVectorOutputPort(
            "wrenches",
            A.shape[0],
            self._calc_wrenches,
            prerequisites_of_calc={self._forces.ticket()}
            | ({self.time_ticket()} if self._noise is not None else set()),
        )

    @property
    def bias(self) -> np.ndarray:
        """The constant offset of every channel (24, the ``wrenches`` order):
        for tests of a tare, never for a controller."""
        return self._bias.copy()

    def _calc_wrenches(self, context, output):
        # Eval converts the whole reaction-force list to Python (about half
        # the cost); pydrake has no cheaper way to reach four of its entries.
        # One 24×24 product beats four 6×6 ones: numpy's cost is per call.
        forces = self._forces.Eval(context)
        y = self._A @ np.concatenate([forces[j].get_coeffs() for j in self._joints]) + self._bias
        if self._noise is not None:
            y += self._noise.sample(_tick(context.get_time(), self._period))
        output.SetFromVector(y)


#: The single sensors' ports of :class:`ForceTorqueSensors`, in the order of
#: its stacked ``wrenches``: (name, size).
FT_LAYOUT = tuple((name, 6) for name, _, _ in FT_SENSORS)


class ForceTorqueSensors(BundledOutputs):
    """The four 6-axis F/T sensors (both wrists, both ankles).

    Input ``reaction_forces``: the plant's joint reaction forces (abstract,
    one SpatialForce per JointIndex). Outputs ``l_wrist_ft``, ``r_wrist_ft``,
    ``l_foot_ft``, ``r_foot_ft`` (6 each): [τ; f] (N·m; N) that the outboard
    side exerts on the sensor body, about So, in the sensor frame S; and
    ``wrenches`` (24), the four stacked in that order.

    Each sensor is read from the weld whose child is its outboard body
    (``{s}_hand_weld``, ``{s}_sole_weld``), whose reaction force is the force
    on that child at the joint frame; the map to S is fixed and precomputed.
    The :class:`ForceTorqueReadout` inside computes all four once per tick
    (the list of all reaction forces is converted to Python then); a C++
    Demultiplexer splits them into the single sensors' ports.

    Noise: white, ``force_n`` and ``torque_nm`` (N, N·m) per channel, seeded
    by ``seed`` per tick of ``period_s`` (default: the plant's step); bias:
    a constant offset per channel drawn once, ``force_bias_n`` and
    ``torque_bias_nm``.
    """

    def __init__(self, plant: MultibodyPlant, model, *, force_n: float = 0.0, torque_nm: float = 0.0,
                 seed: int = 0, period_s: float | None = None, force_bias_n: float = 0.0,
                 torque_bias_nm: float = 0.0):
        readout = ForceTorqueReadout(plant, model, (force_n, torque_nm), seed, period_s,
                                     (force_bias_n, torque_bias_nm))
        super().__init__(readout, "wrenches", FT_LAYOUT, "force_torque", export_bundle=True)

    @property
    def bias(self) -> np.ndarray:
        """The constant offset of every channel (24, the ``wrenches`` order):
        for tests of a tare, never for a controller."""
        return self.leaf.bias


class ZmpSensor(LeafSystem):
    """The measured ZMP from the two foot F/T sensors.

    Inputs: ``wrenches`` (24: the stacked readings of
    :class:`ForceTorqueSensors`, [τ; f] in each S, in :data:`FT_SENSORS`
    order; the feet's are used) and the sole poses F = ``{s}_sole`` that the
    controllers believe, left then right, either as
    ``footprints`` (6: x, y (m), yaw (rad) of each sole on level ground z = 0,
    the estimator's format) or as ``X_WF`` (24: each pose R_WF row-major then
    p_WF, :mod:`handwalk.systems.hand_pose_vector`), chosen by ``foot_input``.

    Outputs: ``p_WZ`` (3, m, world), ``p_WZ_xy`` (2, its x and y),
    ``normal_force`` (1, N: total ground normal force, world z) and
    ``foot_normal_forces`` (2, N: each foot's, along its sole normal, for
    touchdown detection). The weight of each foot plate below its sensor
    (nominal model, :class:`FootSensorGeometry`) is removed first, using the
    believed sole orientation (:func:`handwalk.walking.foot_zmp.zmp_of_feet`).
    Outputs feed through from the inputs, so the foot poses must come from
    a system whose output does not depend directly on these outputs (a
    discrete estimator does not). Each port computes its value from the
    inputs, with no cache entry in between: a cache entry is one more call
    from C++ into Python, which costs more than the compiled ZMP.
    """

    FOOT_INPUTS = ("footprints", "poses")

    def __init__(self, foot_input: str = "footprints", min_normal_force: float = MIN_NORMAL_FORCE_N):
        super().__init__()
        if foot_input not in self.FOOT_INPUTS:
            raise ValueError(f"foot_input must be one of {self.FOOT_INPUTS}, got {foot_input!r}")
        if not min_normal_force > 0.0:
            raise ValueError(f"min_normal_force must be > 0 N, got {min_normal_force!r}")
        self._min_force = float(min_normal_force)
        self._footprints = foot_input == "footprints"
        self._geometry = geometry_array([FootSensorGeometry.from_spec(s) for s in spec.SIDES])

        self._wrenches = self.DeclareVectorInputPort("wrenches", 6 * len(FT_SENSORS))
        if self._footprints:
            self._feet = self.DeclareVectorInputPort("footprints", 3 * len(spec.SIDES))
        else:
            self._feet = self.DeclareVectorInputPort("X_WF", 12 * len(spec.SIDES))
        inputs = {self._wrenches.ticket(), self._feet.ticket()}
        for name, size, calc in (
            ("p_WZ", 3, self._calc_p_WZ),
            ("p_WZ_xy", 2, self._calc_p_WZ_xy),
            ("normal_force", 1, self._calc_normal_force),
            ("foot_normal_forces", 2, self._calc_foot_normal_forces),
        ):
            self.DeclareVectorOutputPort(name, size, calc, prerequisites_of_calc=inputs)

    def get_foot_input_port(self) -> InputPort:
        """The sole-pose input, ``footprints`` or ``X_WF``."""
        return self._feet

    def foot_poses(self, context) -> tuple[np.ndarray, np.ndarray]:
        """R_WF (2, 3, 3) and p_WF (2, 3) of the soles, from the input."""
        poses = self._poses(context)
        return poses[:, :9].reshape(2, 3, 3), poses[:, 9:].copy()

    def _poses(self, context) -> np.ndarray:
        """The soles' X_WF (2, 12: R row-major, then p)."""
        v = self._feet.Eval(context)
        if not self._footprints:
            return v.reshape(2, 12)
        poses = np.zeros((2, 12))
        for k in range(2):
            x, y, yaw = v[3 * k : 3 * k + 3].tolist()
            c, s = math.cos(yaw), math.sin(yaw)
            poses[k] = (c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0, x, y, 0.0)
        return poses

    def _zmp(self, context):
        """p_WZ (3), the total normal force and each foot's (2)."""
        return zmp_of_stacked_readings(self._wrenches.Eval(context), self._poses(context), self._geometry,
                                       self._min_force)

    def _calc_p_WZ(self, context, output):
        output.SetFromVector(self._zmp(context)[0])

    def _calc_p_WZ_xy(self, context, output):
        output.SetFromVector(self._zmp(context)[0][:2])

    def _calc_normal_force(self, context, output):
        output.SetAtIndex(0, self._zmp(context)[1])

    def _calc_foot_normal_forces(self, context, output):
        output.SetFromVector(self._zmp(context)[2])


def _foot_sensor_rows() -> slice:
    """The rows of the feet's sensors, left then right, in the stacked
    readings (:data:`FT_SENSORS` order): one slice, as the order has them
    side by side."""
    names = [name for name, _, _ in FT_SENSORS]
    first = [6 * names.index(f"{s}_foot_ft") for s in spec.SIDES]
    if first[1] != first[0] + 6:
        raise ValueError("the feet's F/T sensors must be side by side, left then right, in FT_SENSORS")
    return slice(first[0], first[0] + 12)


#: The feet's rows in the stacked readings: left's six, then right's.
FOOT_ROWS = _foot_sensor_rows()


def zmp_of_stacked_readings(wrenches: np.ndarray, poses: np.ndarray, geometry: np.ndarray,
                            min_normal_force: float) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
    """p_WZ (3, m, world), the total normal force (N), each foot's (2, N)
    and each foot's CoP in its sole frame (2, 2, m) from the stacked
    readings ``wrenches`` (24, :data:`FT_SENSORS` order; a fresh array, as a
    port's Eval gives) and the soles' X_WF ``poses`` (2,
    12), with the feet's ``geometry`` (:func:`~handwalk.walking.foot_zmp.geometry_array`)."""
    p_WZ, normals, cops = np.empty(3), np.empty(2), np.empty((2, 2))
    f_z = zmp_of_feet(wrenches[FOOT_ROWS].reshape(2, 6), poses, geometry, min_normal_force, p_WZ, normals, cops)
    return p_WZ, f_z, normals, cops


def _check_period(period_s) -> float:
    if not (isinstance(period_s, (int, float)) and math.isfinite(period_s) and period_s > 0.0):
        raise ValueError(f"sampling period must be a finite number of seconds > 0, got {period_s!r}")
    return float(period_s)


# ---------------------------------------------------------------------------
# Encoders and IMU: Drake C++ blocks in small Diagrams with named ports
# ---------------------------------------------------------------------------


def _selector(rows: np.ndarray, num_columns: int) -> np.ndarray:
    S = np.zeros((len(rows), num_columns))
    S[np.arange(len(rows)), rows] = 1.0
    return S


def _with_noise(builder: DiagramBuilder, clean: OutputPort, noise: OutputPort | None) -> OutputPort:
    if noise is None:
        return clean
    adder = builder.AddSystem(Adder(2, clean.size()))
    builder.Connect(clean, adder.get_input_port(0))
    builder.Connect(noise, adder.get_input_port(1))
    return adder.get_output_port()


def encoder_model(robot: SimulatedRobot, noise: SensorNoise, seed: int) -> EncoderModel:
    """The :class:`EncoderModel` of ``robot``'s 30 actuated joints with
    ``noise`` (no noise model when it has none)."""
    plant, index = robot.plant, robot.index
    nq, nx = plant.num_positions(), plant.num_multibody_states()
    n = len(index.q_joint)
    step = np.array([
        noise.encoder_step_rad if spec.JOINT_BY_NAME[name].kind == "revolute" else 0.0
        for name in spec.ACTUATED_JOINTS
    ])
    noisy = noise.encoder_rad > 0.0 or noise.encoder_rad_s > 0.0
    std = [noise.encoder_rad] * n + [noise.encoder_rad_s] * n if noisy else None
    return EncoderModel(nx, index.q_joint, nq + index.v_joint, std, step, seed, _STREAM_ENCODERS, plant.time_step())


def make_encoders(model: EncoderModel) -> Diagram:
    """Diagram: input ``plant_state`` [q; v]; outputs ``position`` and
    ``velocity`` (n each, actuator order; rad, rad/s; m, m/s for grippers),
    the readings of ``model`` (a C++ selection when they are exact)."""
    builder = DiagramBuilder()
    n = model.num_joints
    if model.exact:
        readout = builder.AddSystem(MatrixGain(_selector(model.rows, model.num_states)))
        readout.set_name("select_joints")
    else:
        readout = builder.AddSystem(EncoderReadout(model))
        readout.set_name("encoder_readout")
    split = builder.AddSystem(Demultiplexer(2 * n, n))
    split.set_name("position_velocity")
    builder.ExportInput(readout.get_input_port(), "plant_state")
    builder.Connect(readout.get_output_port(), split.get_input_port())
    builder.ExportOutput(split.get_output_port(0), "position")
    builder.ExportOutput(split.get_output_port(1), "velocity")
    return builder.Build()


def make_imu(robot: SimulatedRobot, noise: SensorNoise, seed: int) -> Diagram:
    """Diagram: inputs ``plant_state``, ``body_poses``,
    ``body_spatial_velocities``, ``body_spatial_accelerations`` (the plant's
    ports); outputs ``orientation`` (4: quaternion w, x, y, z of R_WI),
    ``angular_velocity`` (3: w_WI_I, rad/s) and ``linear_acceleration`` (3:
    R_IW (a_WI − g), m/s²; with sampled output ports the plant's
    accelerations are those of its last step)."""
    plant, model = robot.plant, robot.model
    frame = plant.GetFrameByName("imu", model)
    X_BI = frame.GetFixedPoseInBodyFrame()
    # q_WI = q_WB ⊗ q_BI: linear in the floating base's quaternion q_WB.
    body = frame.body()
    if not body.is_floating_base_body():
        raise ValueError(f"the IMU's body {body.name()} must be the floating base")
    q_start = body.floating_positions_start()
    M = quaternion_right_matrix(X_BI.rotation().ToQuaternion().wxyz())
    gain = np.zeros((4, plant.num_multibody_states()))
    gain[:, q_start : q_start + 4] = M

    builder = DiagramBuilder()
    orientation = builder.AddSystem(MatrixGain(gain))
    orientation.set_name("orientation")
    gyro = builder.AddSystem(Gyroscope(body, X_BI))
    gyro.set_name("gyroscope")
    builder.ExportInput(orientation.get_input_port(), "plant_state")
    builder.ExportInput(gyro.get_body_poses_input_port(), "body_poses")
    builder.ExportInput(gyro.get_body_velocities_input_port(), "body_spatial_velocities")
    accelerometer = builder.AddSystem(Accelerometer(body, X_BI, plant.gravity_field().gravity_vector()))
    accelerometer.set_name("accelerometer")
    builder.ConnectInput("body_poses", accelerometer.get_body_poses_input_port())
    builder.ConnectInput("body_spatial_velocities", accelerometer.get_body_velocities_input_port())
    builder.ExportInput(accelerometer.get_body_accelerations_input_port(), "body_spatial_accelerations")
    noise_q = noise_w = noise_a = None
    if noise.imu_orientation_rad > 0.0 or noise.gyro_rad_s > 0.0 or noise.accelerometer_m_s2 > 0.0:
        imu_noise = builder.AddSystem(
            ImuNoise(noise.imu_orientation_rad, noise.gyro_rad_s, seed, plant.time_step(),
                     accelerometer_m_s2=noise.accelerometer_m_s2)
        )
        imu_noise.set_name("imu_noise")
        builder.Connect(orientation.get_output_port(), imu_noise.get_input_port())
        parts = builder.AddSystem(Demultiplexer(list(IMU_NOISE_SIZES)))
        parts.set_name("imu_noise_parts")
        builder.Connect(imu_noise.get_output_port(), parts.get_input_port())
        noise_q, noise_w, noise_a = (parts.get_output_port(i) for i in range(len(IMU_NOISE_SIZES)))
    builder.ExportOutput(_with_noise(builder, orientation.get_output_port(), noise_q), "orientation")
    builder.ExportOutput(_with_noise(builder, gyro.get_measurement_output_port(), noise_w), "angular_velocity")
    builder.ExportOutput(
        _with_noise(builder, accelerometer.get_measurement_output_port(), noise_a), "linear_acceleration")
    return builder.Build()


# ---------------------------------------------------------------------------
# One call for the scenario builder
# ---------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Sensors:
    """Handles to the sensor systems and their ports (see the module
    docstring for frames, units and timing).

    period: sampling period (s), the plant's time step.
    encoder_model: what the encoders read, as a function of (t, [q; v]):
    :meth:`EncoderModel.joint_positions_at` replays it on a logged state.
    joint_positions, joint_velocities: (30,) actuator order.
    imu_orientation: (4,) quaternion w, x, y, z of R_WI.
    imu_angular_velocity: (3,) w_WI_I, rad/s.
    imu_linear_acceleration: (3,) R_IW (a_WI − g), m/s².
    wrist_ft, foot_ft: {"l", "r"} -> (6,) [τ; f] in the sensor frame.
    wrenches: (24,) the four F/T readings stacked (:data:`FT_SENSORS`).
    zmp: the :class:`ZmpSensor`, or None when :func:`add_sensors` was asked
    for none (a controller that tares the feet first computes its own:
    :class:`~handwalk.systems.measurement_filters.MeasuredZmp`). With it:
    zmp_foot_input, its sole-pose input (``footprints`` (6) or ``X_WF``
    (24)), for the controllers' estimate, which must be connected;
    p_WZ (3,), measured_zmp (2,: x, y of p_WZ), normal_force (1,),
    foot_normal_forces (2,: left, right).
    """

    period: float
    encoders: Diagram
    encoder_model: EncoderModel
    imu: Diagram
    force_torque: ForceTorqueSensors
    joint_positions: OutputPort
    joint_velocities: OutputPort
    imu_orientation: OutputPort
    imu_angular_velocity: OutputPort
    imu_linear_acceleration: OutputPort
    wrist_ft: dict
    foot_ft: dict
    wrenches: OutputPort
    zmp: ZmpSensor | None = None
    zmp_foot_input: InputPort | None = None
    p_WZ: OutputPort | None = None
    measured_zmp: OutputPort | None = None
    normal_force: OutputPort | None = None
    foot_normal_forces: OutputPort | None = None

    @property
    def zmp_footprints_input(self) -> InputPort:
        """The same port as :attr:`zmp_foot_input`, when it takes footprints."""
        if self.zmp_foot_input is None or self.zmp_foot_input.get_name() != "footprints":
            raise ValueError("this ZMP sensor takes no footprints: use zmp_foot_input")
        return self.zmp_foot_input


def add_sensors(
    builder: DiagramBuilder,
    robot: SimulatedRobot,
    noise: SensorNoise | None = None,
    seed: int = 0,
    zmp_foot_input: str | None = "footprints",
) -> Sensors:
    """Adds encoders, IMU, F/T and ZMP sensors for ``robot`` to ``builder``
    and connects them to its plant. ``noise`` (default: none) is seeded by
    ``seed``; ``zmp_foot_input`` is ``"footprints"`` or ``"poses"``
    (:class:`ZmpSensor`), or None for no ZMP sensor. Nothing needs seeding
    or initialising afterwards.
    """
    plant = robot.plant
    noise = noise if noise is not None else SensorNoise()
    if not isinstance(noise, SensorNoise):
        raise TypeError(f"noise must be a SensorNoise, got {type(noise).__name__}")
    noise.validate()
    seed = _check_seed(seed)
    if not plant.is_finalized() or not plant.time_step() > 0.0:
        raise ValueError("add_sensors needs a finalized, discrete MultibodyPlant")
    if not plant.has_sampled_output_ports():
        raise ValueError(
            "add_sensors needs use_sampled_output_ports=True: otherwise the reaction forces "
            "feed through from the plant's inputs and are not samples"
        )
    prefix = plant.GetModelInstanceName(robot.model)

    model = encoder_model(robot, noise, seed)
    encoders = builder.AddSystem(make_encoders(model))
    encoders.set_name(f"{prefix}_encoders")
    builder.Connect(plant.get_state_output_port(), encoders.GetInputPort("plant_state"))

    imu = builder.AddSystem(make_imu(robot, noise, seed))
    imu.set_name(f"{prefix}_imu")
    builder.Connect(plant.get_state_output_port(), imu.GetInputPort("plant_state"))
    builder.Connect(plant.get_body_poses_output_port(), imu.GetInputPort("body_poses"))
    builder.Connect(
        plant.get_body_spatial_velocities_output_port(), imu.GetInputPort("body_spatial_velocities")
    )
    builder.Connect(
        plant.get_body_spatial_accelerations_output_port(), imu.GetInputPort("body_spatial_accelerations")
    )

    ft = builder.AddSystem(
        ForceTorqueSensors(
            plant, robot.model, force_n=noise.force_n, torque_nm=noise.torque_nm, seed=seed,
            period_s=plant.time_step(), force_bias_n=noise.force_bias_n, torque_bias_nm=noise.torque_bias_nm,
        )
    )
    ft.set_name(f"{prefix}_force_torque")
    builder.Connect(plant.get_reaction_forces_output_port(), ft.GetInputPort("reaction_forces"))
    wrenches = ft.GetOutputPort("wrenches")

    zmp_ports = {}
    if zmp_foot_input is not None:
        zmp = builder.AddSystem(ZmpSensor(zmp_foot_input))
        zmp.set_name(f"{prefix}_zmp")
        builder.Connect(wrenches, zmp.GetInputPort("wrenches"))
        zmp_ports = dict(
            zmp=zmp,
            zmp_foot_input=zmp.get_foot_input_port(),
            p_WZ=zmp.GetOutputPort("p_WZ"),
            measured_zmp=zmp.GetOutputPort("p_WZ_xy"),
            normal_force=zmp.GetOutputPort("normal_force"),
            foot_normal_forces=zmp.GetOutputPort("foot_normal_forces"),
        )

    return Sensors(
        period=plant.time_step(),
        encoders=encoders,
        encoder_model=model,
        imu=imu,
        force_torque=ft,
        joint_positions=encoders.GetOutputPort("position"),
        joint_velocities=encoders.GetOutputPort("velocity"),
        imu_orientation=imu.GetOutputPort("orientation"),
        imu_angular_velocity=imu.GetOutputPort("angular_velocity"),
        imu_linear_acceleration=imu.GetOutputPort("linear_acceleration"),
        wrist_ft={s: ft.GetOutputPort(f"{s}_wrist_ft") for s in spec.SIDES},
        foot_ft={s: ft.GetOutputPort(f"{s}_foot_ft") for s in spec.SIDES},
        wrenches=wrenches,
        **zmp_ports,
    )
