"""A move with alternatives: the goal predicted to be reached soonest under the monitor, and its verified plan.

A client (or the PLC's job table) offers several goals for one move, any of which will do; the
service knows where the operator is and what the separation monitoring will allow. ``choose``:

1. **Bounds.** Each goal gets a lower bound of the time any plan of this planner takes to reach
   it: the straight move at the time law's limits from rest (a path around anything is longer
   and turns), or, from a moving start, the distance at the speed cap.
2. **Blocked goals.** A goal the operator's (predicted) envelope is within S_p of (``blocking``:
   S_p of an arm arriving there at the creep speed, straight at the person, and the update band)
   would stop the arm on its way in or trap it once there: it is not judged while another is free.
3. **Judged in full, soonest bound first** (the current goal first when re-choosing): the whole-arm
   plan of ``arm_plan.judge_arm`` without its detours (or, for a program without planning, the
   straight move of ``judge_direct``), ranked by the time the monitor is predicted to allow. A goal
   is not judged when its bound cannot beat the best predicted so far (it could not be chosen), nor
   once the time spent and the longest judgement so far would not fit in ``ArmProblem.budget`` less
   ``CERTIFY_RESERVE`` (an anytime rule, as for the detours: the first goal is always judged; the
   cut shows in the verdicts). The first goal judged gets its detours (farther from the person) as
   ``plan_arm`` gives them, within that budget, the others not; the goal ahead, if it is another and
   the monitor slows it, then gets them too, budget permitting. A single goal is planned as
   ``plan_arm`` plans it.
4. **From rest**, a goal whose first motion the monitor would refuse (``move_off``), or that the
   monitor is predicted to stop within ``STOPS_AT_ONCE`` of its start, ranks after every goal the
   arm may go to now.
   With ``penalties`` (the expected wait for the operator at each goal, ``core.reach``), a goal's
   time is its prediction plus its penalty, in the ranking, the pruning and the hysteresis alike.
5. **Hysteresis.** When re-choosing (``current``), another goal wins only if the current one is
   blocked, has no plan that may start, or the other is predicted to arrive (a finite time: not
   a plan the monitor stops too) ``SWITCH_GAIN`` sooner.
6. **Certified.** The winner's whole arm is certified between its samples (``certify_best``); a
   goal whose candidates all fail gives way to the next. Nothing unverified is chosen.

Pure functions, SI units; goals are indexed from 0 in the order they were offered.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from .arm_plan import DETOUR_WORTH, ArmPlan, ArmProblem, Judgement, certify_best, judge_arm, judge_direct, progress
from .geometry import FloatArray
from .kinematics import LINK_RADII
from .pipeline import PlanProblem, PlanStatus, WaypointProposer
from .ssm import CREEP_SPEED, protective_separation
from .trajectory import HEADROOM, RAMP_PEAK_FACTOR, Trajectory

SWITCH_GAIN = 1.0  # another goal replaces the current one only this much sooner, unless the current is blocked [s]
STOPS_AT_ONCE = 0.3  # from rest, a plan the monitor is predicted to stop within this of its start is no start [s]
FIRST_MOTION = 0.2  # a trajectory from rest heads where its first this much of time takes it [s]
BOUND_SLACK = 0.02  # the time law's straight line in closed form over-estimates its fitted duration by at most this [-]
# Of the planning budget, what is kept for the winner's certification between its samples after the judging (measured:
# p99 1.6 ms of the choices among eight in the production cell) [s].
CERTIFY_RESERVE = 0.002

#: Why a standing arm may not move off along a direction [m] at up to a peak speed [m/s] (None: it may).
MoveOff = Callable[[FloatArray, float], "str | None"]


def initial_direction(traj: Trajectory) -> FloatArray:
    """Where a trajectory from rest heads first: its displacement over the first ``FIRST_MOTION`` [m]."""
    p0, _, _ = traj.at_time(0.0)
    p1, _, _ = traj.at_time(min(FIRST_MOTION, traj.duration))
    return np.asarray(p1 - p0)


@dataclass(frozen=True)
class Alternative:
    """One offered goal as the choice judged it: its bound and predicted time [s], and the verdict."""

    index: int
    bound: float  # no plan reaches it sooner [s]
    predicted: float  # at the monitor's predicted override [s] (inf: it stops, or no plan; nan: not judged)
    verdict: str  # "chosen", "slower", "blocked: ...", "no plan: ...", "not judged: ...", "refused: ..."
    penalty: float = 0.0  # the expected wait for the operator there, added to its time in the ranking [s]

    @property
    def judged(self) -> bool:
        """True when its plans were made and judged (not screened out, pruned or cut by the budget)."""
        return not math.isnan(self.predicted)


@dataclass(frozen=True, eq=False)
class Choice:
    """The chosen goal (``index``, None when none could be chosen), its plan, and every alternative's verdict."""

    plan: ArmPlan
    index: int | None
    alternatives: tuple[Alternative, ...]
    switch: str = ""  # why ``index`` rather than the current goal, when re-choosing and it differs

    @property
    def ok(self) -> bool:
        """True when a goal was chosen with a verified plan."""
        return self.index is not None and self.plan.ok

    @property
    def judged(self) -> int:
        """How many alternatives were judged in full."""
        return sum(a.judged for a in self.alternatives)

    @property
    def budget_cut(self) -> bool:
        """True when the planning budget cut the choice (an alternative or a detour left unjudged)."""
        return self.plan.budget_cut or any(a.verdict.startswith(OVER_BUDGET) for a in self.alternatives)

    # The chosen plan's, as an ``ArmPlan`` reads: what the controller takes from a plan.
    @property
    def result(self):  # noqa: ANN201 - the tool's PlanResult
        """The chosen goal's tool plan."""
        return self.plan.result

    @property
    def trajectory(self):  # noqa: ANN201 - the tool's Trajectory, or None
        """The chosen goal's trajectory when ok."""
        return self.plan.trajectory if self.ok else None

    @property
    def path(self):  # noqa: ANN201 - the ArmPath, or None
        """The arm along it."""
        return self.plan.path

    @property
    def speed(self):  # noqa: ANN201 - the SpeedPrediction, or None
        """The monitor's predicted override along it."""
        return self.plan.speed

    @property
    def planner(self) -> str:
        """Who made the chosen tool path."""
        return self.plan.planner

    @property
    def waypoints(self) -> FloatArray:
        """The chosen path's waypoints [m]."""
        return self.plan.waypoints

    @property
    def reason(self) -> str:
        """Why no goal was chosen (a single goal: its plan's reason; else every alternative's verdict), or "ok"."""
        if self.ok:
            return self.plan.reason
        if len(self.alternatives) <= 1:
            return self.plan.reason
        return "; ".join(f"goal {a.index}: {a.verdict}" for a in self.alternatives)


OVER_BUDGET = "not judged: over the"  # the verdict of an alternative the budget cut begins so [-]


def blocking_distance(arm: ArmProblem) -> float:
    """The separation [m] under which the operator blocks a goal: S_p arriving at the creep speed, and the band.

    Straight at the person, with the monitor's T_r, Z_d and (with a measured speed) the
    person's speed: nearer, the monitor would bring the arm to a standstill on its way in, and a
    standing arm there could not move off towards them.
    """
    s_p = protective_separation(CREEP_SPEED, arm.reaction_time, arm.sensing_z, arm.params, towards=1.0,
                                measured_speed=arm.measured_speed).total
    return float(s_p + arm.band)


def blocking(goal: FloatArray, arm: ArmProblem) -> str | None:
    """Why ``goal`` [m] is blocked by the operator (``arm.body``), or None.

    The arm's separation there is at most the tool point's distance less the flange capsule's
    radius: under ``blocking_distance`` it is blocked.
    """
    if arm.body.is_empty:
        return None
    d = float(arm.body.distance(np.asarray(goal, float))) - float(LINK_RADII[-1])
    s = blocking_distance(arm)
    if d < s:
        return f"blocked: the operator is {d:.3f} m from it, within S_p {s:.3f} m"
    return None


def time_bound(problem: PlanProblem, goal: FloatArray) -> float:
    """No trajectory of this planner reaches ``goal`` [m] from ``problem``'s start sooner than this [s].

    From rest, the time law's straight line in closed form: smoothstep ramps (peak acceleration
    1.5 dv / T) at ``HEADROOM`` of the limits, and a cruise between them; the timing fitted to the
    limits makes it at most 2 % shorter (``BOUND_SLACK``: measured 1.9 % over random straight
    moves), and a longer path, or one that turns, takes longer. From a moving start, the distance at
    the speed cap.
    """
    d = float(np.linalg.norm(np.asarray(goal, float) - problem.start))
    moving = float(np.linalg.norm(problem.start_velocity)) > 1e-9 or \
        float(np.linalg.norm(problem.start_acceleration)) > 1e-9
    if moving:
        return d / problem.max_speed
    v, a = HEADROOM * problem.max_speed, HEADROOM * problem.max_acceleration
    ramp = RAMP_PEAK_FACTOR * v / a  # a ramp from rest to v [s]; it covers v ramp / 2
    t = d / v + ramp if d >= v * ramp else 2.0 * RAMP_PEAK_FACTOR * math.sqrt(a * d / RAMP_PEAK_FACTOR) / a
    return (1.0 - BOUND_SLACK) * t


def _slowed(j: Judgement) -> bool:
    """True when the monitor is predicted to slow ``j``'s best candidate by more than ``DETOUR_WORTH``, or stop it."""
    best = j.best
    if best is None:
        return False
    cand = best[0]
    return cand.stops_at is not None or cand.predicted > cand.duration * (1.0 + DETOUR_WORTH)


def _startable(j: Judgement, from_rest: bool, move_off: MoveOff | None) -> str | None:
    """Why the best candidate of ``j`` may not start now (from rest: the monitor's move-off rule), or None."""
    best = j.best
    if best is None or not from_rest:
        return None
    cand, result, _, speed = best
    traj = result.trajectory
    assert traj is not None
    if move_off is not None:
        why = move_off(initial_direction(traj), traj.peaks()[0])
        if why is not None:
            return f"refused: {why}"
    if speed.stops_at is not None and speed.stops_at < STOPS_AT_ONCE:
        return f"refused: the monitor would stop it at once (a standstill predicted {speed.stops_at:.2f} s in)"
    return None


def choose(problem: PlanProblem, goals: FloatArray, arm: ArmProblem, proposer: WaypointProposer | None = None,
           current: int | None = None, direct_only: bool = False, move_off: MoveOff | None = None,
           penalties: FloatArray | None = None) -> Choice:
    """The goal of ``goals`` (k, 3) [m] predicted to be reached soonest from ``problem``'s start, planned and verified.

    ``current``: the goal chosen before (re-choosing: it is kept unless blocked, without a plan that
    may start, or ``SWITCH_GAIN`` slower than another). ``direct_only``: judge the straight move
    only (``judge_direct``: a program without planning). ``move_off``: the monitor's rule for a
    standing arm (from rest). ``penalties`` (k,) [s]: added to each goal's time.
    """
    goals = np.asarray(goals, float).reshape(-1, 3)
    k = len(goals)
    extra = np.zeros(k) if penalties is None else np.asarray(penalties, float).reshape(k)
    plain = replace(arm, detours=(0.0,))  # an alternative judged on its own plan, without detours
    budget = arm.budget - CERTIFY_RESERVE  # the winner's certification comes after the judging
    began = arm.clock()
    since = began if arm.sent is None else min(arm.sent, began)
    from_rest = float(np.linalg.norm(problem.start_velocity)) <= 1e-9 and \
        float(np.linalg.norm(problem.start_acceleration)) <= 1e-9
    bounds = [time_bound(problem, g) for g in goals]
    blocked = [blocking(g, arm) if k > 1 else None for g in goals]
    if all(b is not None for b in blocked):
        blocked = [None] * k  # every goal is blocked: each is judged as a single goal would be (the monitor decides)
    order = sorted(range(k), key=lambda i: (i != current, blocked[i] is not None, bounds[i] + extra[i]))
    verdicts: dict[int, Alternative] = {}
    judgements: dict[int, Judgement] = {}
    refusals: dict[int, str] = {}
    longest = 0.0

    def predicted(i: int) -> float:
        """Goal ``i``'s time: its prediction and its penalty (inf: no plan, or refused) [s]."""
        j = judgements.get(i)
        return float("inf") if j is None or j.best is None or i in refusals else j.best[0].predicted + extra[i]

    def to_beat() -> float:
        """The predicted time an unjudged goal must beat to be chosen [s]."""
        others = [predicted(i) for i in judgements if i != current]
        best = min(others, default=float("inf"))
        if current is not None and current in judgements and blocked[current] is None:
            best = min(best, predicted(current) - SWITCH_GAIN)
        return best

    hopeless = ""
    for i in order:
        if hopeless:
            verdicts[i] = Alternative(i, bounds[i], float("nan"), hopeless)
            continue
        if blocked[i] is not None:
            verdicts[i] = Alternative(i, bounds[i], float("nan"), blocked[i] or "", extra[i])
            continue
        if judgements:
            if bounds[i] + extra[i] >= to_beat():
                verdicts[i] = Alternative(i, bounds[i], float("nan"),
                                          f"not judged: no plan reaches it sooner than {bounds[i]:.2f} s", extra[i])
                continue
            if (arm.clock() - since) + longest > budget:
                verdicts[i] = Alternative(i, bounds[i], float("nan"), f"{OVER_BUDGET} {arm.budget * 1e3:.0f} ms budget",
                                          extra[i])
                continue
        t0 = arm.clock()
        sub = replace(problem, goal=goals[i])
        # a single goal is planned as plan_arm plans it, detours and all; of several, the first judged (the current,
        # or the soonest) so too within the choice's budget, the others on their own plans
        first_judged = not judgements
        j = judge_direct(sub, arm) if direct_only else judge_arm(
            sub, arm if k == 1 else (replace(arm, budget=budget) if first_judged else plain), proposer)
        longest = max(longest, arm.clock() - t0)
        judgements[i] = j
        if j.first is not None and j.first.status is PlanStatus.START_IN_ENVELOPE:
            hopeless = f"not judged: {j.first.reason}"  # the start is where it is: no goal has a plan from it
        why = _startable(j, from_rest, move_off)
        if why is not None:
            refusals[i] = why

    def rank(i: int) -> tuple[float, float, float]:
        j = judgements[i]
        if j.best is None:
            return (3.0, 0.0, bounds[i])
        key = progress(j.best)
        return (2.0 if i in refusals else key[0], key[1] + (extra[i] if key[0] == 0.0 else 0.0), bounds[i])

    ranked = sorted(judgements, key=rank)
    if k > 1 and not direct_only and ranked and ranked[0] != order[0] and _slowed(judgements[ranked[0]]) and \
            (arm.clock() - since) + longest <= budget:
        # the goal ahead is slowed by the monitor: its detours, farther from the person, may arrive sooner
        i = ranked[0]
        judgements[i] = judge_arm(replace(problem, goal=goals[i]), arm, proposer)
        why = _startable(judgements[i], from_rest, move_off)
        refusals.pop(i, None)
        if why is not None:
            refusals[i] = why
        ranked = sorted(judgements, key=rank)
    switch = ""
    if current is not None and current in judgements and ranked and ranked[0] != current:
        cur_ok = blocked[current] is None and current not in refusals and judgements[current].best is not None
        t_new = predicted(ranked[0])
        worth = bool(np.isfinite(t_new)) and t_new < predicted(current) - SWITCH_GAIN  # it arrives, and sooner
        if cur_ok and not worth:
            ranked.remove(current)
            ranked.insert(0, current)  # not worth a switch: two goals that both stop are no reason to turn
    chosen, plan = None, None
    failed: dict[int, str] = {}
    for i in ranked:
        j = judgements[i]
        if j.best is None:
            break  # ranked last: no alternative from here on has a plan
        p = certify_best(j, arm)
        if p.ok:
            chosen, plan = i, p
            break
        failed[i] = p.reason
    if chosen is None and not hopeless:
        # Every goal judged failed its certification (the links' bound against the parts comes only then): the
        # goals left unjudged for the judged ones' times are judged now, in order, until one verifies.
        for i in order:
            if i in judgements or blocked[i] is not None:
                continue
            sub = replace(problem, goal=goals[i])
            j = judge_direct(sub, arm) if direct_only else judge_arm(sub, plain, proposer)
            judgements[i] = j
            why = _startable(j, from_rest, move_off)
            if why is not None:
                refusals[i] = why
                continue
            if j.best is None:
                continue
            p = certify_best(j, arm)
            if p.ok:
                chosen, plan = i, p
                break
            failed[i] = p.reason
    if chosen is not None and current is not None and chosen != current:
        switch = _switch_reason(current, chosen, blocked, refusals, judgements, failed, predicted)
    for i, j in judgements.items():
        if i == chosen:
            verdict = "chosen"
        elif i in failed:
            verdict = f"no plan: {failed[i]}"
        elif j.best is None:
            verdict = certify_best(j, arm).reason
        elif i in refusals:
            verdict = refusals[i]
        else:
            verdict = "slower"
        verdicts[i] = Alternative(i, bounds[i], predicted(i) if j.best is not None else float("inf"), verdict,
                                  extra[i])
    alternatives = tuple(verdicts[i] for i in range(k))
    if plan is None:
        first = judgements[order[0]] if order and order[0] in judgements else None
        plan = certify_best(first, arm) if first is not None else certify_best(Judgement([], [], None), arm)
    return Choice(plan, chosen, alternatives, switch)


def _switch_reason(current: int, chosen: int, blocked: list[str | None], refusals: dict[int, str],
                   judgements: dict[int, Judgement], failed: dict[int, str],
                   predicted: Callable[[int], float]) -> str:
    """Why goal ``chosen`` replaces goal ``current``."""
    if blocked[current] is not None:
        why = f"goal {current} {blocked[current]}"
    elif current not in judgements:
        why = f"goal {current} was not judged"
    elif judgements[current].best is None or current in failed:
        why = f"goal {current} has no verified plan"
    elif current in refusals:
        why = f"goal {current} {refusals[current]}"
    else:
        why = f"goal {current} {_time_of(current, judgements, predicted)}"
    return f"{why}; goal {chosen} {_time_of(chosen, judgements, predicted)}"


def _time_of(i: int, judgements: dict[int, Judgement], predicted: Callable[[int], float]) -> str:
    """Goal ``i``'s predicted time as a switch event says it: the monitor's time and the operator's wait apart."""
    j = judgements.get(i)
    if j is None or j.best is None:
        return "has no plan"
    t = j.best[0].predicted
    if not math.isfinite(t):
        return "predicted to be stopped by the monitor on its way (it gets farthest)"
    wait = predicted(i) - t
    return f"predicted {t:.2f} s" + (f" {wait:+.2f} s for the operator's reach" if abs(wait) >= 0.005 else "")
