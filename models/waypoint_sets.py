"""The waypoint-set network: a feedforward network that scores every waypoint set the label can be.

A label (``service.core.cellpath``) is no waypoint, one cell, or an ordered pair of cells:
1 + n + n^2 classes on an n-cell grid. The network reads the grid's categories (start S,
goal G, obstacles O) and gives each class a logit, then a softmax; its 125 outputs are
the marginals 2 P(cell is a waypoint) - 1, in (-1, 1) like the paper's targets, so the
decoding and the planner are the same as for the paper's MLP.

The logit of a set adds, for each straight leg a-b of its path (start, waypoints, goal):

* the leg's cost, a learned function of the offset b - a;
* its log-probability of being clear, log sigmoid(t - sum_c O_c K(b - a, c - a)): every
  obstacle cell c adds a learned blocking weight K >= 0 that depends only on where c
  lies relative to the leg;

and, for each waypoint cell w, a learned per-cell term (the cell's preference and its
learned closeness to obstacles), weights for w being an obstacle, the start or the goal,
and a bias per number of waypoints. The geometry is shared: the cost and K depend on
offsets only (the same for every position in the grid) and are the same for the 48
rotations and mirror images of the cubic lattice, so K has about 12,000 free values
rather than n^3. Nothing is set by hand: all of it is learned from the labelled data.
Bounded to labels of at most two waypoints (``MAX_LABEL_WAYPOINTS``).
"""

from __future__ import annotations

import itertools

import numpy as np

from service.core.cellpath import MAX_LABEL_WAYPOINTS
from service.core.grid import DEFAULT_GRID, GOAL_VALUE, OBSTACLE_VALUE, START_VALUE, Grid

NAME = "sets"  # the structure's name in the report [-]
BLOCK_INIT = -3.0  # initial raw blocking weight: softplus(-3) = 0.05, nearly clear [-]
CLEAR_INIT = 3.0  # initial threshold t of the clear probability [-]
SET_BIASES_INIT = (4.0, 2.0, 0.0)  # initial biases of 0, 1, 2 waypoints: fewer first [-]
LOG_SCALES_INIT = (2.0, 1.0)  # initial log scales of the leg cost and of the blocking weights [-]
EXCLUDED = -1e4  # logit added to a pair that repeats a cell [-]


def lattice_symmetries() -> list[np.ndarray]:
    """The 48 signed permutation matrices: rotations and mirror images of the cubic lattice."""
    eye = np.eye(3, dtype=int)
    return [eye[list(p)] * np.array(s)[:, None] for p in itertools.permutations(range(3))
            for s in itertools.product((1, -1), repeat=3)]


def offset_orbits(grid: Grid = DEFAULT_GRID) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Weight-sharing indices of the network, from cell offsets and their 48 symmetric images.

    Returns ``single`` (n, n): orbit of the offset b - a for cells a, b; ``pair`` (n, n, n):
    orbit of the offsets (w - a, c - a) for a leg a-w and a cell c; and the numbers of orbits.
    """
    n, span = grid.size, 2 * max(grid.shape) - 1
    ijk = np.stack(np.unravel_index(np.arange(n), grid.shape), 1)
    offs = np.stack(np.unravel_index(np.arange(span**3), (span,) * 3), 1) - (span // 2)

    def code(o: np.ndarray) -> np.ndarray:
        o = o + span // 2
        return (o[..., 0] * span + o[..., 1]) * span + o[..., 2]

    u, v = np.repeat(offs, len(offs), 0), np.tile(offs, (len(offs), 1))
    single_canon = np.full(len(offs), np.iinfo(np.int64).max)
    pair_canon = np.full(len(u), np.iinfo(np.int64).max)
    for r in lattice_symmetries():
        single_canon = np.minimum(single_canon, code(offs @ r.T))
        pair_canon = np.minimum(pair_canon, code(u @ r.T) * len(offs) + code(v @ r.T))
    _, single_orbit = np.unique(single_canon, return_inverse=True)
    _, pair_orbit = np.unique(pair_canon, return_inverse=True)
    rel = code(ijk[None, :, :] - ijk[:, None, :])  # (a, b): offset b - a
    single = single_orbit.reshape(-1)[rel]
    pair = pair_orbit.reshape(-1)[rel[:, :, None] * len(offs) + rel[:, None, :]]
    return single, pair, np.array(single_orbit.max() + 1), np.array(pair_orbit.max() + 1)


def label_classes(cells: np.ndarray, n_waypoints: np.ndarray, grid: Grid = DEFAULT_GRID) -> np.ndarray:
    """Class index of each label: 0 no waypoint, 1 + w one cell, 1 + n + n w1 + w2 the ordered pair.

    ``cells`` (N, MAX_LABEL_WAYPOINTS, 3) 1-based in path order, ``n_waypoints`` (N,).
    """
    n = grid.size
    c = np.asarray(cells, dtype=np.int64) - 1
    flat = np.ravel_multi_index((np.clip(c[..., 0], 0, None), np.clip(c[..., 1], 0, None),
                                 np.clip(c[..., 2], 0, None)), grid.shape)
    k = np.asarray(n_waypoints)
    if np.any(k > MAX_LABEL_WAYPOINTS) or np.any(k < 0):
        raise ValueError(f"n_waypoints: the set network covers 0 to {MAX_LABEL_WAYPOINTS} waypoints")
    return np.where(k == 0, 0, np.where(k == 1, 1 + flat[:, 0], 1 + n + flat[:, 0] * n + flat[:, 1]))


def build_sets(grid: Grid = DEFAULT_GRID):  # noqa: ANN201 - torch is optional
    """The trainable waypoint-set network (``logits(x)`` for training, ``forward(x)`` the 125 outputs)."""
    import torch
    import torch.nn as nn
    import torch.nn.functional as F

    single, pair, n_single, n_pair = offset_orbits(grid)
    n = grid.size

    class Tables(nn.Module):
        """The materialised tables of a set network: what the ONNX graph holds."""

        def __init__(self, block, cost, near, cell, weights, biases, clear, portable=False, scale=1.0):  # noqa: ANN001
            super().__init__()
            self.scale = scale  # the logits' calibration factor, fitted after training (``calibrate``) [-]
            self.portable = portable  # stable operators only, each leg once: what the ONNX graph is built from
            self.cost, self.near, self.cell = cost, near, cell
            self.weights, self.biases, self.clear = weights, biases, clear
            self.register_buffer("repeat", EXCLUDED * torch.eye(n))
            if portable:
                # A leg a-w is the leg w-a (the table is symmetric), so the exported graph keeps the
                # n (n + 1) / 2 legs a <= w and gathers the full (n, n) after the clear probability:
                # half the table read per request and half the transcendental functions.
                a, w = torch.triu_indices(n, n)
                tri = torch.zeros(n, n, dtype=torch.long)
                tri[a, w] = torch.arange(len(a))
                tri[w, a] = torch.arange(len(a))
                self.register_buffer("legs", tri.reshape(-1))
                block = nn.Parameter(block[:, a * n + w].detach().clone(), requires_grad=False)
            self.block = block

        def logits(self, x: torch.Tensor) -> torch.Tensor:
            s = (x == START_VALUE).float()
            g = (x == GOAL_VALUE).float()
            o = (x == OBSTACLE_VALUE).float()
            b = x.shape[0]
            # The sum of the obstacles' weights on each leg a-w, reading only the rows of cells that
            # are obstacles somewhere in the batch: one request reads a few rows, not the whole table.
            used = torch.nonzero(o.amax(0)).reshape(-1)
            z = o.index_select(1, used) @ self.block.index_select(0, used) - self.clear
            # log P(leg a-w is clear) = log sigmoid(-z): fused for training; for export without log(0),
            # since an exported Log(Sigmoid) gives -inf for a hard-blocked leg, then 0 * inf = NaN
            # (onnxruntime's Softplus is finite too, but 3x slower than these elementwise operators).
            if self.portable:
                clear = -(torch.relu(z) + torch.log1p(torch.exp(-torch.abs(z))))
                clear = clear.index_select(1, self.legs).reshape(b, n, n)
            else:
                clear = F.logsigmoid(-z.reshape(b, n, n))
            from_start = torch.matmul(s[:, None, :], clear)[:, 0] - s @ self.cost  # the start's row of legs
            to_goal = torch.matmul(g[:, None, :], clear)[:, 0] - g @ self.cost
            w = self.weights
            cell = w[0] * o + w[1] * s + w[2] * g + self.cell + o @ self.near
            none = ((from_start * g).sum(1) + self.biases[0])[:, None]
            one = from_start + to_goal + cell + self.biases[1]
            two = ((from_start + cell)[:, :, None] + (clear - self.cost + self.repeat)
                   + (to_goal + cell)[:, None, :] + self.biases[2])
            return torch.cat([none, one, two.reshape(b, n * n)], 1)

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            logits = self.logits(x)
            p = torch.softmax(logits if self.scale == 1.0 else self.scale * logits, 1)
            p2 = p[:, 1 + n :].reshape(-1, n, n)
            return 2.0 * (p[:, 1 : 1 + n] + p2.sum(2) + p2.sum(1)) - 1.0

    class WaypointSets(nn.Module):
        single: torch.Tensor  # (n, n) orbit of each leg's offset
        pair: torch.Tensor  # (n, n, n) orbit of each (leg, obstacle cell) offset pair

        def __init__(self) -> None:
            super().__init__()
            self.register_buffer("single", torch.from_numpy(single))
            self.register_buffer("pair", torch.from_numpy(pair))
            self.block_raw = nn.Parameter(torch.full((int(n_pair),), BLOCK_INIT))
            self.cost_raw = nn.Parameter(0.01 * torch.randn(int(n_single)))
            self.near_raw = nn.Parameter(torch.zeros(int(n_single)))
            self.cell = nn.Parameter(torch.zeros(n))
            self.weights = nn.Parameter(torch.zeros(3))
            self.biases = nn.Parameter(torch.tensor(SET_BIASES_INIT))
            self.clear = nn.Parameter(torch.tensor(CLEAR_INIT))
            self.log_scales = nn.Parameter(torch.tensor(LOG_SCALES_INIT))

        def tables(self) -> Tables:
            k = torch.exp(self.log_scales[1]) * F.softplus(self.block_raw)[self.pair]  # (a, w, c)
            k = 0.5 * (k + k.transpose(0, 1))  # a leg a-w is the leg w-a
            cost = torch.exp(self.log_scales[0]) * self.cost_raw[self.single]
            cost = 0.5 * (cost + cost.T)
            block = k.reshape(n * n, n).T.contiguous()  # (c, a w): o @ block sums over the obstacles
            return Tables(block, cost, self.near_raw[self.single], self.cell, self.weights, self.biases, self.clear)

        def logits(self, x: torch.Tensor) -> torch.Tensor:
            return self.tables().logits(x)

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            return self.tables()(x)

        def frozen(self, scale: float = 1.0) -> nn.Module:
            """The same network with its tables computed once, as constants: for inference and export.

            ``scale`` multiplies the logits before the softmax (a calibration, see ``calibrate``).
            """
            with torch.no_grad():
                t = self.tables()
                return Tables(*(nn.Parameter(v.detach().clone(), requires_grad=False) for v in (
                    t.block, t.cost, t.near, t.cell, t.weights, t.biases, t.clear)), portable=True,
                    scale=float(scale)).eval()

    return WaypointSets()
