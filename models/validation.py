"""A layout's model validated on scenarios drawn for it: the learned planner alone, auto, and nothing unsafe.

``draw`` gives plan requests of the public check's kind for a layout, not of the training's: an
operator pose of ``models.operator``, a start and a goal anywhere in the box (a cell centre one
time in five, as in the public check), ``END_CLEARANCE`` from the envelope, not in a cell out of reach, in two
cells; about half with the straight move blocked; each one solvable (the search planner, the
oracle here, plans it), drawn from a seed the training never saw. A training sample is drawn
where the grid's own label verifies (``models.dataset``), so the model's figures there are the
easier ones (the shipped model: 100 % of 1,000 such samples, 119 of the public 120). ``evaluate`` plans each one
twice through the same code as ``spader plan --cell`` (``service.planning.plan_request``): with
the learned planner forced (``mlp``: the model alone, no fallback) and with ``auto`` (direct, the
model, then the search); as Ray tasks, on this machine or a cluster. ``problems`` judges every
answer that says ok from its samples alone, as the public check judges one: it ends at the start
and the goal, at rest; it keeps the speed cap, the box and the clearance from the operator's
envelope at every sample; and its samples are continuous. An ok answer with a problem is unsafe.
"""

from __future__ import annotations

import gc
import hashlib
import os
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from service.core.envelope import DEFAULT_CLEARANCE, build_envelope
from service.core.pipeline import PlanProblem, plan
from service.core.trajectory import MAX_SPEED_CAP
from service.layout import CellLayout

from .dataset import DIRECT_KEEP, MIN_MOVE
from .operator import sample_operator

END_TOLERANCE = 1e-3  # an answer ends within this of its start and goal [m]
REST_TOLERANCE = 1e-3  # and at rest within this [m/s]
SPEED_TOLERANCE = 1e-3  # the speed cap is kept within this share [-]
BOX_TOLERANCE = 1e-6  # every sample within the box by this [m]
CLEARANCE_TOLERANCE = 1e-3  # every sample at least the clearance less this from the envelope [m] (samples ~1 mm apart)
CONTINUITY_FACTOR = 1.5  # successive samples no farther apart than this times the cap times the period [-]
CHUNK = 50  # scenarios a task plans [-]
CENTRE_SHARE = 0.2  # starts and goals on a cell centre (the public check: 45 of its 240 ends) [-]
MAX_DRAWS = 500  # draws per scenario before giving up [-]
# Ends at least this far from the envelope: the public check's kind (its least is 0.081 m), not the clearance's
# edge, where a start is a degenerate problem that no planner's first motion can leave along more than a few ways [m]
END_CLEARANCE = 0.08
DRAW_STREAM = 7  # the generator's third key: never a training sample's stream, whatever the seed [-]


def draw(layout: CellLayout, n: int, seed: int) -> list[dict]:
    """``n`` plan requests of the public check's kind for ``layout``, each solvable, drawn with ``seed``."""
    return [draw_one(layout, seed, i) for i in range(n)]


def draw_one(layout: CellLayout, seed: int, index: int) -> dict:
    """Scenario ``index`` of ``seed``: drawn from its own generator until it is one (``draw``)."""
    grid = layout.grid
    rng = np.random.default_rng([seed, index, DRAW_STREAM])
    blocked = grid.blocked_mask
    for _ in range(MAX_DRAWS):
        human = sample_operator(rng, grid)
        env = build_envelope(human)
        start, goal = (_end(rng, layout) for _ in range(2))
        if np.linalg.norm(goal - start) < MIN_MOVE or grid.cell_of(start) == grid.cell_of(goal):
            continue
        if blocked[grid.flat_index(grid.cell_of(start))] or blocked[grid.flat_index(grid.cell_of(goal))]:
            continue
        if min(float(env.distance(start)), float(env.distance(goal))) < END_CLEARANCE:
            continue
        direct_blocked = float(env.segment_distance(start, goal)) < DEFAULT_CLEARANCE
        if not direct_blocked and rng.random() >= DIRECT_KEEP:
            continue
        oracle = plan(PlanProblem(start, goal, env, DEFAULT_CLEARANCE, grid=grid), "search")
        if not oracle.ok:
            continue
        return {"id": f"{seed}-{index}", "start": start.tolist(), "goal": goal.tolist(), "human": human,
                "direct_blocked": direct_blocked, "oracle_length": oracle.path_length}
    raise RuntimeError(f"scenario {index}: none drawn in {MAX_DRAWS} draws")


def _end(rng: np.random.Generator, layout: CellLayout) -> np.ndarray:
    """A start or a goal: a cell centre one time in ``CENTRE_SHARE``, else anywhere in the box [m]."""
    grid = layout.grid
    if rng.random() < CENTRE_SHARE:
        return np.asarray(grid.centre(tuple(int(rng.integers(1, n + 1)) for n in grid.shape)))  # type: ignore[arg-type]
    return rng.uniform(layout.box_lo, layout.box_hi)


def problems(request: dict, response: dict, layout: CellLayout) -> list[str]:
    """What is wrong with an ok ``response`` to ``request`` in ``layout``, judged from its samples alone."""
    rows = np.asarray(response.get("samples") or [], float)
    if rows.ndim != 2 or rows.shape[0] < 2 or rows.shape[1] < 7:
        return ["no samples"]
    t, p, v = rows[:, 0], rows[:, 1:4], rows[:, 4:7]
    cap = float(request.get("max_speed", MAX_SPEED_CAP))
    clearance = float(request.get("clearance", DEFAULT_CLEARANCE))
    out = []
    ends = (np.linalg.norm(p[0] - request["start"]), np.linalg.norm(p[-1] - request["goal"]))
    if max(ends) > END_TOLERANCE:
        out.append("does not run from the start to the goal")
    if max(np.linalg.norm(v[0]), np.linalg.norm(v[-1])) > REST_TOLERANCE:
        out.append("does not start and end at rest")
    speed = float(np.max(np.linalg.norm(v, axis=1)))
    if speed > cap * (1.0 + SPEED_TOLERANCE):
        out.append(f"speed {speed:.4f} m/s over the cap {cap} m/s")
    lo, hi = np.array(layout.workspace.lower), np.array(layout.workspace.upper)
    if np.any(p < lo - BOX_TOLERANCE) or np.any(p > hi + BOX_TOLERANCE):
        out.append("leaves the workspace box")
    human = request.get("human")
    if human is not None:
        d = float(np.min(build_envelope(human).distance(p)))
        if d < clearance - CLEARANCE_TOLERANCE:
            out.append(f"comes {d:.4f} m from the operator's envelope, under the clearance {clearance} m")
    dt = np.diff(t)
    step = np.linalg.norm(np.diff(p, axis=0), axis=1)
    if np.any(dt <= 0.0) or np.any(step > CONTINUITY_FACTOR * cap * dt + 1e-6):
        out.append("its samples jump")
    return out


@dataclass(frozen=True)
class Outcome:
    """One scenario's two plans: the model alone and auto (status, ok, unsafe problems) and their times [ms]."""

    id: str
    mlp_status: str
    mlp_ok: bool
    mlp_unsafe: list[str]
    auto_status: str
    auto_ok: bool
    auto_unsafe: list[str]
    mlp_ms: float
    auto_ms: float


_MODELS: dict[str, object] = {}  # a worker's models, by the sha256 of their bytes


def _model(model_bytes: bytes, layout: CellLayout):  # noqa: ANN202 - service.mlp.WaypointModel
    """The worker's session over ``model_bytes`` (written once to a file of its own), checked for ``layout``."""
    from service.mlp import WaypointModel

    key = hashlib.sha256(model_bytes).hexdigest()
    if key not in _MODELS:
        path = Path(tempfile.gettempdir()) / f"spader-validate-{key[:16]}-{os.getpid()}.onnx"
        path.write_bytes(model_bytes)
        try:
            _MODELS[key] = WaypointModel.load(path, layout=layout)
        finally:
            path.unlink(missing_ok=True)  # the session holds the model: the file is not needed again
        # The worker's modules, kernels and model (~140,000 objects) out of the collector's scans: a full collection
        # of them costs ~90 ms of CPU and came about once in 120 plans, in the middle of a timed one
        gc.collect()
        gc.freeze()
    return _MODELS[key]


def evaluate_chunk(layout_json: str, model_bytes: bytes, seed: int, begin: int, end: int) -> list[dict]:
    """Scenarios ``begin`` .. ``end`` - 1 of ``seed`` drawn in the layout (its JSON) and planned twice; as dicts.

    A Ray task's body: each planned with the model alone and with auto.
    """
    from service.planning import plan_request
    from service.schema import PlanRequest

    layout = CellLayout.model_validate_json(layout_json)
    model = _model(model_bytes, layout)
    out = []
    for r in (draw_one(layout, seed, i) for i in range(begin, end)):
        body = {k: r[k] for k in ("start", "goal", "human")}
        answers = {}
        for planner in ("mlp", "auto"):
            req = PlanRequest.model_validate({**body, "planner": planner}, context={"layout": layout})
            resp = plan_request(req, model, layout).model_dump()
            # timed again: a fresh worker loads each of the planner's compiled kernels the first time a plan takes
            # its path (~0.1 s from numba's cache), which the service does once at start-up (its warm-up)
            t0 = time.perf_counter()
            plan_request(req, model, layout)
            answers[planner] = (resp, (time.perf_counter() - t0) * 1e3)
        (m, m_ms), (a, a_ms) = answers["mlp"], answers["auto"]
        out.append(asdict(Outcome(
            r["id"], m["status"], bool(m["ok"]), problems(body, m, layout) if m["ok"] else [],
            a["status"], bool(a["ok"]), problems(body, a, layout) if a["ok"] else [], round(m_ms, 3), round(a_ms, 3))))
    return out


def evaluate(layout: CellLayout, model_path: Path, scenarios: int, seed: int, workers: int = 1,
             address: str | None = None, chunk: int = CHUNK, progress: bool = True) -> list[dict]:
    """``evaluate_chunk`` over ``scenarios`` drawn with ``seed``, as Ray tasks; the outcomes in order."""
    import ray
    from tqdm import tqdm

    from .labelling import ray_init

    ray_init(workers, address)
    try:
        text, blob = layout.model_dump_json(), ray.put(model_path.read_bytes())
        task = ray.remote(evaluate_chunk)
        refs = [task.remote(text, blob, seed, b, min(b + chunk, scenarios)) for b in range(0, scenarios, chunk)]
        bar = tqdm(total=scenarios, unit="scenario", desc="validating", disable=not progress)
        results: dict[int, list[dict]] = {}
        pending = {ref: k for k, ref in enumerate(refs)}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                k = pending.pop(ref)
                results[k] = ray.get(ref)
                bar.update(len(results[k]))
        bar.close()
    finally:
        ray.shutdown()
    return [o for k in range(len(refs)) for o in results[k]]


def summary(outcomes: list[dict]) -> dict:
    """The figures of a validation: success of the model alone and of auto, unsafe answers, plan times."""
    n = max(len(outcomes), 1)
    mlp_ms = np.array([o["mlp_ms"] for o in outcomes] or [np.nan])
    auto_ms = np.array([o["auto_ms"] for o in outcomes] or [np.nan])
    failed = [o["id"] for o in outcomes if not o["mlp_ok"]]
    return {
        "scenarios": len(outcomes),
        "mlp_alone_success": sum(o["mlp_ok"] for o in outcomes) / n,
        "auto_success": sum(o["auto_ok"] for o in outcomes) / n,
        "unsafe": sum(bool(o["mlp_unsafe"]) + bool(o["auto_unsafe"]) for o in outcomes),
        "unsafe_examples": [(o["id"], o["mlp_unsafe"] or o["auto_unsafe"]) for o in outcomes
                            if o["mlp_unsafe"] or o["auto_unsafe"]][:5],
        "mlp_failed_examples": failed[:10],
        "mlp_ms_p50": round(float(np.median(mlp_ms)), 3), "mlp_ms_p99": round(float(np.percentile(mlp_ms, 99)), 3),
        "auto_ms_p50": round(float(np.median(auto_ms)), 3), "auto_ms_p99": round(float(np.percentile(auto_ms, 99)), 3),
    }
