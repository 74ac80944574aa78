"""What a waiting arm would gain by pulling its links back: the collaborative runs' standstills, posture by posture.

Issue 9 asks that an arm that waits pull its links back from the operator where that is free,
and that the separation this buys be measured at the same tool pose. This measures it on the
records of ``bench.collab``'s runs, before any such motion is built: at every standstill of a
move (10 times a second), the operator's monitored envelope at that instant (the keypoints
played, with the hand spheres; no sensing noise), the separation of the arm's moving links as
it stood, and the best of the elbow postures at the same flange point
(``service.core.arm.standing_posture``). Pulling back is free only where the monitor lets a
standing arm move at all: the monitored separation at least S_p(0) plus the resume margin.

Counted: the standstill time, which link was nearest, the gain (best - as it stood) over all of
it and where pulling back was free, and the time that the gain would have freed the arm to move.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from service.core.arm import standing_posture
from service.core.envelope import build_envelope
from service.core.separation import arm_separation
from service.settings import Settings
from simulator.operator import load as load_operator
from simulator.record import in_motion
from simulator.record import load as record_rows

RATE = 10.0  # standstill scans examined per second [1/s]


def measure_run(run_dir: Path, report: dict, settings: Settings | None = None) -> dict:
    """The standstills of one collaborative run (``run_dir``: its ``plc.jsonl`` and ``operator.jsonl``)."""
    s = settings or Settings()
    rows = record_rows(run_dir / "plc.jsonl")
    operator_file = run_dir / "operator.jsonl"
    if not rows or not operator_file.exists():
        return {"samples": []}
    operator = load_operator(operator_file)
    wall = np.array([r["t"] for r in rows])
    active = np.zeros(len(rows), bool)
    for m in report["moves"]:
        active |= (wall >= m["sent"]) & (wall <= m["ended"])
    samples, last = [], -np.inf
    for i in np.flatnonzero(active & ~in_motion(rows)):
        if wall[i] - last < 1.0 / RATE:
            continue
        last = wall[i]
        keypoints = operator.human_at(float(wall[i] - report["t0"]))
        if keypoints is None:
            continue
        envelope = build_envelope(keypoints, None, s.hand_radius)
        q = np.asarray(rows[i]["joints"], float)
        now = arm_separation(q, envelope)
        _, best = standing_posture(q, envelope)
        free = rows[i]["separation"] >= rows[i]["s_p"] + s.ssm_resume_margin
        freed = not free and rows[i]["separation"] + (best - now.distance) >= rows[i]["s_p"] + s.ssm_resume_margin
        samples.append([now.distance, best - now.distance, now.link, float(free), float(freed)])
    return {"samples": samples}


def summary(runs: list[dict]) -> dict | None:
    """Over the runs of a policy: standstill seconds examined, nearest links, gains [m], seconds free and freed."""
    rows = [s for r in runs for s in r.get("samples", [])]
    if not rows:
        return None
    a = np.array(rows, float)
    gain, free, freed = a[:, 1], a[:, 3] > 0, a[:, 4] > 0
    links = np.bincount(a[:, 2].astype(int), minlength=8)[1:]
    return {
        "standstill_s": len(a) / RATE,
        "nearest_link_share": {f"link {k + 1}": float(n / len(a)) for k, n in enumerate(links) if n},
        "gain_p50_m": float(np.median(gain)), "gain_p90_m": float(np.percentile(gain, 90)),
        "over_1cm_share": float(np.mean(gain > 0.01)),
        "free_s": float(free.sum() / RATE),
        "gain_free_p50_m": float(np.median(gain[free])) if free.any() else 0.0,
        "gain_free_p90_m": float(np.percentile(gain[free], 90)) if free.any() else 0.0,
        "freed_s": float(freed.sum() / RATE),
    }


def lines(by_policy: dict[str, dict | None]) -> list[str]:
    """The subsection of the collaborative benchmark."""
    out = [
        "What pulling its links back would buy a waiting arm (`bench/waiting.py`): at every standstill of a move "
        "in these runs (10 a second), the best elbow posture at the same flange point (`standing_posture`) "
        "against the arm as it stood, the monitored envelope from the keypoints played. Pulling back is free "
        "only where the monitor lets a standing arm move: separation at least S_p(0) + the resume margin. "
        "SPADER plans the posture of every move (`choose_posture`) and holds it at the goal; the direct-path "
        "policy plans none (the PLC keeps the joints it has).",
        "",
        "| policy | standstill examined [s] | nearest link | gain p50 / p90 [m] | gain over 1 cm | "
        "free to move [s] | gain there p50 / p90 [m] | would have freed [s] |",
        "|---|---:|---|---:|---:|---:|---:|---:|",
    ]
    for name, s in by_policy.items():
        if s is None:
            continue
        near = ", ".join(f"{k} {v:.0%}" for k, v in sorted(s["nearest_link_share"].items(), key=lambda kv: -kv[1])[:3])
        out.append(f"| {name} | {s['standstill_s']:.1f} | {near} | {s['gain_p50_m']:.3f} / {s['gain_p90_m']:.3f} | "
                   f"{s['over_1cm_share']:.0%} | {s['free_s']:.1f} | {s['gain_free_p50_m']:.3f} / "
                   f"{s['gain_free_p90_m']:.3f} | {s['freed_s']:.1f} |")
    return out
