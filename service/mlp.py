"""The ``mlp`` planner's model: one onnxruntime session over the exported waypoint network.

The session is created once (at start-up: in the CLI's ``main``, in the service's lifespan)
and reused for every request. One intra-op and one inter-op thread: a second intra-op
thread makes one inference of the shipped waypoint-set network only about 1.15x faster
(median of single requests: docs/benchmarks.md, from ``make bench``), but in the cell it
would take the core the control tick and the PLC emulator share.
The model only proposes waypoints; ``service.core.pipeline`` realises and verifies them.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from importlib import resources
from pathlib import Path

import numpy as np

from .core.decoding import candidates
from .core.geometry import FloatArray
from .core.grid import DEFAULT_GRID, Grid
from .core.pipeline import PlanProblem, obstacle_envelope
from .layout import DEFAULT_LAYOUT, CellLayout

log = logging.getLogger(__name__)

#: The shipped waypoint network, a resource of the service (trained and exported by ``spader train``, see
#: models/MODEL_CARD.md).
SHIPPED_MODEL = Path(str(resources.files("service").joinpath("resources", "waypoints.onnx")))


#: The ONNX metadata key of the layout a model was trained for (``service.layout``'s fingerprint); a model
#: without it predates the key and was trained for the default layout.
LAYOUT_KEY = "spader.layout_fingerprint"


class ModelError(RuntimeError):
    """The waypoint model file is missing, corrupt, of the wrong shape, or trained for another layout."""


class WaypointModel:
    """An onnxruntime session mapping grid encodings (n, size) to waypoint scores (n, size)."""

    def __init__(self, session: object, path: Path, grid: Grid = DEFAULT_GRID) -> None:
        self._session = session
        self.path = path
        self.grid = grid
        self._input = session.get_inputs()[0].name  # type: ignore[attr-defined]
        meta = session.get_modelmeta().custom_metadata_map  # type: ignore[attr-defined]
        self.fingerprint: str | None = meta.get(LAYOUT_KEY)  # None: trained before the key, for the default layout

    @classmethod
    def load(cls, path: Path | str, grid: Grid = DEFAULT_GRID, threads: int = 1,
             layout: CellLayout | None = None) -> WaypointModel:
        """Open ``path`` and check it on a zero input; raises ``ModelError`` with the reason.

        With ``layout`` (its grid then replaces ``grid``), the model must have been trained for it:
        the fingerprint it carries (or the default layout's, for a model without one) is the layout's.
        """
        import onnxruntime as ort

        if layout is not None:
            grid = layout.grid

        path = Path(path)
        if not path.is_file():
            raise ModelError(f"model file {path} does not exist")
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = threads
        opts.inter_op_num_threads = 1
        opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        opts.log_severity_level = 3
        try:
            session = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises several private exception types
            raise ModelError(f"model file {path} is not a valid ONNX model: {exc}") from exc
        model = cls(session, path, grid)
        if layout is not None:
            trained = model.fingerprint or DEFAULT_LAYOUT.fingerprint
            if trained != layout.fingerprint:
                raise ModelError(f"model file {path} was trained for the layout {trained}, not for this one "
                                 f"({layout.fingerprint}): it needs a model trained for its layout")
        try:
            out = model.scores(np.zeros((1, grid.size), np.float32))
        except Exception as exc:
            raise ModelError(f"model file {path} does not map {grid.size} inputs to outputs: {exc}") from exc
        if out.shape != (1, grid.size) or not np.all(np.isfinite(out)):
            raise ModelError(f"model file {path} gives outputs of shape {out.shape}, expected (1, {grid.size})")
        return model

    def scores(self, x: FloatArray) -> FloatArray:
        """Network outputs for encodings ``x`` (n, size), in [-1, 1]."""
        out = self._session.run(None, {self._input: np.asarray(x, np.float32)})[0]  # type: ignore[attr-defined]
        return np.asarray(out, dtype=float)

    def __call__(self, problem: PlanProblem) -> Iterator[FloatArray]:
        """Ranked waypoint candidates [m] for ``problem``, built lazily (a ``WaypointProposer``).

        The grid marks the person's cells and the cells the parts will occupy during the move
        (``obstacle_envelope``), so that the network proposes around both.
        """
        x = self.grid.encode(problem.start, problem.goal, obstacle_envelope(problem), problem.clearance)
        return candidates(self.scores(x[None, :])[0], problem.goal, self.grid)


def load_or_warn(path: Path | str | None, layout: CellLayout | None = None) -> tuple[WaypointModel | None, str]:
    """The model at ``path`` (for ``layout``), or None and the reason (logged as a warning).

    Without it ``auto`` plans by the straight move and the search.
    """
    if path is None:
        return None, "no model configured"
    try:
        return WaypointModel.load(path, layout=layout), ""
    except ModelError as exc:
        log.warning("%s; the auto planner falls back to search", exc)
        return None, str(exc)
