"""Report of a benchmark sweep: Table I layout beside the paper's numbers, then the extended figures
(docs/contract.md §9); for the recorded crowds, a table per scene (:func:`crowd_report`, docs/contract.md §15).

Works from the records alone (``results.json``), so a report can be re-made
without re-running anything.
"""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np

__all__ = ["PAPER", "table_i", "collisions_apart", "summary", "findings", "mean_ci", "interval", "fmt_interval",
           "paired", "INTERVAL_RULE", "PAPER_SETTINGS", "is_paper_setting", "sweep_table", "report", "crowd_report", "crowd_table",
           "data_attribution", "GROWTH_WHY"]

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


#: how the report's intervals are made (said under every table that shows them)
INTERVAL_RULE = ("95% intervals for the mean over runs: for counts (collisions, goals, steps) the union of the Student "
                 "t interval and the exact Poisson (Garwood) interval (from the lower of their lower ends to the higher "
                 "of their upper ends), truncated at 0 - the first allows for runs "
                 "that differ more than a Poisson count would, the second keeps an honest width when every run "
                 "gives the same count (0 collisions in 5 runs: [0, 0.7], not [0, 0]); Student t truncated at 0 "
                 "for distances; no interval from one run")


def interval(values, count: bool = True) -> tuple[float, float | None, float | None]:
    """The mean of ``values`` (non-negative) and a 95% interval for it, never below zero: with
    ``count`` (whole numbers: collisions, goals, steps), the union of the Student t interval and
    the exact Poisson (Garwood) interval for the mean of n counts, ``[chi2(0.025; 2k) / 2n,
    chi2(0.975; 2k + 2) / 2n]`` for the total k; otherwise the Student t interval; truncated at 0.
    One value (or none) gives no interval: ``(mean, None, None)``."""
    a = np.asarray(values, float)
    n = len(a)
    if n == 0:
        return math.nan, None, None
    m = float(a.mean())
    if n < 2:
        return m, None, None
    from scipy.stats import chi2, t
    h = float(t.ppf(0.975, n - 1) * a.std(ddof=1) / math.sqrt(n))
    lo, hi = m - h, m + h
    if count and np.all(a == np.round(a)):
        k = float(a.sum())
        lo = min(lo, float(chi2.ppf(0.025, 2 * k)) / (2 * n) if k > 0 else 0.0)
        hi = max(hi, float(chi2.ppf(0.975, 2 * k + 2)) / (2 * n))
    return m, max(lo, 0.0), max(hi, 0.0)


def fmt_interval(values, fmt: str = "{:.1f}", count: bool = True, bold: bool = False) -> str:
    """``"mean [lo, hi]"`` (:func:`interval`), or the mean alone for one run."""
    m, lo, hi = interval(values, count)
    text = fmt.format(m)
    text = f"**{text}**" if bold else text
    return text if lo is None else f"{text} [{fmt.format(lo)}, {fmt.format(hi)}]"


def paired(a: list[dict], b: list[dict], key: str = "collisions") -> tuple[int, float, float | None, float | None, bool]:
    """``b`` against ``a``, run by run on the seeds both have (the same world for both schemes): the
    number of pairs, the mean difference b - a, its 95% interval (Student t on the differences) and
    whether it excludes 0 (the two are *separated*). One pair separates nothing and has no interval.
    When every difference is the same (no spread to estimate), there is no interval either, and they
    are separated when that difference is not 0 and there are at least two pairs - the limit of the
    t interval as the spread goes to zero, so that more agreement never weakens the verdict."""
    sa = {r["seed"]: r[key] for r in a}
    d = np.array([r[key] - sa[r["seed"]] for r in b if r["seed"] in sa], float)
    n = len(d)
    if n == 0:
        return 0, math.nan, None, None, False
    m = float(d.mean())
    if n < 2:
        return n, m, None, None, False
    if float(d.std(ddof=1)) == 0.0:
        return n, m, None, None, m != 0.0
    from scipy.stats import t
    h = float(t.ppf(0.975, n - 1) * d.std(ddof=1) / math.sqrt(n))
    return n, m, m - h, m + h, (m - h > 0.0) or (m + h < 0.0)


def _group(records):
    g = defaultdict(list)
    for r in records:
        g[(r["scheme"], _tf(r["t_f"]))].append(r)
    for v in g.values():
        v.sort(key=lambda r: r["seed"])
    return g


#: beyond this many seeds Table I gives the averages only (each run is in results.csv)
MAX_ROWS = 10


def table_i(records: list[dict], paper_numbers: bool = True) -> str:
    """Collisions per run, each run (labelled by its seed, as in results.json) and the average with its
    interval (:func:`interval`), per scheme and t_F; with ``paper_numbers`` (the paper's settings) the
    paper's value in brackets, its run i beside our i-th seed."""
    PAPER_ = PAPER if paper_numbers else {}
    g = _group(records)
    schemes = list(dict.fromkeys(r["scheme"] for r in records))
    tfs = sorted({_tf(r["t_f"]) for r in records})
    head = "| Scheme | Seed | " + " | ".join(f"TF={_tf_text(t)} s" for t in tfs) + " |"
    lines = [head, "|" + "---|" * (2 + len(tfs))]
    for sc in schemes:
        seeds = sorted({r["seed"] for t in tfs for r in g.get((sc, t), [])})
        shown = seeds if len(seeds) <= MAX_ROWS else []
        for i, seed in enumerate(shown):
            cells = []
            for t in tfs:
                run = next((r for r in g.get((sc, t), []) if r["seed"] == seed), None)
                ours = str(run["collisions"]) if run is not None else "-"
                paper = PAPER_.get(sc, {}).get(t)
                cells.append(ours + (f" ({paper[i]})" if paper and i < len(paper) else ""))
            lines.append(f"| {sc if i == 0 else ''} | {seed} | " + " | ".join(cells) + " |")
        cells = []
        for t in tfs:
            runs = g.get((sc, t), [])
            paper = PAPER_.get(sc, {}).get(t)
            txt = fmt_interval([r["collisions"] for r in runs], bold=True) if runs else "-"
            cells.append(txt + (f" ({np.mean(paper):.1f})" if paper else ""))
        label = "Average" if shown else f"Average of {len(seeds)} seeds"
        lines.append(f"| {sc if not shown else ''} | {label} | " + " | ".join(cells) + " |")
    lines.append("")
    lines.append(("Our collisions per run, rows labelled by seed; the paper's Table I value in brackets (its run i "
                  "beside our i-th seed: the paper's worlds are not ours, only the setting is); averages"
                  if paper_numbers else
                  "Our collisions per run, rows labelled by seed (no paper values: the settings are not the paper's); "
                  "averages") + f" with {INTERVAL_RULE}."
                 + (f" More than {MAX_ROWS} seeds: the averages only (every run is in results.csv)."
                    if any(len({r['seed'] for r in v}) > MAX_ROWS for v in g.values()) else ""))
    return "\n".join(lines)


def _events(runs: list[dict]) -> str:
    """The schemes' own failure counts per run (means): fallback / relaxed / clipped / failed steps."""
    kinds = sorted({k for r in runs for k in (r.get("scheme_events") or {})})
    if not kinds:
        return "-"
    return ", ".join(f"{k} {np.mean([(r.get('scheme_events') or {}).get(k, 0) for r in runs]):.1f}" for k in kinds)


def summary(records: list[dict]) -> str:
    g = _group(records)
    lines = ["| Scheme | TF (s) | runs | collisions | goals reached | distance (m) | no admissible control (steps) "
             "| the scheme's own failures (steps per run) | decision ms median | decision ms p99 |", "|" + "---|" * 10]
    for (sc, t), runs in g.items():
        def mc(key, fmt="{:.1f}", count=True):
            return fmt_interval([r[key] for r in runs], fmt, count)
        lines.append(f"| {sc} | {_tf_text(t)} | {len(runs)} | {mc('collisions')} | {mc('goals_reached')} | "
                     f"{mc('distance', '{:.0f}', False)} | {mc('no_admissible_steps')} | {_events(runs)} | "
                     f"{np.median([r['decision_ms_median'] for r in runs]):.2f} | "
                     f"{max(r['decision_ms_p99'] for r in runs):.2f} |")
    lines.append("")
    lines.append(f"Means over runs with {INTERVAL_RULE}. Decision time: median of the runs' medians, and the largest "
                 "p99. The schemes' own failures: steps in which a scheme fell back (nothing passed its test), relaxed "
                 "its program, had its control clipped to the robot's bounds, or its solver failed (docs/choices.md "
                 "\"Peers\").")
    return "\n".join(lines)


def _versus(g: dict, best: str, other: str, t: float) -> str:
    n, m, lo, hi, sep = paired(g[(best, t)], g[(other, t)])
    mean = float(np.mean([r["collisions"] for r in g[(other, t)]]))
    if n == 0:
        return f"{other} {mean:.1f} (no seed in common)"
    if lo is not None:
        diff = f"{m:+.1f} [{lo:+.1f}, {hi:+.1f}]"
    elif n >= 2:
        diff = f"{m:+.1f} on each of the {n} seeds"
    else:
        diff = f"{m:+.1f}"
    if m == 0.0 and lo is None and n >= 2:
        verdict = "the same"
    elif sep:
        verdict = ("more" if m > 0 else "fewer") + ", separated"
    else:
        verdict = f"not separated with {n} run{'s' if n != 1 else ''}"
    return f"{other} {mean:.1f} ({diff}: {verdict})"


def findings(records: list[dict], paper_numbers: bool = True) -> str:
    """What the runs show, with the care their number allows: at each t_F the scheme(s) with the
    fewest collisions (ties said as ties), every other scheme against it paired by seed (the same
    world for both) with the interval of the difference and whether it is separated from zero
    (:func:`paired`); then the paper's claims (ICS-AVOID fewest at every t_F, zero at t_F = 3 and
    5 s, TVDW most), each qualified where the runs do not separate it."""
    g = _group(records)
    tfs = sorted({_tf(r["t_f"]) for r in records})
    schemes = list(dict.fromkeys(r["scheme"] for r in records))
    mean = {k: float(np.mean([r["collisions"] for r in v])) for k, v in g.items()}
    out = []
    open_at: dict[str, list[float]] = defaultdict(list)    # scheme -> t_F where another is not separated from it
    fewest: dict[float, list[str]] = {}
    for t in tfs:
        here = [s for s in schemes if (s, t) in g]
        if len(here) < 2:
            continue
        low = min(mean[(s, t)] for s in here)
        best = [s for s in here if mean[(s, t)] == low]
        fewest[t] = best
        lead = best[0]
        others = [s for s in sorted(here, key=lambda s: mean[(s, t)]) if s != lead]
        parts = [_versus(g, lead, o, t) for o in others]
        who = (f"{' and '.join(best)} tied at {low:.1f}" if len(best) > 1 else f"{lead} {low:.1f}") + " per run"
        out.append(f"- t_F = {_tf_text(t)} s: fewest collisions: {who}; against {lead}, paired by seed: "
                   + "; ".join(parts))
        for s in here:
            if any(not paired(g[(s, t)], g[(o, t)])[4] for o in here if o != s):
                open_at[s].append(t)
    if "ICS-AVOID" in schemes and len(schemes) > 1 and fewest:
        ics_best = all("ICS-AVOID" in b for b in fewest.values())
        q = open_at.get("ICS-AVOID", [])
        behind = [f"at t_F = {_tf_text(t)} s {b[0]} has fewer, " + (
            "separated" if paired(g[(b[0], t)], g[("ICS-AVOID", t)])[4] else
            f"not separated with {len(g[('ICS-AVOID', t)])} runs") for t, b in fewest.items() if "ICS-AVOID" not in b]
        out.append(f"- ICS-AVOID has the fewest collisions at every t_F: {'yes' if ics_best else 'no'}"
                   + (f" (tied with or not separated from another scheme at t_F = {', '.join(_tf_text(t) for t in q)} s)"
                      if ics_best and q else "") + (f" ({'; '.join(behind)})" if behind else ""))
        for t in (3.0, 5.0):
            if ("ICS-AVOID", t) in mean:
                m = fmt_interval([r["collisions"] for r in g[("ICS-AVOID", t)]])
                out.append(f"- ICS-AVOID collisions at t_F = {t:g} s: {m} per run" + (" (paper: 0)" if paper_numbers else ""))
    if "TVDW" in schemes and len(schemes) > 1 and fewest:
        worst = all(mean[("TVDW", t)] >= max(mean[(s, t)] for s in schemes if (s, t) in mean) for t in fewest)
        q = open_at.get("TVDW", [])
        out.append(f"- TVDW has the most collisions at every t_F: {'yes' if worst else 'no'}"
                   + (f" (not separated from another scheme at t_F = {', '.join(_tf_text(t) for t in q)} s)"
                      if worst and q else ""))
    out += _same_runs(g, tfs)
    if not fewest:
        return "\n".join(out) or "- one scheme per t_F: nothing to compare"
    out.append("")
    out.append("Paired by seed: the difference to the scheme with the fewest, world by world. Separated: the 95% interval "
               "of the mean difference (Student t) excludes 0, or every seed gives the same non-zero difference; not "
               "separated: these runs cannot tell the two apart - more seeds (--runs) may. Each comparison is a 95% "
               "statement of its own (no correction for making several).")
    return "\n".join(out)


#: why a scheme's runs can be the same at several t_F (the models agree as far as it looks)
LOOKS = {"TVDW": "its look-ahead ends when its brake stops, within t_F = 3 s here",
         "ORCA": "it uses the obstacles' current velocities only", "CBF-QP": "it uses the current velocities only",
         "DWA": "it treats the obstacles as static where they are now", "MPC": "its horizon is 1 s"}


def _same_runs(g: dict, tfs: list) -> list[str]:
    """A line for each scheme whose runs (every field but timings, seed by seed) are identical at
    several t_F: its decisions never looked past where those world models differ."""
    out = []
    for sc in dict.fromkeys(k[0] for k in g):
        def sig(t):
            return [tuple((k, str(v)) for k, v in sorted(r.items()) if not k.startswith("decision_ms") and k != "t_f")
                    for r in g.get((sc, t), [])]
        same = [t for t in tfs if (sc, t) in g and len(tfs) > 1]
        groups: dict = {}
        for t in same:
            groups.setdefault(tuple(sig(t)), []).append(t)
        for ts in groups.values():
            if len(ts) > 1:
                why = LOOKS.get(sc, "the world models agree as far as it looks")
                out.append(f"- {sc}: the same runs at t_F = {', '.join(_tf_text(t) for t in ts)} s ({why}: "
                           "those models differ only beyond it)")
    return out


def collisions_apart(records: list[dict]) -> str:
    """Collisions per run with moving obstacles and with walls (the workspace's and the map's
    polygons) apart, per scheme and t_F: means with 95% intervals."""
    g = _group(records)
    lines = ["| Scheme | TF (s) | runs | with moving obstacles | with walls | total |", "|" + "---|" * 6]
    for (sc, t), runs in g.items():
        def mc(key):
            return fmt_interval([r[key] for r in runs])
        lines.append(f"| {sc} | {_tf_text(t)} | {len(runs)} | {mc('obstacle_collisions')} | {mc('wall_collisions')} | "
                     f"{mc('collisions')} |")
    lines.append("")
    lines.append(f"Means over runs with {INTERVAL_RULE}. A wall is any static geometry: the map's polygons and "
                 "the workspace's edges.")
    return "\n".join(lines)


#: what the indoor report says about its setting (docs/contract.md §14)
INDOOR_WHAT = ("The robot (radius 0.3 m, a_max 2 m/s^2, v_max 1.5 m/s; robot_model below) drives along routes between "
               "random goals of an office floor (benchmarks/data/indoor/office.yaml, a ROS map read with "
               "safety.load_ros_map: its occupied cells merged into rectangles) among people walking between its "
               "rooms on closed routes at constant speeds; the schemes know the map exactly and the people's "
               "motion up to t_F, then straight on. No paper values: the paper has no such scenario.")


#: the paper's setting (§IV): its numbers are shown only for runs made with exactly these values
PAPER_SETTINGS = {"size": 100.0, "obstacles": 23, "control_points": 10, "speed_min": 1.0, "speed_max": 10.0,
                  "obstacle_radius": 1.0, "robot_radius": 0.5, "a_max": 3.0, "v_max": 5.0, "dt": 0.1,
                  "duration": 120.0, "robot_model": "point"}
#: the grid's axes (``--robot``, ``--obstacles``, ``--speed``): a record's cell - the parameters every record of
#: the paper and indoor scenarios carries (:data:`benchmarks.runner.AXIS_FIELDS`)
CELL = ("robot_model", "obstacles", "speed_min", "speed_max")


def is_paper_setting(config: dict) -> bool:
    """Whether ``config`` (a run's settings) is the paper's: its scenario and every value of
    :data:`PAPER_SETTINGS`."""
    return config.get("scenario", "paper") == "paper" and all(config.get(k) == v for k, v in PAPER_SETTINGS.items())


def _cell(r: dict, config: dict) -> tuple:
    """A record's cell; records made before the axes were recorded take the sweep's values (or the
    defaults, for a robot model older configurations did not name)."""
    return tuple(r.get(k, config.get(k, PAPER_SETTINGS[k])) for k in CELL)


def _cell_text(cell: tuple) -> str:
    robot, n, lo, hi = cell
    return f"robot {robot}, {n} obstacles, speeds {lo:g}-{hi:g} m/s"


def sweep_table(records: list[dict], config: dict) -> str:
    """Collisions per run (mean and interval) for every scheme and t_F (rows) in every cell of the grid's
    axes (columns)."""
    cells = list(dict.fromkeys(_cell(r, config) for r in records))
    g: dict = defaultdict(list)
    for r in records:
        g[(r["scheme"], _tf(r["t_f"]), _cell(r, config))].append(r)
    rows = list(dict.fromkeys((r["scheme"], _tf(r["t_f"])) for r in records))
    lines = ["| Scheme | TF (s) | " + " | ".join(_cell_text(c) for c in cells) + " |", "|" + "---|" * (2 + len(cells))]
    for sc, t in rows:
        vals = []
        for c in cells:
            runs = g.get((sc, t, c), [])
            vals.append(f"{fmt_interval([r['collisions'] for r in runs])} (n={len(runs)})" if runs else "-")
        lines.append(f"| {sc} | {_tf_text(t)} | " + " | ".join(vals) + " |")
    lines.append("")
    lines.append(f"Collisions per run in each cell of the sweep (n runs), with {INTERVAL_RULE}; "
                 "collisions_vs_<axis>.png draws them against each swept axis.")
    return "\n".join(lines)


def report(records: list[dict], config: dict) -> str:
    """The Markdown report of a paper-scenario (or indoor) sweep: for each cell of the grid's axes, Table
    I (the paper's values only where its settings are the paper's), the findings and the extended
    figures; a sweep over several cells opens with :func:`sweep_table`."""
    cfg = ", ".join(f"{k}={v}" for k, v in config.items())
    cells = list(dict.fromkeys(_cell(r, config) for r in records)) or [_cell({}, config)]
    indoor = config.get("scenario") == "indoor"
    parts: list[str] = []
    if len(cells) > 1:
        parts += ["## Sweep: collisions per run", sweep_table(records, config)]
    for cell in cells:
        recs = [r for r in records if _cell(r, config) == cell]
        here = {**config, **dict(zip(CELL, cell))}
        paper = is_paper_setting(here)
        where = f" ({_cell_text(cell)})" if len(cells) > 1 else (
            "" if cell[0] == "point" else f" (robot: {cell[0]})")
        if indoor:
            parts += [f"## Indoor: collisions per run{where}", INDOOR_WHAT, table_i(recs, paper_numbers=False),
                      f"## Walls and moving obstacles apart{where}", collisions_apart(recs),
                      f"## Findings{where}", findings(recs, paper_numbers=False),
                      f"## Beyond collisions{where}", summary(recs)]
        else:
            parts += [f"## Table I: collisions per run{where}", table_i(recs, paper_numbers=paper),
                      f"## Findings{where}", findings(recs, paper_numbers=paper),
                      f"## Beyond Table I{where}", summary(recs)]
    parts += ["## Settings", cfg]
    return "\n\n".join(parts) + "\n"


# ------------------------------------------------------------------------------------------ crowds

#: why the crowd benchmark's default growth is 0.5 m/s (the ``--help`` text and the report's header say it)
GROWTH_WHY = ("a pedestrian accelerating at up to 1 m/s^2 departs from its constant-velocity prediction by at "
              "most 1/2 a t^2 <= 0.5 m/s * t for t <= 1 s, the horizon of the robot's braking maneuvers "
              "(1.5 m/s at 2 m/s^2 stops in 0.75 s); the model is rebuilt every 0.1 s")


def data_attribution() -> str:
    """The shipped data's source and attribution, one paragraph (from ``benchmarks/data/README.md``,
    section "Source and attribution")."""
    from .crowd import DATA_DIR
    text = (DATA_DIR / "README.md").read_text(encoding="utf-8")
    part = text.split("## Source and attribution", 1)[1].split("\n## ", 1)[0]
    return " ".join(part.split())


def _variant(r: dict) -> str:
    return r["scheme"] + (f" {r['notion']}" if r.get("notion") else "")


def _fmt_mean(values: list[float], fmt: str = "{:.1f}", ci: bool = False) -> str:
    return fmt_interval(values, fmt) if ci else fmt.format(interval(values)[0])


def crowd_table(records: list[dict], order: list[str] | None = None) -> str:
    """One scene's table: a row per scheme (+ ICS-AVOID's notion) and t_F, means per run."""
    g: dict[tuple[str, float], list[dict]] = defaultdict(list)
    for r in records:
        g[(_variant(r), _tf(r["t_f"]))].append(r)
    variants = list(dict.fromkeys((order or []) + [_variant(r) for r in records]))
    tfs = list(dict.fromkeys(_tf(r["t_f"]) for r in records))
    lines = ["| Scheme | t_F (s) | runs | active collisions | passive collisions | with unseen people "
             "| model violations (steps) | goals reached | no admissible (% of steps) | min clearance (m) "
             "| decision ms median | decision ms p99 |", "|" + "---|" * 12]
    for v in variants:
        for t in tfs:
            runs = g.get((v, t))
            if not runs:
                continue
            steps = sum(r["steps"] for r in runs)
            share = 100.0 * sum(r["no_admissible_steps"] for r in runs) / max(steps, 1)
            clear = [r["min_distance"] for r in runs if r["min_distance"] is not None]
            cells = [v, _tf_text(t), str(len(runs)),
                     _fmt_mean([r["active_collisions"] for r in runs], ci=True),
                     _fmt_mean([r["passive_collisions"] for r in runs], ci=True),
                     _fmt_mean([r["collisions_with_unseen"] for r in runs]),
                     _fmt_mean([r["model_violations"] for r in runs], "{:.0f}"),
                     _fmt_mean([r["goals_reached"] for r in runs]),
                     f"{share:.1f}",
                     f"{min(clear):.2f}" if clear else "-",
                     f"{np.median([r['decision_ms_median'] for r in runs]):.2f}",
                     f"{max(r['decision_ms_p99'] for r in runs):.2f}"]
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _baseline_line(records: list[dict]) -> str:
    base = [r for r in records if r["scheme"] == "BASELINE"]
    if not base:
        return "Reference: the no-avoidance baseline was not run (add BASELINE to --schemes)."
    clear = [r["min_distance"] for r in base if r["min_distance"] is not None]
    return (f"Reference: with no avoidance at all (BASELINE, straight at the goal at full speed) the robot has "
            f"{np.mean([r['collisions'] for r in base]):.1f} collisions per run "
            f"({np.mean([r['active_collisions'] for r in base]):.1f} active, "
            f"{np.mean([r['passive_collisions'] for r in base]):.1f} passive) and reaches "
            f"{np.mean([r['goals_reached'] for r in base]):.1f} goals"
            + (f"; min clearance {min(clear):.2f} m." if clear else "."))


def crowd_report(records: list[dict], settings: dict) -> str:
    """The Markdown report of a crowd sweep (docs/contract.md §15) from its records and settings: the
    settings (with why the growth is what it is), the data (and the attribution of shipped data), a
    table per scene with the no-avoidance reference, and the bug detector's count."""
    c = settings["config"]
    rb = c["robot"]
    runs = len(settings["seeds"])
    tfs = ", ".join(_tf_text(_tf(t)) for t in settings["t_f"])
    g, extra = c["growth"], c["max_radius_extra"]
    pr = c["person_radius"]
    if g > 0:
        growth = (f"Uncertain disks (docs/contract.md §12.1): each person's disk grows at g = {g:g} m/s from the "
                  f"model's time" + (" (the default: " + GROWTH_WHY + ")" if math.isclose(g, 0.5) else "")
                  + f". Under the ics notion the radius is capped at {pr:g} + {extra:g} = {pr + extra:g} m "
                  f"(an uncapped disk would swallow every point the robot could rest at); passive runs are "
                  f"uncapped. TVDW and NLVO see the capped model (TVDW checks its braking path against the grown "
                  f"disks, NLVO inflates each disk to its radius at its horizon); the baseline ignores the model.")
    else:
        growth = "Disks do not grow (--growth 0): each person is a disk of their radius around the prediction."
    if c.get("route", "straight") == "standing":
        route = (f"Route (--route standing): each period the schemes steer to the point {c['route_lookahead']:g} m "
                 f"along the shortest route around the people standing then (tracker speed below "
                 f"{c['walking_speed']:g} m/s; {c['route_block']:g} m kept between centres; a grid of "
                 f"{c['route_cell']:g} m cells over the robot's and the goal's box grown by {c['route_border']:g} m), "
                 "as a robot's own planner would give it; walking people are left to the schemes; the baseline goes "
                 "straight. Goals are judged at the goals themselves.")
    else:
        route = "Route (--route straight): every scheme steers straight at the goal."
    parts = [
        "# Recorded crowds (docs/contract.md §15)",
        f"Robot: point mass, radius {rb['radius']:g} m, a_max {rb['a_max']:g} m/s^2, v_max {rb['v_max']:g} m/s, "
        f"dt {rb['dt']:g} s, shuttling between two goals across each scene's main walking direction; people: "
        f"disks of {pr:g} m on their recorded tracks (piecewise linear between samples). {runs} run(s) per "
        f"scheme of up to {c['duration']:g} s (the seed draws the start time and which goal comes first; "
        f"seeds {settings['seeds'][0]}..{settings['seeds'][-1]}); t_F = {tfs} s "
        f"(0: what a tracker knows - the current position and the velocity over the last "
        f"{c['velocity_window']:g} s; t_F > 0: the recorded future up to t + t_F, then the linear tail).",
        growth,
        route,
        "Notions (docs/contract.md §12.2), ICS-AVOID only: ics - every next state has a braking maneuver that "
        "never collides; passive - one that is collision-free until the robot is at rest.",
        "## Data",
    ]
    table = ["| scene | file | people | recording (s) | SHA-256 |", "|---|---|---|---|---|"]
    for sc in settings["scenes"]:
        table.append(f"| {sc['scene']} | {sc['file']} | {sc['people']} | {sc['end'] - sc['start']:.0f} "
                     f"| {sc['sha256'][:16]}... |")
    parts.append("\n".join(table))
    if any(sc.get("shipped") for sc in settings["scenes"]):
        parts.append("Shipped data (benchmarks/data/README.md). " + data_attribution())
    order = settings.get("schemes")
    by_scene: dict[str, list[dict]] = defaultdict(list)
    for r in records:
        by_scene[r["scene"]].append(r)
    for sc in settings["scenes"]:
        recs = by_scene.get(sc["scene"], [])
        if not recs:
            continue
        parts.append(f"## {sc['scene']} ({sc['file']})")
        parts.append(crowd_table(recs, order))
        parts.append(_baseline_line(recs))
    bugs: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    for r in records:
        n = bugs[_variant(r)]
        n[0] += r["collisions_admissible_no_violation"]
        n[1] += r.get("active_collisions_admissible_no_violation", r["collisions_admissible_no_violation"])
    parts.append("## Check")
    parts.append("Contacts with a seen person during a step whose decision was admissible and whose model held for "
                 "that person (docs/contract.md §12.3), over all runs. A bug for TVDW and ICS-AVOID ics; for "
                 "ICS-AVOID passive only with the robot moving (the passive notion promises nothing once it is at "
                 "rest); informative for NLVO and the baseline: "
                 + ", ".join(f"{v} {n[1]} while moving ({n[0] - n[1]} at rest)" if v.endswith(" passive")
                             else f"{v} {n[0]}" for v, n in bugs.items()) + ".")
    parts.append(f"Columns: means per run (collisions with {INTERVAL_RULE}). "
                 "Active collisions: the robot moving at contact; passive: at rest for the whole step (each contact "
                 "episode counted once, when it begins). With unseen people: contacts (active or passive) with "
                 "people who appeared during the step, not in its model. Model violations: steps in which some "
                 "modelled person's true disk left the disk the model promised. No admissible: steps where the "
                 "scheme found no admissible control, share of all steps. Min clearance: the smallest "
                 "|p - b| - r_robot - r_person over the runs (negative: a contact). Decision time: model building "
                 "plus decide; median of the runs' medians, and the largest p99.")
    return "\n\n".join(parts) + "\n"
