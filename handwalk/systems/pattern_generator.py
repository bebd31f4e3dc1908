"""The walking pattern generator and the footstep-list plan source.

:class:`WalkingPatternGenerator` wraps :func:`handwalk.walking.fast_method.generate`:
it regenerates the whole-body reference in the same tick that a new step
plan arrives, and does nothing otherwise. A new plan starts from the feet
where the current reference stands them (:func:`handwalk.walking.gait.on_stance`),
so that no plan moves a foot that is on the ground, and a plan that moves a
step in flight continues the swing under way
(:func:`handwalk.walking.gait.continued_swing`). Its periodic unrestricted
update runs at the control rate only to notice a new plan (a comparison of
one object); the reference, the last plan seen and the generation log all live in
abstract state.

:class:`FootstepListSource` stands in for the torso transition planner: it
emits, at the start of every step of a fixed footstep list, the plan of that
step and the next ones.
"""

from __future__ import annotations

import bisect
import dataclasses
import math
import time

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import EventStatus, LeafSystem

from handwalk.constants import CONTROL_PERIOD_S
from handwalk.systems.hand_pose_vector import HAND_COMMAND_SIZE, HAND_SLOT, unpack_hand
from handwalk.walking import fast_method as fm
from handwalk.walking.gait import SIDES, StepPlan, continued_swing, on_stance
from handwalk.walking.reference import REF, WalkingReference
from handwalk.util.immutable import CopiesAsItself

#: Rate at which the generator looks for a new plan (s): the control period.
CHECK_PERIOD_S = CONTROL_PERIOD_S


@dataclasses.dataclass(frozen=True)
class GenerationLog(CopiesAsItself):
    """Every generation so far: the start time of its window (s),
    corrections computed, largest ZMP error of the returned trajectory (m),
    and the largest of it that a correction can remove (m: the error less
    its start mode, see :func:`fast_method.iterate_zmp`); and failures
    (message per failed plan). Immutable, so it copies as itself. (Wall
    times are not state: see :meth:`WalkingPatternGenerator.attach_generation_timer`.)"""

    window_start_s: tuple[float, ...] = ()
    iterations: tuple[int, ...] = ()
    zmp_error_max: tuple[float, ...] = ()
    zmp_error_correctable_max: tuple[float, ...] = ()
    arm_ik_ok: tuple[bool, ...] = ()
    failures: tuple[str, ...] = ()

    @property
    def count(self) -> int:
        return len(self.window_start_s)

    def appended(
        self,
        window_start_s: float,
        iterations: int,
        zmp_error_max: float,
        zmp_error_correctable_max: float,
        arm_ik_ok: bool = True,
    ) -> "GenerationLog":
        return dataclasses.replace(
            self,
            window_start_s=self.window_start_s + (window_start_s,),
            iterations=self.iterations + (iterations,),
            zmp_error_max=self.zmp_error_max + (zmp_error_max,),
            zmp_error_correctable_max=self.zmp_error_correctable_max + (zmp_error_correctable_max,),
            arm_ik_ok=self.arm_ik_ok + (arm_ik_ok,),
        )

    def failed(self, message: str) -> "GenerationLog":
        return dataclasses.replace(self, failures=self.failures + (message,))


def _hands_from_vector(v: np.ndarray) -> fm.ConstantHands:
    R, p = zip(*(unpack_hand(np.asarray(v, dtype=float), s) for s in SIDES))
    return fm.ConstantHands(np.array(R), np.array(p))


#: Time constant of the hand-velocity estimate (s): smooths the 1 ms
#: differences of the command without lagging a walk-paced motion.
HAND_VELOCITY_FILTER_S = 0.05


#: Entries of the 24-vector hand command holding p_WH of both hands (l, r).
_HAND_POSITIONS = np.concatenate([np.arange(HAND_SLOT[s].start + 9, HAND_SLOT[s].start + 12) for s in SIDES])


def _hand_positions(v: np.ndarray) -> np.ndarray:
    """p_WH of both hands (6,: l then r) from the 24-vector (m)."""
    return np.asarray(v, dtype=float)[_HAND_POSITIONS]


@dataclasses.dataclass(frozen=True)
class GeneratorMemory(CopiesAsItself):
    """The generator's abstract state, in one value so that Drake clones one
    object, not three, on every tick's update: the current reference, the
    last plan acted on (None before the first) and the generation log.
    Immutable, so it copies as itself."""

    reference: WalkingReference
    plan: StepPlan | None
    log: GenerationLog


class WalkingPatternGenerator(LeafSystem):
    """Event-triggered fast ZMP pattern generation (paper Sec. 3).

    Input ``step_plan`` (abstract): a :class:`StepPlan`; a new value is a new
        plan. None (or an unconnected port) means no plan yet.
    Input ``desired_hand_poses`` (24-vector, :mod:`hand_pose_vector`): both
        hands' desired world poses now (the command the compensator holds
        them at), carried on at their filtered velocity until the plan's
        last touchdown (:func:`fast_method.prediction_horizon`), then held.
    Input ``hand_deficit`` (12, optional): the jump filter's position
        deficit and its rate per hand (:class:`HandCommandFilter`
        ``position_deficit``), decaying at ``jump_omega`` (rad/s); while the
        filter spreads a jump, the prediction goes on to where the command
        is (:class:`fast_method.ExtrapolatedHands`). Unconnected: none.
    Output ``reference`` (abstract): the current :class:`WalkingReference`.
    Output ``generation_log`` (abstract): the :class:`GenerationLog`.

    State: a :class:`GeneratorMemory` (abstract) and the hand-velocity
    filter (discrete).
    Before the first plan the reference stands on ``left``/``right`` with the
    hands at ``initial_hand_poses``.
    """

    def __init__(
        self,
        left,
        right,
        initial_hand_poses: np.ndarray,
        gait_params=None,
        params: fm.FastMethodParams = fm.FastMethodParams(),
        check_period: float = CHECK_PERIOD_S,
        jump_omega: float = 0.0,
    ):
        super().__init__()
        self.set_name("pattern_generator")
        v = np.asarray(initial_hand_poses, dtype=float)
        if v.shape != (HAND_COMMAND_SIZE,):
            raise ValueError(f"initial_hand_poses must be a {HAND_COMMAND_SIZE}-vector, got shape {v.shape}")
        if not check_period > 0.0:
            raise ValueError(f"check_period must be positive, got {check_period}")
        kwargs = {} if gait_params is None else {"gait_params": gait_params}
        standing = fm.standing_reference(left, right, _hands_from_vector(v), 0.0, params=params, **kwargs)
        self._params = params
        self._memory_index = self.DeclareAbstractState(Value[object](GeneratorMemory(standing, None, GenerationLog())))
        # The hand command's last positions and filtered velocity (m, m/s),
        # for the prediction of the hands over the next step (Sec. 6).
        self._hand_memory = self.DeclareDiscreteState(np.concatenate([_hand_positions(v), np.zeros(6)]))
        self._check_period = float(check_period)
        self._filter_alpha = self._check_period / (HAND_VELOCITY_FILTER_S + self._check_period)
        self._plan_port = self.DeclareAbstractInputPort("step_plan", Value[object](None))
        self._hands_port = self.DeclareVectorInputPort("desired_hand_poses", HAND_COMMAND_SIZE)
        self._deficit_port = self.DeclareVectorInputPort("hand_deficit", 12)
        self._jump_omega = float(jump_omega)
        self.DeclareAbstractOutputPort(
            "reference",
            lambda: Value[object](standing),
            self._calc_reference,
            prerequisites_of_calc={self.abstract_state_ticket(self._memory_index)},
        )
        self.DeclareAbstractOutputPort(
            "generation_log",
            lambda: Value[object](GenerationLog()),
            self._calc_log,
            prerequisites_of_calc={self.abstract_state_ticket(self._memory_index)},
        )
        self.DeclarePeriodicUnrestrictedUpdateEvent(check_period, 0.0, self._update)
        self._generation_timer = None

    def attach_generation_timer(self, timer) -> None:
        """Times every generation into ``timer`` (``add_ms(duration)``, e.g.
        a :class:`~handwalk.systems.tick_timer.GenerationTimes`), outside
        every Context; None detaches."""
        self._generation_timer = timer

    def step_plan_input(self):
        return self._plan_port

    def desired_hand_poses_input(self):
        return self._hands_port

    def reference_output(self):
        return self.GetOutputPort("reference")

    def generation_log_output(self):
        return self.GetOutputPort("generation_log")

    def _update(self, context, state):
        # Every tick: filter the hand velocity, on plain floats (numpy on
        # 6-vectors costs more than the arithmetic); then act only on a new plan.
        hands_now = self._hands_port.Eval(context)
        filter_value = state.get_mutable_discrete_state(self._hand_memory).get_mutable_value()
        last = filter_value.tolist()  # last positions (6), filtered velocity (6)
        p_now = _hand_positions(hands_now).tolist()
        if all(map(math.isfinite, p_now)):
            alpha, h = self._filter_alpha, self._check_period
            v_est = [v + alpha * ((p - p_last) / h - v) for p, p_last, v in zip(p_now, last[:6], last[6:])]
            filter_value[:] = p_now + v_est
        else:
            v_est = last[6:]
        plan = self._plan_port.Eval(context) if self._plan_port.HasValue(context) else None
        memory = context.get_abstract_state(self._memory_index).get_value()
        if plan is None or plan is memory.plan or plan == memory.plan:
            return EventStatus.Succeeded()
        if not isinstance(plan, StepPlan):
            raise ValueError(f"step_plan must carry a StepPlan, got {type(plan).__name__}")
        new_memory = state.get_mutable_abstract_state(self._memory_index)
        incoming = plan
        if memory.reference is not None:
            # A step re-planned in flight continues the reference's swing
            # (walking.gait.continued_swing). The feet stand where the
            # current reference put them, whatever the plan's maker
            # believes (walking.gait.on_stance): read just before the
            # plan's first lift-off, when both feet stand.
            plan = continued_swing(plan, memory.reference.plan)
            t_stand = plan.steps[0].t_lift - 1e-6 if plan.steps else plan.t_start
            feet = memory.reference.balance_sample(max(t_stand, plan.t_start))
            plan = on_stance(plan, *(
                (*feet[REF.foot_p[k]], feet[REF.foot_yaw[k]]) for k in range(2)))
        wall0 = time.perf_counter()
        try:
            now = _hands_from_vector(hands_now)
            v_WH = np.reshape(v_est, (2, 3))
            deficit = rate = None
            if self._deficit_port.HasValue(context):
                owed = np.reshape(self._deficit_port.Eval(context), (2, 2, 3))
                if np.isfinite(owed).all():
                    deficit, rate = owed[:, 0], owed[:, 1]
                    v_WH = v_WH + rate  # the output's velocity plus the deficit's is the command's
            hands = fm.ExtrapolatedHands(
                now.R_WH, now.p_WH, v_WH, context.get_time(),
                fm.prediction_horizon(plan, context.get_time()),
                deficit, rate, self._jump_omega,
            )
            reference, report = fm.generate(plan, hands, memory.reference, context.get_time(), self._params)
        except (fm.GenerationError, ValueError) as err:
            # Keep the current reference (it ends standing) and record why.
            new_memory.set_value(dataclasses.replace(memory, plan=incoming, log=memory.log.failed(str(err))))
            return EventStatus.Succeeded()
        if self._generation_timer is not None:
            self._generation_timer.add_ms((time.perf_counter() - wall0) * 1e3)
        log = memory.log.appended(
            reference.t0,
            report.iterations,
            report.zmp_error_max[report.best_iteration],
            report.zmp_error_correctable_max[report.best_iteration],
            report.arm_ik_ok,
        )
        new_memory.set_value(GeneratorMemory(reference, incoming, log))
        return EventStatus.Succeeded()

    def _calc_reference(self, context, output):
        output.set_value(self.reference(context))

    def _calc_log(self, context, output):
        output.set_value(self.log(context))

    def reference(self, context) -> WalkingReference:
        """The reference held in ``context`` (this system's context)."""
        return context.get_abstract_state(self._memory_index).get_value().reference

    def log(self, context) -> GenerationLog:
        return context.get_abstract_state(self._memory_index).get_value().log


class FootstepListSource(LeafSystem):
    """Feeds a fixed footstep list to the generator, one plan per step.

    ``walk`` holds the whole footstep list with its timing. From time 0 the
    output is the plan of the first ``preview_steps`` steps; from the start
    of step k (the touchdown of step k − 1) it is the plan of steps
    k..k+preview_steps−1, starting from the feet as they stand then. The
    plans are built once here; the output only selects one by time, so the
    generator sees a new plan in the very tick a step starts.

    Output ``step_plan`` (abstract): the current :class:`StepPlan`.
    """

    def __init__(self, walk: StepPlan, preview_steps: int = 3):
        super().__init__()
        self.set_name("footstep_list")
        if not isinstance(walk, StepPlan):
            raise ValueError(f"walk must be a StepPlan, got {type(walk).__name__}")
        if not (isinstance(preview_steps, int) and preview_steps >= 2):
            raise ValueError(f"preview_steps must be an int >= 2 (a preview of at least 2 steps), got {preview_steps!r}")
        feet = {"l": walk.left, "r": walk.right}
        self._times: list[float] = []
        self._plans: list[StepPlan] = []
        for k, f in enumerate(walk.steps):
            t_start = walk.t_start if k == 0 else walk.steps[k - 1].t_touchdown
            self._times.append(-np.inf if k == 0 else t_start)
            steps = walk.steps[k : k + preview_steps]
            self._plans.append(StepPlan(t_start, feet["l"], feet["r"], steps, walk.params, walk.step_index + k))
            feet[f.side] = f
        if not self._plans:
            self._times.append(-np.inf)
            self._plans.append(StepPlan(walk.t_start, walk.left, walk.right, (), walk.params, walk.step_index))
        self.DeclareAbstractOutputPort("step_plan", lambda: Value[object](self._plans[0]), self._calc)

    @property
    def plans(self) -> tuple[StepPlan, ...]:
        return tuple(self._plans)

    def _calc(self, context, output):
        # Times are compared with a 1 µs margin: step starts fall on ticks.
        i = bisect.bisect_right(self._times, context.get_time() + 1e-6) - 1
        output.set_value(self._plans[max(i, 0)])
