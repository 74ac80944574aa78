"""How long the plans took: kept per kind (whole-arm, tool-only) for ``GET /v1/cell`` and the metrics."""

from __future__ import annotations

from collections import deque

import numpy as np

from ..metrics import METRICS
from .replanner import PlanOutcome

PLAN_TIMES_KEPT = 2000  # the planning times of the last this many plans are kept [-]


class PlanTimes:
    """Per finished plan: its times [s] (in the planner, on a CPU, to its result, to the planner's start) and kind."""

    def __init__(self, kept: int = PLAN_TIMES_KEPT) -> None:
        self._times: deque[tuple[float, float, float, float, bool]] = deque(maxlen=kept)
        self.budget_cut = 0  # whole-arm plans whose detours the planning budget cut [-]

    def record(self, outcome: PlanOutcome) -> None:
        """A plan that came back (an error is not a planning time)."""
        if outcome.error is None:
            self._times.append((outcome.compute, outcome.cpu, outcome.seconds, outcome.way_there,
                                outcome.job.arm is not None))
            METRICS.plan_seconds.observe(outcome.seconds)
            self.budget_cut += bool(getattr(outcome.result, "budget_cut", False))  # whole-arm plans only

    def stats(self) -> dict[str, dict[str, float]]:
        """Planning time [ms], whole-arm and tool-only: in the planner, on a CPU, overall, and n.

        Whole-arm also counts the plans whose detours the budget cut (``budget_cut``).

        p50 / p99 / max in the planner, p50 / p99 on a CPU, p99 overall. In the planner is its wall
        clock (preempted by the cell's other processes; on a CPU is the work itself); ``p99_wall``
        is from the job's start to its result, the worker's scheduling included, and ``p99_there`` from the job's
        start to the planner's (the way to a planner process and its wake-up).
        """
        out = {}
        for name, whole in (("whole_arm", True), ("tool_only", False)):
            kept = np.array([times for *times, w in self._times if w == whole]).reshape(-1, 4) * 1e3
            if len(kept):
                out[name] = {"p50": float(np.percentile(kept[:, 0], 50)), "p99": float(np.percentile(kept[:, 0], 99)),
                             "max": float(kept[:, 0].max()), "cpu_p50": float(np.percentile(kept[:, 1], 50)),
                             "cpu_p99": float(np.percentile(kept[:, 1], 99)),
                             "p99_wall": float(np.percentile(kept[:, 2], 99)),
                             "p99_there": float(np.percentile(kept[:, 3], 99)), "n": float(len(kept))}
                if whole:
                    out[name]["budget_cut"] = float(self.budget_cut)
        return out
