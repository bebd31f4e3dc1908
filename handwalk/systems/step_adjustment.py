"""The step adjustment between the footstep source and the pattern generator.

Each time the footstep source starts a new plan (at the start of a step),
the plan is passed on with its next footprint moved by the capture-point
error of that moment, within the gait limits, and the steps after it
shifted with it (:mod:`handwalk.walking.step_adjustment`). Until the
swing foot lands, a capture-point error that asks for a different shift (a
push during the step) passes on the step's plan adjusted again, re-timed to
start then: before the lift-off it moves the foot about to swing, in the
air it moves the swinging foot's landing. The pattern generator regenerates
on the adjusted plan as on any new plan.

A landing is moved only while its foot is in the air. Once the estimator
reads the swinging foot loaded after its lift-off (it touched down early,
on ground a roll or a tilt brought up, or it never left), its landing is
where it stands: a move then would drag a loaded foot along the ground.
"""

from __future__ import annotations

import dataclasses

from pydrake.common.value import Value
from pydrake.systems.framework import EventStatus, LeafSystem

from handwalk.constants import CONTROL_PERIOD_S
from handwalk.util.immutable import CopiesAsItself
from handwalk.walking.gait import StepPlan
from handwalk.walking.step_adjustment import (
    StepAdjustmentLimits, adjust_plan, held_error, readjustable, readjusted_plan)

#: The latest a step's plan is adjusted again before its swing foot lifts,
#: and before it lands (s): four of the pattern generator's 5 ms samples.
READJUST_MARGIN_S = 0.02


@dataclasses.dataclass(frozen=True)
class AdjustmentMemory(CopiesAsItself):
    """The abstract state: the source plan last seen, the plan passed on,
    each foot's shift from the list (m, world), the feet's and the walk's
    shifts as they were when the source plan arrived (what a re-adjustment
    starts from), and the capture-point error the step is placed for (m,
    world: the step's peak, :func:`held_error`). The walk's shift and the
    number of plans that moved a foot are the discrete state behind
    ``adjustment``."""

    source: StepPlan
    plan: StepPlan
    foot_shift: tuple[tuple[float, float], tuple[float, float]] = ((0.0, 0.0), (0.0, 0.0))
    start_foot_shift: tuple[tuple[float, float], tuple[float, float]] = ((0.0, 0.0), (0.0, 0.0))
    start_walk_shift: tuple[float, float] = (0.0, 0.0)
    held_error: tuple[float, float] = (0.0, 0.0)


class StepAdjustment(LeafSystem):
    """Inputs
    ------
    step_plan (abstract): the footstep source's :class:`StepPlan`.
    capture_point_error: ξ_e (x, y), world (m): the estimated less the
        planned capture point, from the compensator (sensors only).
    foot_contact (optional): the estimator's ``contact`` (2: 1 for a foot
        that stands; left, right). Unconnected, a landing is moved until
        the plan's touchdown time whatever the foot does.

    Outputs
    -------
    step_plan (abstract): the adjusted plan, for the generator.
    adjustment: [walk shift x, y (m); number of adjusted plans].
    """

    def __init__(self, initial_plan: StepPlan, limits: StepAdjustmentLimits = StepAdjustmentLimits()):
        super().__init__()
        self.set_name("step_adjustment")
        if not isinstance(initial_plan, StepPlan):
            raise ValueError(f"initial_plan must be a StepPlan, got {type(initial_plan).__name__}")
        self._limits = limits
        self._source = self.DeclareAbstractInputPort("step_plan", Value[object](initial_plan))
        self._error = self.DeclareVectorInputPort("capture_point_error", 2)
        self._contact = self.DeclareVectorInputPort("foot_contact", 2)
        self._memory = self.DeclareAbstractState(Value[object](AdjustmentMemory(initial_plan, initial_plan)))
        ticket = {self.abstract_state_ticket(self._memory)}
        self.DeclareAbstractOutputPort(
            "step_plan", lambda: Value[object](initial_plan), self._calc_plan, prerequisites_of_calc=ticket
        )
        # [walk shift x, y; adjusted plans] as discrete state, so that its
        # port (logged every tick) is a state port, not a Python call.
        self._adjustment = self.DeclareDiscreteState(3)
        self.DeclareStateOutputPort("adjustment", self._adjustment)
        self.DeclarePeriodicUnrestrictedUpdateEvent(CONTROL_PERIOD_S, 0.0, self._update)

    @property
    def limits(self) -> StepAdjustmentLimits:
        """The gains and gait limits this step adjustment places steps by."""
        return self._limits

    def _update(self, context, state):
        source = self._source.Eval(context)
        memory = context.get_abstract_state(self._memory).get_value()
        x, y, count = context.get_discrete_state(self._adjustment).get_value().tolist()
        walk_shift, adjustments = (x, y), int(count)
        if source is memory.source or source == memory.source:
            # Outside the step (at its lift-off and landing), every tick
            # returns here, before reading the compensator.
            if not readjustable(source, context.get_time(), READJUST_MARGIN_S):
                return EventStatus.DidNothing()
            if self._landed(context, source):
                return EventStatus.DidNothing()
            held = held_error(memory.held_error, tuple(self._error.Eval(context).tolist()))
            if held == memory.held_error:
                return EventStatus.DidNothing()  # no new peak: the step is placed for it already
            start = {"l": memory.start_foot_shift[0], "r": memory.start_foot_shift[1]}
            again = readjusted_plan(source, context.get_time(), start, memory.start_walk_shift,
                                    walk_shift, held, self._limits, READJUST_MARGIN_S)
            if again is None:
                self._remember(state, dataclasses.replace(memory, held_error=held), walk_shift, adjustments)
                return EventStatus.Succeeded()
            plan, shifts, walk = again
            self._remember(state, dataclasses.replace(memory, plan=plan, foot_shift=(shifts["l"], shifts["r"]),
                                                      held_error=held), walk, adjustments + 1)
            return EventStatus.Succeeded()
        if not isinstance(source, StepPlan):
            raise ValueError(f"step_plan must carry a StepPlan, got {type(source).__name__}")
        shifts = {"l": memory.foot_shift[0], "r": memory.foot_shift[1]}
        error = tuple(self._error.Eval(context).tolist())
        plan, new_shifts, walk = adjust_plan(source, shifts, walk_shift, error, self._limits)
        moved = walk != walk_shift
        self._remember(state, AdjustmentMemory(source, plan, (new_shifts["l"], new_shifts["r"]),
                                               memory.foot_shift, walk_shift, error),
                       walk, adjustments + int(moved))
        return EventStatus.Succeeded()

    def _landed(self, context, source: StepPlan) -> bool:
        """Whether the step's swing foot stands after its lift-off time, as
        the estimator reads its load."""
        step = source.steps[0]
        if context.get_time() < step.t_lift or not self._contact.HasValue(context):
            return False
        return self._contact.Eval(context)[0 if step.side == "l" else 1] > 0.5

    def _remember(self, state, memory: AdjustmentMemory, walk_shift, adjustments: int) -> None:
        state.get_mutable_abstract_state(self._memory).set_value(memory)
        state.get_mutable_discrete_state(self._adjustment).SetFromVector([*walk_shift, float(adjustments)])

    def _calc_plan(self, context, output):
        output.set_value(context.get_abstract_state(self._memory).get_value().plan)
