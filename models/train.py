"""`spader train`: the paper's MLP structures (and the waypoint-set network) on a data set, a report, ONNX.

``--sets`` adds ``models.waypoint_sets``, trained by cross-entropy on the label's set,
without the augmentation below (it shares its weights across the symmetries). The MLPs:

Needs the ``train`` extra (PyTorch). The grid values are read as categories (a first layer
without weights, see ``build_mlp``), then sigmoid hidden layers as in the paper; the output is
``tanh(z / 2) = 2 sigmoid(z) - 1`` in (-1, 1) for the +1 / -1 targets, trained with the
binary cross-entropy on the logits ``z`` (a tanh output trained by squared error on targets
at exactly +/-1 saturates and stops learning: measured, it then predicts no waypoint at all).
Adam under a one-cycle schedule, a shuffled train / validation / test split (80 / 10 / 10),
the training split grown eightfold by the symmetries of the cell that keep z up (swap x and
y, mirror x, mirror y: the geometry, the envelope model and the label are unchanged by them,
except for the index tie-break between exact mirror images), and early
stopping on the validation squared error, the paper's MSE. The report adds to the
paper's R and MSE what it lacks: the exact waypoint-cell hit rate, the first-choice
validity (the first decoded candidate realises as a verified trajectory), the planner's
path length against the search planner's, and the onnxruntime inference time.
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from service.core.decoding import decode
from service.core.envelope import build_envelope
from service.core.grid import DEFAULT_GRID, GOAL_VALUE, OBSTACLE_VALUE, START_VALUE, Grid
from service.core.pipeline import PlanProblem, plan, realise

from .dataset import scenarios
from .waypoint_sets import NAME as SETS_NAME
from .waypoint_sets import build_sets, label_classes

PAPER_STRUCTURES = ((200,), (150, 50), (150, 70))
PAPER_TABLE3 = {"200": (0.9405, 0.0038), "150-50": (0.94, 0.0034), "150-70": (0.96, 0.0025)}
OPSET = 17
MIN_IMPROVEMENT = 1e-3  # relative drop of validation MSE that resets early stopping [-]
LEARNING_RATE = 3e-3  # peak of the one-cycle schedule [-]
SETS_LEARNING_RATE = 3e-2  # the set network's peak (few, shared weights) [-]
BATCH = 512  # samples per step [-]
PREDICT_CHUNK = 4096  # samples per inference call: the set network's (n, 125, 125) tensors stay small [-]
PARITY_TOLERANCE = 1e-5  # largest |onnxruntime - torch| accepted on export [-]
CALIBRATION_BOUNDS = (0.5, 4.0)  # range searched for the set network's logit scale [-]


@dataclass
class Metrics:
    """One row of the report (test split)."""

    structure: str
    parameters: int
    epochs: int
    r: float
    mse: float
    hit_rate: float
    first_choice_validity: float
    mlp_success: float
    length_vs_search: float
    inference_us: float
    evaluated: int
    logit_scale: float = 1.0  # the set network's calibration (1 for the MLPs) [-]


def split(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Shuffled train / validation / test indices (80 / 10 / 10)."""
    perm = np.random.default_rng(seed).permutation(n)
    a, b = int(0.8 * n), int(0.9 * n)
    return perm[:a], perm[a:b], perm[b:]


def build_mlp(hidden: tuple[int, ...], n: int = DEFAULT_GRID.size):  # noqa: ANN201 - torch is optional
    """The paper's feedforward network: sigmoid hidden layers, then logits, then tanh(z / 2).

    The first layer has no weights: it reads each of the ``n`` grid values as its category
    (start, goal, obstacle; free is all zero), 3n inputs to the first hidden layer. The
    values 0.5, -0.5 and 1 are labels, not magnitudes, and a network fed them as numbers
    must first learn to tell them apart (measured: it then stays at the base rates).
    """
    import torch
    import torch.nn as nn

    class Categories(nn.Module):
        def forward(self, x: torch.Tensor) -> torch.Tensor:
            return torch.cat([(x == START_VALUE).float(), (x == GOAL_VALUE).float(),
                              (x == OBSTACLE_VALUE).float()], dim=1)

    class PlusMinusOne(nn.Module):
        def forward(self, z: torch.Tensor) -> torch.Tensor:
            return torch.tanh(0.5 * z)

    layers: list[nn.Module] = [Categories()]
    width = 3 * n
    for h in hidden:
        layers += [nn.Linear(width, h), nn.Sigmoid()]
        width = h
    layers += [nn.Linear(width, n), PlusMinusOne()]
    return nn.Sequential(*layers)


def symmetries(a: np.ndarray, shape: tuple[int, int, int] = DEFAULT_GRID.shape) -> np.ndarray:
    """The images of flat grids ``a`` (n, size) under the z-preserving symmetries of the box.

    Eight for a box as wide as it is deep (x and y swapped, mirrored), four (the mirrors) for another.
    """
    g = a.reshape(-1, *shape)
    out = []
    for swap in (False, True) if shape[0] == shape[1] else (False,):
        b = g.transpose(0, 2, 1, 3) if swap else g
        for fx in (False, True):
            for fy in (False, True):
                c = b[:, ::-1] if fx else b
                c = c[:, :, ::-1] if fy else c
                out.append(c.reshape(len(a), -1))
    return np.ascontiguousarray(np.concatenate(out))


def predict(model, x: np.ndarray, chunk: int = PREDICT_CHUNK) -> np.ndarray:  # noqa: ANN001
    """The outputs of ``model`` for inputs ``x`` (n, size), in chunks (the set network is wide)."""
    import torch

    with torch.no_grad():
        return np.concatenate([model(torch.from_numpy(x[k : k + chunk])).numpy() for k in range(0, len(x), chunk)])


def _optimise(model, name: str, n_train: int, batch_loss, x_va, y_va, seed, epochs, patience, lr, batch):  # noqa: ANN001, ANN201
    """Adam under a one-cycle schedule on ``batch_loss(indices)``, early stopping on validation MSE.

    Returns the number of epochs run; ``model`` is left with its best state.
    """
    import torch

    steps = epochs * ((n_train + batch - 1) // batch)
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=steps)
    gen = torch.Generator().manual_seed(seed)
    best, best_state, since, done = np.inf, None, 0, 0
    bar = tqdm(range(epochs), desc="train " + name, unit="epoch")
    for epoch in bar:
        model.train()
        order = torch.randperm(n_train, generator=gen)
        for k in range(0, n_train, batch):
            opt.zero_grad()
            loss = batch_loss(order[k : k + batch])
            loss.backward()
            opt.step()
            sched.step()
        model.eval()
        val = float(np.mean((predict(model, x_va) - y_va) ** 2))
        bar.set_postfix(val_mse=f"{val:.5f}")
        done = epoch + 1
        if val < best * (1 - MIN_IMPROVEMENT):
            best, since = val, 0
            best_state = {k: v.clone() for k, v in model.state_dict().items()}
        else:
            since += 1
            if since >= patience:
                break
    bar.close()
    if best_state is not None:
        model.load_state_dict(best_state)
    model.eval()
    return done


def fit(hidden, x_tr, y_tr, x_va, y_va, seed, epochs, patience, lr=LEARNING_RATE, batch=BATCH,  # noqa: ANN001, ANN201
        grid: Grid = DEFAULT_GRID):
    """Train one MLP structure for ``grid`` on the symmetry-grown split (binary cross-entropy on the logits).

    Returns the best model and its epochs.
    """
    import torch

    torch.manual_seed(seed)
    model = build_mlp(hidden, grid.size)
    logits = model[:-1]
    xt, yt = (torch.from_numpy(symmetries(x_tr, grid.shape)),
              torch.from_numpy((symmetries(y_tr, grid.shape) + 1) / 2))
    bce = torch.nn.BCEWithLogitsLoss()
    name = "-".join(map(str, hidden))
    done = _optimise(model, name, len(xt), lambda idx: bce(logits(xt[idx]), yt[idx]), x_va, y_va, seed, epochs,
                     patience, lr, batch)
    return model, done


def fit_sets(x_tr, classes_tr, x_va, y_va, seed, epochs, patience, lr=SETS_LEARNING_RATE, batch=BATCH):  # noqa: ANN001, ANN201
    """Train the waypoint-set network (cross-entropy on the label's class); returns it frozen, its epochs, its size.

    No symmetry growth: the network shares its weights across the symmetries already, and
    the label's tie-breaks are not symmetric.
    """
    import torch
    import torch.nn.functional as F

    torch.manual_seed(seed)
    model = build_sets()
    xt, ct = torch.from_numpy(x_tr), torch.from_numpy(classes_tr)
    # The clear probabilities of blocked legs underflow into denormals, which make an epoch
    # 2.5x slower. Flushing them is process-wide processor state: it is undone afterwards.
    torch.set_flush_denormal(True)
    try:
        done = _optimise(model, SETS_NAME, len(xt), lambda idx: F.cross_entropy(model.logits(xt[idx]), ct[idx]),
                         x_va, y_va, seed, epochs, patience, lr, batch)
        frozen = model.frozen()
        frozen.scale = calibrate(frozen, x_va, y_va)
    finally:
        torch.set_flush_denormal(False)
    return frozen, done, sum(p.numel() for p in model.parameters())


def calibrate(frozen, x_va: np.ndarray, y_va: np.ndarray) -> float:  # noqa: ANN001
    """The factor on the logits of a frozen set network that minimises the validation MSE of its outputs.

    Cross-entropy training leaves the softmax too soft or too sharp for the squared error
    the report (and the paper) judges by; one scalar, fitted on the validation split, never
    on the test split, corrects that. 1 is within the search, so it cannot make it worse.
    """
    from scipy.optimize import minimize_scalar

    def val_mse(scale: float) -> float:
        frozen.scale = scale
        return float(np.mean((predict(frozen, x_va) - y_va) ** 2))

    try:
        best = minimize_scalar(val_mse, bounds=CALIBRATION_BOUNDS, method="bounded", options={"xatol": 1e-2})
        return float(best.x) if best.fun < val_mse(1.0) else 1.0
    finally:
        frozen.scale = 1.0  # the search's last trial is not left behind


def export_onnx(model, path: Path, x_check: np.ndarray, fingerprint: str | None = None) -> float:  # noqa: ANN001
    """Write ``model`` as ONNX (dynamic batch) and return max |onnxruntime - torch| on ``x_check``.

    The file carries ``fingerprint``, the layout it was trained for (``service.layout``; default:
    the default layout's), in its metadata (``LAYOUT_KEY``): a model is refused for another layout.
    """
    import onnx
    import onnxruntime as ort
    import torch

    from service.layout import DEFAULT_LAYOUT
    from service.mlp import LAYOUT_KEY

    path.parent.mkdir(parents=True, exist_ok=True)
    dummy = torch.zeros(1, x_check.shape[1])
    with warnings.catch_warnings():
        # The TorchScript exporter is deprecated in favour of torch.export, which needs
        # onnxscript; for a plain MLP both give the same graph.
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(
            model, (dummy,), str(path), input_names=["grid"], output_names=["waypoints"],
            dynamic_axes={"grid": {0: "batch"}, "waypoints": {0: "batch"}}, opset_version=OPSET, dynamo=False,
        )
    graph = onnx.load(str(path))
    onnx.helper.set_model_props(graph, {LAYOUT_KEY: fingerprint or DEFAULT_LAYOUT.fingerprint})
    onnx.save(graph, str(path))
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    x_check = x_check.astype(np.float32)
    ours = np.concatenate([sess.run(None, {"grid": x_check[k : k + PREDICT_CHUNK]})[0]
                           for k in range(0, len(x_check), PREDICT_CHUNK)])
    ref = predict(model, x_check)
    diff = float(np.abs(ours - ref).max())
    if diff > PARITY_TOLERANCE:
        raise RuntimeError(f"ONNX parity check failed: max |onnxruntime - torch| = {diff:.2e} > {PARITY_TOLERANCE}")
    return diff


def onnx_latency_us(path: Path, x: np.ndarray, repeats: int = 300) -> float:
    """Median onnxruntime time [us] of one single-sample inference."""
    return float(np.median(onnx_latencies_us(path, x, repeats)))


def onnx_latencies_us(path: Path, x: np.ndarray, repeats: int = 300) -> np.ndarray:
    """Each of ``repeats`` single-sample onnxruntime inferences of ``path`` on one thread, warm [us]."""
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    sess = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
    one = x[:1].astype(np.float32)
    for _ in range(20):
        sess.run(None, {"grid": one})
    t = []
    for k in range(repeats):
        row = x[k % len(x) : k % len(x) + 1].astype(np.float32)
        t0 = time.perf_counter()
        sess.run(None, {"grid": row})
        t.append(time.perf_counter() - t0)
    return np.asarray(t) * 1e6


def planner_metrics(pred: np.ndarray, scen: list[dict], search_len: list[float | None],
                    grid: Grid = DEFAULT_GRID) -> tuple[float, float, float]:
    """First-choice validity, mlp success and mean path length / search's, over the scenarios (in ``grid``)."""
    first_ok = success = 0
    ratios = []
    for s, scores, slen in zip(scen, pred, search_len, strict=True):
        problem = PlanProblem(np.array(s["start"]), np.array(s["goal"]), build_envelope(s["human"]), grid=grid)
        cands = decode(scores, problem.goal, grid)
        for rank, cand in enumerate(cands):
            r = realise(problem, cand)
            if r is not None:
                first_ok += rank == 0
                success += 1
                if slen:
                    ratios.append(r.path_length / slen)
                break
    n = max(len(scen), 1)
    return first_ok / n, success / n, float(np.mean(ratios)) if ratios else float("nan")


def search_lengths(scen: list[dict], grid: Grid = DEFAULT_GRID) -> list[float | None]:
    """Path length [m] of the search planner (auto without a model) for each scenario (in ``grid``)."""
    out: list[float | None] = []
    for s in tqdm(scen, desc="search reference", unit="plan"):
        r = plan(PlanProblem(np.array(s["start"]), np.array(s["goal"]), build_envelope(s["human"]), grid=grid))
        out.append(r.path_length if r.ok else None)
    return out


def regression_metrics(pred: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """R (Pearson, all outputs), MSE, and the share of samples whose waypoint-cell set is exact."""
    r = float(np.corrcoef(pred.ravel(), y.ravel())[0, 1])
    mse = float(np.mean((pred - y) ** 2))
    hit = float(np.mean(np.all((pred > 0) == (y > 0), axis=1)))
    return r, mse, hit


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``spader train``."""
    p.add_argument("--data", type=Path, default=Path("out/dataset.npz"))
    p.add_argument("--out", type=Path, default=Path("out/train"), help="report and exported models")
    p.add_argument("--hidden", action="append", default=[], help="extra structure, e.g. 150,70 (repeatable)")
    p.add_argument("--only", action="store_true", help="only the --hidden (and --sets) structures")
    p.add_argument("--sets", action="store_true", help="also train the waypoint-set network (models/waypoint_sets.py)")
    p.add_argument("--epochs", type=int, default=150)
    p.add_argument("--patience", type=int, default=15)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--eval-limit", type=int, default=1000, help="test samples planned for the validity metrics")
    p.add_argument("--ship", type=Path, default=None, help="copy the chosen model to this .onnx path")
    p.add_argument("--cell", type=Path, help="the layout the data set was labelled for (spader label; default: the "
                   "shipped cell): its grid, and its fingerprint in the exported models")


def run(args: argparse.Namespace) -> int:
    """``spader train``: train, report, export the chosen structure."""
    try:
        import torch
    except ImportError as exc:  # pragma: no cover - depends on the extra
        raise SystemExit("spader train needs the train extra: pip install -e '.[train]'") from exc
    from service.layout import DEFAULT_LAYOUT, LayoutError
    from service.layout import load as load_layout

    try:
        layout = load_layout(args.cell) if args.cell else DEFAULT_LAYOUT
    except LayoutError as exc:
        raise SystemExit(f"spader train: --cell {exc}") from None
    grid = layout.grid
    if args.sets and layout.fingerprint != DEFAULT_LAYOUT.fingerprint:
        raise SystemExit("spader train: --sets: the waypoint-set network is built for the shipped 5x5x5 cell only, "
                         "so far; train the MLP structures for this layout")
    torch.set_num_threads(max(1, torch.get_num_threads()))
    data = dict(np.load(args.data))
    x, y = data["inputs"].astype(np.float32), data["targets"].astype(np.float32)
    if x.shape[1] != grid.size:
        raise SystemExit(f"spader train: {args.data} has {x.shape[1]} inputs a sample, the layout's grid "
                         f"{grid.size} cells: label it for that layout (spader label)")
    tr, va, te = split(len(x), args.seed)
    scen_all = scenarios(data)
    scen = [scen_all[k] for k in te[: args.eval_limit]]
    slen = search_lengths(scen, grid)
    structures = [] if args.only else list(PAPER_STRUCTURES)
    structures += [tuple(int(v) for v in h.split(",")) for h in args.hidden]
    rows: list[Metrics] = []
    models = {}
    trained = [("-".join(map(str, h)), h) for h in structures] + ([(SETS_NAME, None)] if args.sets else [])
    for name, hidden in trained:
        if hidden is None:
            classes = label_classes(data["cells"], data["n_waypoints"])
            model, epochs, size = fit_sets(x[tr], classes[tr], x[va], y[va], args.seed, args.epochs, args.patience)
        else:
            model, epochs = fit(hidden, x[tr], y[tr], x[va], y[va], args.seed, args.epochs, args.patience, grid=grid)
            size = sum(p.numel() for p in model.parameters())
        pred = predict(model, x[te])
        r, mse, hit = regression_metrics(pred, y[te])
        first, success, ratio = planner_metrics(pred[: len(scen)], scen, slen, grid)
        path = args.out / f"mlp-{name}.onnx"
        parity = export_onnx(model, path, x[te], layout.fingerprint)
        torch.save(model.state_dict(), path.with_suffix(".pt"))  # the trained tables (the scale is in the report)
        rows.append(Metrics(name, size, epochs, r, mse, hit, first, success, ratio, onnx_latency_us(path, x[te]),
                            len(scen), float(getattr(model, "scale", 1.0))))
        models[name] = (path, parity)
    chosen = min(rows, key=lambda m: (m.mse, -m.first_choice_validity))
    report = {
        "data": str(args.data),
        "samples": {"train": len(tr), "validation": len(va), "test": len(te)},
        "seed": args.seed,
        "layout_fingerprint": layout.fingerprint,
        "grid": {"shape": list(grid.shape), "pitch_m": grid.pitch, "blocked": len(grid.blocked)},
        "chosen": chosen.structure,
        "onnx_parity_max_abs": models[chosen.structure][1],
        "opset": OPSET,
        "rows": [asdict(m) for m in rows],
        "paper_table3": PAPER_TABLE3,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "report.json").write_text(json.dumps(report, indent=2) + "\n")
    table = format_table(rows)
    (args.out / "report.md").write_text(table + "\n")
    if args.ship:
        args.ship.parent.mkdir(parents=True, exist_ok=True)
        args.ship.write_bytes(models[chosen.structure][0].read_bytes())
        args.ship.with_name("train_report.json").write_text(json.dumps(report, indent=2) + "\n")
    print(table)  # noqa: T201 - the command's output
    print(f"chosen: {chosen.structure}; logit scale {chosen.logit_scale:.3f}; seed {args.seed}; "  # noqa: T201
          f"report in {args.out}")
    return 0


def format_table(rows: list[Metrics]) -> str:
    """The Table-3-style report, the paper's figures beside ours."""
    head = ("| structure | params | epochs | R | MSE | paper R | paper MSE | cell hit | first-choice valid | "
            "mlp success | length / search | onnx [us] |")
    lines = [head, "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for m in rows:
        paper = PAPER_TABLE3.get(m.structure)
        pr, pm = (f"{paper[0]:.4f}", f"{paper[1]:.4f}") if paper else ("", "")  # blank: not in the paper
        lines.append(
            f"| {m.structure} | {m.parameters} | {m.epochs} | {m.r:.4f} | {m.mse:.4f} | {pr} | {pm} | "
            f"{m.hit_rate:.1%} | {m.first_choice_validity:.1%} | {m.mlp_success:.1%} | {m.length_vs_search:.3f} | "
            f"{m.inference_us:.0f} |"
        )
    return "\n".join(lines)
