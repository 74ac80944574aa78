"""The planning times the cell reports (``GET /v1/cell`` ``plan_ms``), and the plans the budget cut."""

from __future__ import annotations

import numpy as np

from service.control.plan_times import PlanTimes
from service.control.replanner import PlanContext, PlanJob, PlanOutcome
from service.core.arm import HOME_POSTURE
from service.core.arm_plan import ArmPlan, ArmProblem, Candidate
from service.core.envelope import Envelope
from service.core.pipeline import PlanProblem, PlanResult, PlanStatus


def _outcome(whole_arm: bool, verdicts: tuple[str, ...] = (), compute: float = 0.002,
             error: str | None = None) -> PlanOutcome:
    problem = PlanProblem(np.array([0.1, 0.2, 0.3]), np.array([0.4, 0.2, 0.3]))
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
