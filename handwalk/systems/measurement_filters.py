"""The controllers' processing of the raw foot force readings, discrete at
1 kHz: the feet's tare, the ZMP from the believed soles, and its low-pass,
in one system.

The three are one LeafSystem (:class:`ZmpReadingFilter`) whose outputs are
the parts of one vector, its *reading*, computed once a tick and read by its
update too; :class:`MeasuredZmp` splits it into named ports in C++
(:mod:`handwalk.systems.bundled`), so that the whole system makes two calls
from C++ into Python a tick (the reading and the update). The math is
compiled, in :mod:`handwalk.walking.filters` (tare, low-pass) and
:mod:`handwalk.walking.foot_zmp` (the ZMP of the readings); the state
(tares, sums, filter output) lives in the Context.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import LeafSystem

from handwalk.constants import CONTROL_PERIOD_S
from handwalk.model import spec
from handwalk.systems.bundled import BundledOutputs, bundle_size, part_slices
from handwalk.systems.sensors import (
    FOOT_ROWS,
    FT_SENSORS,
    MIN_NORMAL_FORCE_N,
    FootSensorGeometry,
    zmp_of_stacked_readings,
)
from handwalk.walking.foot_zmp import geometry_array
from handwalk.walking.filters import learn_foot_tares, low_pass_gain, low_pass_step

#: A foot whose reading is within this (N) of the plate's weight, along the
#: sole normal and after the current tare, is taken to be in the air ...
UNLOADED_N = 20.0
#: ... once it has been so this long (s): the first tens of ms after the
#: load leaves a foot it may still brush the ground.
UNLOADED_SETTLE_S = 0.05


#: The parts of the reading (:class:`ZmpReadingFilter`'s ``reading`` port),
#: in order, and the output ports of :class:`MeasuredZmp`: (name, size).
READING_LAYOUT = (("p_WZ_xy", 2), ("p_WZ", 3), ("foot_normal_forces", 2), ("foot_cops", 4),
                  ("wrenches", 6 * len(FT_SENSORS)))
#: Where the low-passed p_WZ_xy, which the update keeps, lies in the reading.
_FILTERED = part_slices(READING_LAYOUT)[0]


class ZmpReadingFilter(LeafSystem):
    """The tare, the ZMP and its low-pass as one LeafSystem with one vector
    output, ``reading`` (:data:`READING_LAYOUT`); :class:`MeasuredZmp` is
    the system to use, and documents the parts, the inputs and the tare."""

    def __init__(self, time_constant_s: float, tare: bool = True, min_normal_force: float = MIN_NORMAL_FORCE_N):
        super().__init__()
        self.set_name("zmp_reading")
        if not min_normal_force > 0.0:
            raise ValueError(f"min_normal_force must be > 0 N, got {min_normal_force!r}")
        self._gain = low_pass_gain(time_constant_s, CONTROL_PERIOD_S)
        self._learns_tare = bool(tare)
        self._min_force = float(min_normal_force)
        self._rows = np.array([FOOT_ROWS.start, FOOT_ROWS.start + 6], dtype=np.int64)  # each foot's first row
        self._geometry = geometry_array([FootSensorGeometry.from_spec(s) for s in spec.SIDES])
        n = 6 * len(FT_SENSORS)
        self._raw = self.DeclareVectorInputPort("wrenches", n)
        self._poses = self.DeclareVectorInputPort("sole_poses", 24)
        self._tare = self.DeclareDiscreteState(n)
        self._sums = self.DeclareDiscreteState(12)
        self._counts = self.DeclareDiscreteState(2)
        self._unloaded_since = self.DeclareDiscreteState([math.inf, math.inf])
        self._y = self.DeclareDiscreteState(2)
        self._primed = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(CONTROL_PERIOD_S, 0.0, self._update)
        self._reading = self.DeclareVectorOutputPort(
            "reading", bundle_size(READING_LAYOUT), self._calc_reading,
            prerequisites_of_calc={self._raw.ticket(), self._poses.ticket(), self.xd_ticket()},
        )

    @property
    def gain(self) -> float:
        """The low-pass's a per tick."""
        return self._gain

    def tare(self, context):
        """The current tare (24, :data:`FT_SENSORS` order)."""
        return context.get_discrete_state(self._tare).get_value().copy()

    def _calc_reading(self, context, output):
        # This tick's reading: the readings less the tare, their ZMP on the
        # believed soles, and its low-pass from the state's last output (the
        # first tick passes it through).
        tared = self._raw.Eval(context) - context.get_discrete_state(self._tare).get_value()
        p_WZ, _, normals, cops = zmp_of_stacked_readings(tared, self._poses.Eval(context).reshape(2, 12),
                                                   self._geometry, self._min_force)
        u = p_WZ[:2].tolist()
        if context.get_discrete_state(self._primed).get_value()[0] > 0.0:
            u = low_pass_step(context.get_discrete_state(self._y).get_value().tolist(), u, self._gain)
        output.SetFromVector(np.concatenate([u, p_WZ, normals, cops.reshape(4), tared]))

    def _update(self, context, discrete_state):
        discrete_state.get_mutable_value(self._y)[:] = self._reading.Eval(context)[_FILTERED]
        discrete_state.get_mutable_value(self._primed)[0] = 1.0
        if self._learns_tare:
            learn_foot_tares(
                self._raw.Eval(context), self._poses.Eval(context), self._geometry, self._rows,
                context.get_time(), UNLOADED_N, UNLOADED_SETTLE_S,
                discrete_state.get_mutable_value(self._tare), discrete_state.get_mutable_value(self._sums),
                discrete_state.get_mutable_value(self._counts), discrete_state.get_mutable_value(self._unloaded_since),
            )


class MeasuredZmp(BundledOutputs):
    """The measured ZMP: foot F/T readings, tared, to the low-passed p_WZ.

    Inputs: ``wrenches`` (24: the raw stacked readings of the four F/T
    sensors, [τ; f] in each S, :data:`FT_SENSORS` order; the feet's are
    used) and ``sole_poses`` (24: the believed X_WF of the left and right
    sole F, R row-major then p, m; from the estimator, never ground truth).

    Outputs, each from this tick's inputs (no added tick):

    - ``p_WZ_xy`` (2, m, world): the ZMP of the tared readings and the
      believed soles (:func:`~handwalk.walking.foot_zmp.zmp_of_feet`)
      through a first-order low-pass y_k = y_{k−1} + a (u_k − y_{k−1}),
      a = h / (τ + h), delay τ = ``time_constant_s``; the first tick passes
      its input through;
    - ``p_WZ`` (3, m, world): the ZMP before the low-pass;
    - ``foot_normal_forces`` (2, N): each foot's tared normal force along
      its sole normal, less the plate's weight (touchdown detection);
    - ``foot_cops`` (4, m): each foot's centre of pressure (x, y) in its
      sole frame F, left then right; (0, 0) for a foot under
      ``min_normal_force`` (the estimator's rolling contact);
    - ``wrenches`` (24): the readings less the tare; the wrists' pass as
      they are (their reader tares them: the hand's weight is part of what
      it subtracts).

    The tare (``tare=True``): each tick a foot is in the air (its normal
    reading within :data:`UNLOADED_N` of the plate's weight for
    :data:`UNLOADED_SETTLE_S`), its reading minus the plate's weight (from
    the believed sole orientation) is added to a running mean, which is
    that foot's tare: the sensor's offset plus the mean of the plate's
    inertial force over the swing (which starts and ends at rest, so it
    nearly cancels) plus σ/√n of white noise. Until a foot has swung its
    tare is zero; with ``tare=False`` it stays zero.

    A Diagram of the :class:`ZmpReadingFilter` that computes it all and the
    C++ Demultiplexer that splits its reading into these ports.
    """

    def __init__(self, time_constant_s: float, tare: bool = True, min_normal_force: float = MIN_NORMAL_FORCE_N):
        super().__init__(ZmpReadingFilter(time_constant_s, tare, min_normal_force), "reading", READING_LAYOUT,
                         "measured_zmp")

    @property
    def gain(self) -> float:
        """The low-pass's a per tick."""
        return self.leaf.gain

    def tare(self, root_context):
        """The current tare (24, :data:`FT_SENSORS` order), in a root Context."""
        return self.leaf.tare(self.leaf_context(root_context))
