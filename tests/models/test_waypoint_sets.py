"""The waypoint-set network: its classes, its weight sharing, its outputs."""

from pathlib import Path

import numpy as np
import pytest

from models.waypoint_sets import build_sets, label_classes, lattice_symmetries, offset_orbits
from service.core.grid import DEFAULT_GRID

HELDOUT = Path(__file__).resolve().parents[1] / "data" / "heldout.npz"
N = DEFAULT_GRID.size


def _marginals(classes: np.ndarray) -> np.ndarray:
    """The targets a network certain of ``classes`` would output."""
    y = np.full((len(classes), N), -1.0)
    for k, c in enumerate(classes):
        if 1 <= c <= N:
            y[k, c - 1] = 1.0
        elif c > N:
            y[k, list(divmod(int(c) - 1 - N, N))] = 1.0
    return y


def test_label_classes_give_back_the_targets():
    data = np.load(HELDOUT)
    classes = label_classes(data["cells"], data["n_waypoints"])
    assert set(np.unique(data["n_waypoints"])) == {0, 1, 2}  # the file has every kind
    np.testing.assert_array_equal(_marginals(classes), data["targets"])
    with pytest.raises(ValueError, match="n_waypoints"):
        label_classes(np.zeros((1, 2, 3)), np.array([3]))


def test_symmetric_legs_share_their_weights():
    single, pair, n_single, n_pair = offset_orbits()
    ijk = np.stack(np.unravel_index(np.arange(N), DEFAULT_GRID.shape), 1)
    centre = np.array([2, 2, 2])

    def flat(p):
        return np.ravel_multi_index(tuple(p), DEFAULT_GRID.shape)

    rng = np.random.default_rng(0)
    for _ in range(50):
        a, w, c = rng.integers(0, N, 3)
        for r in lattice_symmetries():  # the images about the centre cell stay in the 5x5x5 grid
            a2, w2, c2 = (flat(r @ (ijk[i] - centre) + centre) for i in (a, w, c))
            assert pair[a, w, c] == pair[a2, w2, c2] and single[a, w] == single[a2, w2]
    # and only symmetric legs: a leg one cell long is not a leg two cells long, nor a diagonal one
    o = flat((0, 0, 0))
    assert len({single[o, flat((1, 0, 0))], single[o, flat((2, 0, 0))], single[o, flat((1, 1, 0))]}) == 3
    assert pair[o, flat((2, 0, 0)), flat((1, 0, 0))] != pair[o, flat((2, 0, 0)), flat((1, 1, 0))]
    # 35 leg offsets up to symmetry: the sorted absolute offsets, each 0..4
    assert int(n_pair) < N**3 // 100 and int(n_single) == 35


def _perturbed_sets(seed: int):  # noqa: ANN202 - torch is optional
    """A set network with its initial weights perturbed at random, so every term matters."""
    import torch

    torch.manual_seed(seed)
    net = build_sets()
    with torch.no_grad():
        for p in net.parameters():
            p.add_(0.3 * torch.randn_like(p))
    return net


def test_outputs_are_marginals_of_one_softmax():
    import torch

    net = _perturbed_sets(0)
    x = torch.from_numpy(np.load(HELDOUT)["inputs"][:32].astype(np.float32))
    with torch.no_grad():
        y = net(x).numpy()
        frozen = net.frozen()(x).numpy()
        p = torch.softmax(net.logits(x), 1).numpy()
    np.testing.assert_allclose(frozen, y, atol=1e-6)
    assert np.all(y >= -1.0) and np.all(y <= 1.0)
    # a pair that repeats a cell gets no probability, so a cell's marginal is at most 1
    pairs = p[:, 1 + N :].reshape(-1, N, N)
    assert np.all(np.diagonal(pairs, axis1=1, axis2=2) < 1e-30)
    # the outputs sum to 2 E[number of waypoints] - N
    expected = 2 * (p[:, 1 : 1 + N].sum(1) + 2 * pairs.sum((1, 2))) - N
    np.testing.assert_allclose(y.sum(1), expected, atol=1e-3)


def test_calibration_finds_the_logit_scale_of_sharper_targets():
    import torch

    from models.train import CALIBRATION_BOUNDS, calibrate

    net = _perturbed_sets(1)
    x = np.load(HELDOUT)["inputs"][:64].astype(np.float32)
    with torch.no_grad():
        sharper = net.frozen(2.0)(torch.from_numpy(x)).numpy()
        plain = net.frozen()(torch.from_numpy(x)).numpy()
    assert np.abs(sharper - plain).max() > 0.05  # the scale changes the outputs
    scale = calibrate(net.frozen(), x, sharper)
    assert CALIBRATION_BOUNDS[0] <= scale <= CALIBRATION_BOUNDS[1]
    assert abs(scale - 2.0) < 0.05
    assert calibrate(net.frozen(), x, plain) == pytest.approx(1.0, abs=0.05)
