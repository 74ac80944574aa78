"""The planning times the cell reports (``GET /v1/cell`` ``plan_ms``), and the plans the budget cut."""

from __future__ import annotations

import numpy as np

from service.control.plan_times import PlanTimes
from service.control.replanner import PlanContext, PlanJob, PlanOutcome
from service.core.arm import HOME_POSTURE
from service.core.arm_plan import ArmPlan, ArmProblem, Candidate
from service.core.envelope import Envelope
from service.core.parts import Part
from service.core.pipeline import PlanProblem, PlanResult, PlanStatus


def _outcome(whole_arm: bool, verdicts: tuple[str, ...] = (), compute: float = 0.002,
             error: str | None = None, parts: tuple[Part, ...] = ()) -> PlanOutcome:
    problem = PlanProblem(np.array([0.1, 0.2, 0.3]), np.array([0.4, 0.2, 0.3]), parts=parts)
    arm = ArmProblem(HOME_POSTURE, HOME_POSTURE, Envelope.empty(), 0.03, 0.02) if whole_arm else None
    job = PlanJob(PlanContext(1, 0, "new move", 0.0), problem, arm)
    tool = PlanResult(PlanStatus.NO_SAFE_PATH, "x", "none")
    cands = tuple(Candidate(0.08 * k, "mlp", 1.0, 1.0, None, 0.2, v) for k, v in enumerate(verdicts))
    result = None if error else (ArmPlan(tool, None, None, cands) if whole_arm else tool)
    return PlanOutcome(job, result, error, seconds=compute + 0.001, compute=compute, cpu=compute, way_there=0.0005)


def test_whole_arm_and_tool_only_plans_are_kept_apart_and_the_budget_cut_ones_counted() -> None:
    times = PlanTimes()
    times.record(_outcome(True, ("chosen", "slower")))
    times.record(_outcome(True, ("chosen", "not planned: over the 8 ms budget"), compute=0.004))
    times.record(_outcome(False, compute=0.001))
    times.record(_outcome(True, error="boom"))  # an error is not a planning time
    stats = times.stats()
    assert stats["whole_arm"]["n"] == 2 and stats["whole_arm"]["budget_cut"] == 1
    assert stats["whole_arm"]["max"] == 4.0 and stats["whole_arm"]["p99_wall"] > 4.9
    assert stats["whole_arm"]["p99_there"] == 0.5  # from the job's start to the planner's [ms]
    assert stats["tool_only"]["n"] == 1 and "budget_cut" not in stats["tool_only"]
    assert "with_parts" not in stats  # no plan had parts to keep clear of


def test_plans_against_parts_are_reported_of_their_own_whatever_their_kind() -> None:
    part = (Part(3, np.array([0.45, 0.12, 0.08]), np.full(3, 0.04)),)
    times = PlanTimes()
    times.record(_outcome(True, ("chosen",), compute=0.006, parts=part))
    times.record(_outcome(False, compute=0.003, parts=part))
    times.record(_outcome(True, ("chosen",), compute=0.001))
    stats = times.stats()
    assert stats["with_parts"]["n"] == 2 and stats["with_parts"]["max"] == 6.0
    assert stats["whole_arm"]["n"] == 2 and stats["tool_only"]["n"] == 1


def test_choices_are_reported_by_the_alternatives_offered_with_how_many_were_judged_in_full() -> None:
    from service.core.choice import OVER_BUDGET, Alternative, Choice

    def choice(offered: int, judged: int, seconds: float) -> PlanOutcome:
        alts = tuple(Alternative(i, 1.0, 2.0 if i < judged else float("nan"),
                                 "slower" if i < judged else f"{OVER_BUDGET} 8 ms budget") for i in range(offered))
        base = _outcome(True, ("chosen",))
        return PlanOutcome(base.job, Choice(base.result, 0, alts), None, seconds=seconds, compute=seconds - 0.001)

    times = PlanTimes()
    for k in range(10):
        times.record(choice(8, 2 if k < 9 else 8, 0.004 + 0.001 * k))
    times.record(choice(3, 3, 0.003))
    times.record(_outcome(True, ("chosen",)))  # one goal: not a choice
    stats = times.stats()["choice"]
    assert set(stats) == {"8", "3"}
    eight = stats["8"]
    assert eight["n"] == 10 and eight["judged"] == {"2": 9, "8": 1} and eight["budget_cut"] == 9
    assert abs(eight["max"] - 13.0) < 1e-9 and 12.0 < eight["p99"] <= 13.0 + 1e-9 and abs(eight["p50"] - 8.5) < 1e-9
    assert stats["3"]["judged"] == {"3": 1} and stats["3"]["budget_cut"] == 0
