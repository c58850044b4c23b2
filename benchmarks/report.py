"""Report of a benchmark sweep: Table I layout beside the paper's numbers, then the extended figures.

Works from the records alone (``results.json``), so a report can be re-made
without re-running anything (docs/contract.md §9).
"""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np

__all__ = ["PAPER", "table_i", "summary", "findings", "mean_ci", "report"]

#: Table I of the paper: collisions per 2-minute run, runs 1-5, for t_F = 1, 3, 5 s.
PAPER = {
    "TVDW": {1.0: [5, 12, 5, 12, 12], 3.0: [6, 4, 7, 2, 2], 5.0: [3, 4, 3, 4, 4]},
    "NLVO": {1.0: [10, 8, 12, 3, 7], 3.0: [2, 2, 2, 3, 2], 5.0: [0, 0, 0, 2, 2]},
    "ICS-AVOID": {1.0: [7, 0, 1, 1, 1], 3.0: [0, 0, 0, 0, 0], 5.0: [0, 0, 0, 0, 0]},
}


def _tf(x) -> float:
    return math.inf if x == "inf" else float(x)


def _tf_text(t: float) -> str:
    return "inf" if math.isinf(t) else f"{t:g}"


def mean_ci(values: list[float]) -> tuple[float, float]:
    """Mean and the half-width of its 95% confidence interval (Student t; 0 for one value)."""
    a = np.asarray(values, float)
    if len(a) < 2:
        return float(a.mean()) if len(a) else math.nan, 0.0
    from scipy.stats import t
    return float(a.mean()), float(t.ppf(0.975, len(a) - 1) * a.std(ddof=1) / math.sqrt(len(a)))


def _group(records):
    g = defaultdict(list)
    for r in records:
        g[(r["scheme"], _tf(r["t_f"]))].append(r)
    for v in g.values():
        v.sort(key=lambda r: r["seed"])
    return g


def table_i(records: list[dict]) -> str:
    """Collisions per run, each run and the average, per scheme and t_F; the paper's value in brackets."""
    g = _group(records)
    schemes = list(dict.fromkeys(r["scheme"] for r in records))
    tfs = sorted({_tf(r["t_f"]) for r in records})
    head = "| Scheme | Run | " + " | ".join(f"TF={_tf_text(t)} s" for t in tfs) + " |"
    lines = [head, "|" + "---|" * (2 + len(tfs))]
    for sc in schemes:
        n = max(len(g[(sc, t)]) for t in tfs)
        for i in range(n):
            cells = []
            for t in tfs:
                runs = g[(sc, t)]
                ours = str(runs[i]["collisions"]) if i < len(runs) else "-"
                paper = PAPER.get(sc, {}).get(t)
                cells.append(ours + (f" ({paper[i]})" if paper and i < len(paper) else ""))
            lines.append(f"| {sc if i == 0 else ''} | {i + 1} | " + " | ".join(cells) + " |")
        cells = []
        for t in tfs:
            m, h = mean_ci([r["collisions"] for r in g[(sc, t)]])
            paper = PAPER.get(sc, {}).get(t)
            txt = f"**{m:.1f}**" + (f" ± {h:.1f}" if len(g[(sc, t)]) >= 2 else "")
            cells.append(txt + (f" ({np.mean(paper):.1f})" if paper else ""))
        lines.append(f"| | Average | " + " | ".join(cells) + " |")
    lines.append("")
    lines.append("Our collisions per run; the paper's Table I value in brackets; averages with the "
                 "half-width of a 95% confidence interval (Student t over runs).")
    return "\n".join(lines)


def summary(records: list[dict]) -> str:
    g = _group(records)
    lines = ["| Scheme | TF (s) | runs | collisions | goals reached | distance (m) | no admissible control (steps) "
             "| decision ms median | decision ms p99 |", "|" + "---|" * 9]
    for (sc, t), runs in g.items():
        def mc(key, fmt="{:.1f}"):
            m, h = mean_ci([r[key] for r in runs])
            return fmt.format(m) + (f" ± {fmt.format(h)}" if len(runs) >= 2 else "")
        lines.append(f"| {sc} | {_tf_text(t)} | {len(runs)} | {mc('collisions')} | {mc('goals_reached')} | "
                     f"{mc('distance', '{:.0f}')} | {mc('no_admissible_steps')} | "
                     f"{np.median([r['decision_ms_median'] for r in runs]):.2f} | "
                     f"{max(r['decision_ms_p99'] for r in runs):.2f} |")
    lines.append("")
    lines.append("Means over runs (± 95% CI); decision time: median of the runs' medians, and the largest p99.")
    return "\n".join(lines)


def findings(records: list[dict]) -> str:
    """Do the paper's findings hold: ICS-AVOID best at every t_F, zero at t_F = 3 and 5 s, TVDW worst?"""
    g = _group(records)
    tfs = sorted({_tf(r["t_f"]) for r in records})
    schemes = sorted({r["scheme"] for r in records})
    mean = {k: float(np.mean([r["collisions"] for r in v])) for k, v in g.items()}
    out = []
    if "ICS-AVOID" in schemes and len(schemes) > 1:
        best = all(mean[("ICS-AVOID", t)] <= min(mean[(s, t)] for s in schemes) for t in tfs)
        out.append(f"- ICS-AVOID has the fewest collisions at every t_F: {'yes' if best else 'no'}")
        for t in (3.0, 5.0):
            if ("ICS-AVOID", t) in mean:
                out.append(f"- ICS-AVOID collisions at t_F = {t:g} s: {mean[('ICS-AVOID', t)]:.1f} per run (paper: 0)")
    if "TVDW" in schemes and len(schemes) > 1:
        worst = all(mean[("TVDW", t)] >= max(mean[(s, t)] for s in schemes) for t in tfs)
        out.append(f"- TVDW has the most collisions at every t_F: {'yes' if worst else 'no'}")
    return "\n".join(out)


def report(records: list[dict], config: dict) -> str:
    cfg = ", ".join(f"{k}={v}" for k, v in config.items())
    return "\n\n".join([
        "## Table I: collisions per run", table_i(records),
        "## Findings", findings(records),
        "## Beyond Table I", summary(records),
        "## Settings", cfg,
    ]) + "\n"
