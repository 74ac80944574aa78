"""The workspace grid of paper 4.2: a box of cubic cells and its neural-network encoding.

Default: 5x5x5 cells of pitch 0.1 m; the 1-based cell (i, j, k) is centred at
``origin + pitch * (i, j, k)`` with origin (0, 0, 0), so the paper's (100, 100, 500) mm
is cell (1, 1, 5) and the box spans 0.05..0.55 m on each axis.

Encoding (paper Fig. 3, Fig. 4), flattened in C order over (i, j, k) (k fastest):
input start 0.5, goal -0.5, obstacle 1, free 0; output waypoint 1, else -1.
A cell is an obstacle when its centre lies inside the human envelope inflated by the
clearance, or when it is ``blocked`` (a layout's cells whose centre the arm cannot reach:
``service.layout``). The grid only informs planners: safety comes from continuous verification.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .envelope import Envelope
from .geometry import FloatArray

START_VALUE = 0.5
GOAL_VALUE = -0.5
OBSTACLE_VALUE = 1.0
FREE_VALUE = 0.0
WAYPOINT_VALUE = 1.0
NOT_WAYPOINT_VALUE = -1.0


@dataclass(frozen=True)
class Grid:
    """A box of ``shape`` cells of side ``pitch`` [m]; cell (1, 1, 1) is centred at ``origin + pitch``."""

    shape: tuple[int, int, int] = (5, 5, 5)
    pitch: float = 0.1
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    blocked: tuple[int, ...] = ()  # flat indices of cells that are always obstacles
    _centres: FloatArray = field(init=False, repr=False, compare=False)
    _blocked: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if any(n < 1 for n in self.shape):
            raise ValueError(f"grid.shape: every dimension must be >= 1, got {self.shape}")
        if not self.pitch > 0:
            raise ValueError(f"grid.pitch: must be > 0 m, got {self.pitch}")
        idx = np.stack(np.meshgrid(*(np.arange(1, n + 1) for n in self.shape), indexing="ij"), axis=-1)
        centres = np.asarray(self.origin) + self.pitch * idx.reshape(-1, 3)
        object.__setattr__(self, "_centres", centres)
        mask = np.zeros(len(centres), dtype=bool)
        if self.blocked:
            if min(self.blocked) < 0 or max(self.blocked) >= len(centres):
                raise ValueError(f"grid.blocked: cell indices must be in [0, {len(centres)})")
            mask[list(self.blocked)] = True
        object.__setattr__(self, "_blocked", mask)

    @property
    def size(self) -> int:
        """Number of cells."""
        return int(np.prod(self.shape))

    @property
    def box_lo(self) -> FloatArray:
        """Lower corner [m] of the workspace box."""
        return np.asarray(self.origin) + 0.5 * self.pitch

    @property
    def box_hi(self) -> FloatArray:
        """Upper corner [m] of the workspace box."""
        return np.asarray(self.origin) + (np.asarray(self.shape) + 0.5) * self.pitch

    @property
    def blocked_mask(self) -> np.ndarray:
        """Boolean (size,) mask of the blocked cells."""
        return self._blocked.copy()

    @property
    def centres(self) -> FloatArray:
        """Cell centres [m], shape (size, 3), in flat order."""
        return self._centres

    def contains(self, p: FloatArray, tol: float = 0.0) -> bool:
        """True when point ``p`` [m] is inside the workspace box (grown by ``tol`` [m])."""
        p = np.asarray(p, dtype=float)
        return bool(np.all(p >= self.box_lo - tol) and np.all(p <= self.box_hi + tol))

    def cell_of(self, p: FloatArray) -> tuple[int, int, int]:
        """The 1-based (i, j, k) of the cell containing ``p`` [m] (clamped into the grid)."""
        ijk = np.rint((np.asarray(p, float) - np.asarray(self.origin)) / self.pitch).astype(int)
        ijk = np.clip(ijk, 1, np.asarray(self.shape))
        return int(ijk[0]), int(ijk[1]), int(ijk[2])

    def flat_index(self, ijk: tuple[int, int, int]) -> int:
        """Flat index of the 1-based cell ``ijk``."""
        return int(np.ravel_multi_index(tuple(int(v) - 1 for v in ijk), self.shape))

    def centre(self, ijk: tuple[int, int, int]) -> FloatArray:
        """Centre [m] of the 1-based cell ``ijk``."""
        return np.asarray(self.origin) + self.pitch * np.asarray(ijk, dtype=float)

    def obstacle_mask(self, envelope: Envelope, clearance: float) -> np.ndarray:
        """Boolean (size,) mask of cells whose centre is inside the envelope inflated by ``clearance``, or blocked."""
        return np.asarray(envelope.distance(self.centres) < clearance) | self._blocked

    def encode(self, start: FloatArray, goal: FloatArray, envelope: Envelope, clearance: float) -> FloatArray:
        """The network input of paper Fig. 3: obstacle 1, free 0, then start 0.5 and goal -0.5 on top."""
        x = np.where(self.obstacle_mask(envelope, clearance), OBSTACLE_VALUE, FREE_VALUE)
        x[self.flat_index(self.cell_of(start))] = START_VALUE
        x[self.flat_index(self.cell_of(goal))] = GOAL_VALUE
        return x

    def encode_waypoints(self, cells: list[tuple[int, int, int]]) -> FloatArray:
        """The network target of paper Fig. 4: 1 at each waypoint cell, -1 elsewhere."""
        y = np.full(self.size, NOT_WAYPOINT_VALUE)
        for ijk in cells:
            y[self.flat_index(ijk)] = WAYPOINT_VALUE
        return y


DEFAULT_GRID = Grid()
