"""How long the plans took: kept per kind (whole-arm, tool-only) for ``GET /v1/cell`` and the metrics."""

from __future__ import annotations

from collections import deque

import numpy as np

from ..metrics import METRICS
from .replanner import PlanOutcome

PLAN_TIMES_KEPT = 2000  # the planning times of the last this many plans are kept [-]


class PlanTimes:
    """Per finished plan: its times [s], its kind and whether it planned against parts.

    The times: in the planner, on a CPU, to its result, to the planner's start.
    """

    def __init__(self, kept: int = PLAN_TIMES_KEPT) -> None:
        self._times: deque[tuple[float, float, float, float, bool, bool]] = deque(maxlen=kept)
        self.budget_cut = 0  # whole-arm plans whose detours the planning budget cut [-]
        # choices among alternatives: (alternatives offered, judged in full, cut by the budget, to the result [s],
        # in the planner [s])
        self._choices: deque[tuple[int, int, bool, float, float]] = deque(maxlen=kept)

    def record(self, outcome: PlanOutcome) -> None:
        """A plan that came back (an error is not a planning time)."""
        if outcome.error is None:
            self._times.append((outcome.compute, outcome.cpu, outcome.seconds, outcome.way_there,
                                outcome.job.arm is not None, bool(outcome.job.problem.parts)))
            METRICS.plan_seconds.observe(outcome.seconds)
            self.budget_cut += bool(getattr(outcome.result, "budget_cut", False))  # whole-arm plans only
            alternatives = getattr(outcome.result, "alternatives", None)
            if alternatives is not None and len(alternatives) > 1:
                self._choices.append((len(alternatives), int(outcome.result.judged),  # type: ignore[union-attr]
                                      bool(outcome.result.budget_cut), outcome.seconds,  # type: ignore[union-attr]
                                      outcome.compute))

    def choices(self) -> dict[str, dict]:
        """Choices among alternatives, by how many were offered.

        For each: n, p50 / p99 / max to the result and p99 in the planner [ms], how many alternatives
        each judged in full (a histogram), and how many the budget cut.
        """
        out: dict[str, dict] = {}
        for k in sorted({c[0] for c in self._choices}):
            rows = [c for c in self._choices if c[0] == k]
            wall = np.array([c[3] for c in rows]) * 1e3
            compute = np.array([c[4] for c in rows]) * 1e3
            judged: dict[str, int] = {}
            for c in rows:
                judged[str(c[1])] = judged.get(str(c[1]), 0) + 1
            out[str(k)] = {"n": len(rows), "p50": float(np.percentile(wall, 50)), "p99": float(np.percentile(wall, 99)),
                           "max": float(wall.max()), "compute_p99": float(np.percentile(compute, 99)),
                           "judged": dict(sorted(judged.items(), key=lambda kv: int(kv[0]))),
                           "budget_cut": sum(c[2] for c in rows)}
        return out

    def stats(self) -> dict[str, dict[str, float]]:
        """Planning time [ms], whole-arm, tool-only and (either) against parts: in the planner, on a CPU, overall, n.

        Whole-arm also counts the plans whose detours the budget cut (``budget_cut``).

        p50 / p99 / max in the planner, p50 / p99 on a CPU, p99 overall. In the planner is its wall
        clock (preempted by the cell's other processes; on a CPU is the work itself); ``p99_wall``
        is from the job's start to its result, the worker's scheduling included, and ``p99_there`` from the job's
        start to the planner's (the way to a planner process and its wake-up).
        """
        out = {}
        kinds = (("whole_arm", lambda w, p: w), ("tool_only", lambda w, p: not w), ("with_parts", lambda w, p: p))
        for name, kind in kinds:
            kept = np.array([times for *times, w, p in self._times if kind(w, p)]).reshape(-1, 4) * 1e3
            if len(kept):
                out[name] = {"p50": float(np.percentile(kept[:, 0], 50)), "p99": float(np.percentile(kept[:, 0], 99)),
                             "max": float(kept[:, 0].max()), "cpu_p50": float(np.percentile(kept[:, 1], 50)),
                             "cpu_p99": float(np.percentile(kept[:, 1], 99)),
                             "p99_wall": float(np.percentile(kept[:, 2], 99)),
                             "p99_there": float(np.percentile(kept[:, 3], 99)), "n": float(len(kept))}
                if name == "whole_arm":
                    out[name]["budget_cut"] = float(self.budget_cut)
        if self._choices:
            out["choice"] = self.choices()  # type: ignore[assignment]
        return out
