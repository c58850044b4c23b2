"""Plots of a sweep (matplotlib is imported here only; the core never imports it): the paper preset's
(docs/contract.md §9) and the recorded crowds' (:func:`crowd_plot_all`, docs/contract.md §15).

Plots are made from the records of one sweep; :func:`plot_all` first removes the plots of an
earlier sweep in the same folder, so none is left describing other results. matplotlib is an
optional dependency: ``pip install 'ics-safety[plots]'``; :func:`available` says if it is there.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from safety import ICSChecker

from .report import CELL, PAPER, _group, _tf, _tf_text, interval
from .scenario import Scenario, world_model

__all__ = ["plot_all", "available", "remove_plots", "PLOT_FILES", "AXIS_PLOTS", "animate", "collisions_vs_axis", "crowd_plot_all", "remove_crowd_plots",
           "crowd_scene", "crowd_collisions", "CROWD_COLLISIONS_FILE"]

#: Every file :func:`plot_all` (and :func:`animate`) can make; ``collisions_vs_<axis>.png`` too, one per swept axis.
PLOT_FILES = ("workspace.png", "ics_slice.png", "trajectory.png", "trajectories.png", "decision_times.png",
              "collisions_vs_tf.png", "animation.gif")
#: the grid's axes a sweep can draw collisions against (file ``collisions_vs_<name>.png``)
AXIS_PLOTS = {"obstacles": ("obstacles", "moving obstacles"), "speed": (("speed_min", "speed_max"), "obstacle speeds (m/s)"),
              "robot": ("robot_model", "robot model")}
#: the crowd sweep's collisions plot; each scene's picture is ``scene_<label>.png``
CROWD_COLLISIONS_FILE = "collisions_per_scheme.png"


def available() -> bool:
    """Whether matplotlib can be imported (it is the ``plots`` extra, not a core dependency)."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return False
    return True


def remove_plots(out: Path) -> list[Path]:
    """Remove the plots of an earlier sweep from ``out``; the paths removed."""
    gone = []
    for name in (*PLOT_FILES, *(f"collisions_vs_{a}.png" for a in AXIS_PLOTS)):
        q = out / name
        if q.is_file() or q.is_symlink():
            q.unlink()
            gone.append(q)
    return gone


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _circle(*args, **kw):
    from matplotlib.patches import Circle
    return Circle(*args, **kw)


def _map(ax, scenario: Scenario) -> None:
    """The static polygons (a map), drawn in grey under everything else."""
    from matplotlib.patches import Polygon
    for q in scenario.statics:
        ax.add_patch(Polygon(q.vertices, closed=True, facecolor="0.35", edgecolor="none", zorder=0))


def _paths(ax, scenario: Scenario, t: float = 0.0, alpha: float = 0.5):
    _map(ax, scenario)
    for i, o in enumerate(scenario.obstacles):
        v = np.vstack([o.vertices, o.vertices[:1]])
        ax.plot(v[:, 0], v[:, 1], lw=0.8, alpha=alpha, color=f"C{i % 10}")
        c = o.position(t)
        ax.add_patch(_circle(c, o.radius, color=f"C{i % 10}"))
    ws = scenario.config.workspace()
    ax.set_xlim(ws.xmin, ws.xmax)
    ax.set_ylim(ws.ymin, ws.ymax)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def workspace(scenario: Scenario, path: Path) -> None:
    """Paper Fig. 4: the obstacles' closed B-spline paths and their disks at t = 0 (indoor: the map,
    the people's routes and their disks)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=_figsize(scenario))
    _paths(ax, scenario)
    ax.plot(*scenario.start[:2], "k*", ms=14, label="robot start")
    ax.plot(scenario.goals[:5, 0], scenario.goals[:5, 1], "kx", ms=9, label="first goals")
    if scenario.statics:
        ax.set_title(f"Indoor map, {len(scenario.obstacles)} people on closed routes (seed {scenario.seed})")
    else:
        ax.set_title(f"Workspace, {len(scenario.obstacles)} obstacles on closed B-splines (seed {scenario.seed})")
    ax.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _figsize(scenario: Scenario) -> tuple[float, float]:
    ws = scenario.config.workspace()
    aspect = (ws.ymax - ws.ymin) / (ws.xmax - ws.xmin)
    return (7.0, 7.0) if aspect >= 0.99 else (9.0, max(9.0 * aspect + 0.8, 3.0))


def ics_slice(scenario: Scenario, path: Path, t: float, velocity: tuple[float, float], t_f: float,
              resolution: int = 70, window: float = 40.0) -> None:
    """Paper Fig. 8: positions (x, y) with the given velocity that are in ICS_E (black) at time t."""
    plt = _plt()
    c = scenario.config
    checker = ICSChecker(c.robot())
    model = world_model(scenario.truth(t), t_f)
    cx, cy = scenario.start[:2]
    ws = c.workspace()
    window = min(window, ws.xmax - ws.xmin, ws.ymax - ws.ymin)
    x0 = float(np.clip(cx - window / 2, ws.xmin, ws.xmax - window))
    y0 = float(np.clip(cy - window / 2, ws.ymin, ws.ymax - window))
    xs = x0 + (np.arange(resolution) + 0.5) * window / resolution
    ys = y0 + (np.arange(resolution) + 0.5) * window / resolution
    img = np.zeros((resolution, resolution))
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            if checker.body:       # a unicycle or car: heading along the velocity, forward speed |velocity|
                st = [x, y, math.atan2(velocity[1], velocity[0]), math.hypot(velocity[0], velocity[1])]
            else:
                st = [x, y, velocity[0], velocity[1]]
            img[i, j] = checker.check(st, model).is_ics
    fig, ax = plt.subplots(figsize=(7, 7))
    ax.imshow(img, origin="lower", extent=(x0, x0 + window, y0, y0 + window), cmap="Greys", vmin=0, vmax=1)
    from matplotlib.patches import Polygon
    for q in scenario.statics:      # the map's outlines over the slice (its inside is ICS too)
        ax.add_patch(Polygon(q.vertices, closed=True, fill=False, edgecolor="tab:blue", lw=0.6))
    for i, o in enumerate(scenario.obstacles):
        v = np.vstack([o.vertices, o.vertices[:1]])
        ax.plot(v[:, 0], v[:, 1], lw=0.6, alpha=0.6, color=f"C{i % 10}")
        p = o.position(t)
        ax.add_patch(_circle(p, o.radius, fill=False, color="red"))
    ax.set_xlim(x0, x0 + window)
    ax.set_ylim(y0, y0 + window)
    ax.set_aspect("equal")
    ax.set_title(f"ICS_E slice (black) at t = {t:g} s, v = ({velocity[0]:g}, {velocity[1]:g}) m/s, t_F = {_tf_text(t_f)} s")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def trajectory(scenario: Scenario, record: dict, path: Path) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=_figsize(scenario))
    _paths(ax, scenario, alpha=0.25)
    tr = np.array(record["trajectory"])
    ax.plot(tr[:, 1], tr[:, 2], "k-", lw=1.2, label=f"{record['scheme']} (t_F = {record['t_f']} s)")
    ct = set(record.get("collision_times") or [])
    hits = [row for row in tr if round(row[0], 6) in ct]
    if hits:
        h = np.array(hits)
        ax.plot(h[:, 1], h[:, 2], "rx", ms=10, mew=2, label="collision")
    ax.plot(tr[0, 1], tr[0, 2], "k*", ms=14)
    n = record["goals_reached"]
    ax.plot(scenario.goals[: n + 1, 0], scenario.goals[: n + 1, 1], "g^", ms=8, label="goals")
    ax.set_title(f"Run trajectory, seed {record['seed']}: {record['collisions']} collisions, {n} goals")
    ax.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _errorbars(runs: list[dict]) -> tuple[float, float, float]:
    """The mean collisions of ``runs`` and the distances down and up to its interval's ends (none
    from one run): :func:`benchmarks.report.interval`."""
    m, lo, hi = interval([r["collisions"] for r in runs])
    return m, (m - lo if lo is not None else 0.0), (hi - m if hi is not None else 0.0)


def collisions_vs_tf(records: list[dict], path: Path, paper: bool = True) -> None:
    """Mean collisions per run (with the report's intervals) against t_F, per scheme; full knowledge
    (t_F = inf) at its own place on the right, after a break; with ``paper``, the paper's Table I."""
    plt = _plt()
    g = _group(records)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    schemes = list(dict.fromkeys(r["scheme"] for r in records))
    tfs = sorted({_tf(r["t_f"]) for r in records})
    finite = [t for t in tfs if not math.isinf(t)]
    x_inf = (max(finite) * 1.25 + 1.0) if finite else 1.0
    span = (x_inf - min(finite)) if finite else 1.0
    for i, sc in enumerate(schemes):
        dx = (i - (len(schemes) - 1) / 2) * 0.012 * span      # the schemes' bars side by side, not on top
        pts = [(t + dx, *_errorbars(g[(sc, t)])) for t in finite if (sc, t) in g]
        if pts:
            x, m, dn, up = zip(*pts)
            ax.errorbar(x, m, yerr=[dn, up], fmt="o-", color=f"C{i}", capsize=3, label=f"{sc} (ours)")
        if (sc, math.inf) in g:
            mi, dni, upi = _errorbars(g[(sc, math.inf)])
            ax.errorbar([x_inf + dx], [mi], yerr=[[dni], [upi]], fmt="D", color=f"C{i}", capsize=3,
                        label=None if pts else f"{sc} (ours)")
        if paper and sc in PAPER:
            pt = [t for t in finite if t in PAPER[sc]]
            ax.plot(pt, [np.mean(PAPER[sc][t]) for t in pt], "s--", color=f"C{i}", alpha=0.6, label=f"{sc} (paper)")
    ticks = list(finite) + ([x_inf] if math.inf in tfs else [])
    ax.set_xticks(ticks, [f"{t:g}" for t in finite] + (["inf"] if math.inf in tfs else []))
    if finite and math.inf in tfs:
        ax.axvline((max(finite) + x_inf) / 2, color="0.6", ls=":", lw=1)
    ax.set_xlabel("t_F: knowledge horizon (s); inf = full knowledge")
    ax.set_ylabel("collisions per run (mean, 95% interval)")
    ax.set_title("Collisions vs t_F")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def collisions_vs_axis(records: list[dict], axis: str, path: Path, config: dict) -> None:
    """Mean collisions per run (with the report's intervals) against one swept axis of the grid
    (:data:`AXIS_PLOTS`), a line per scheme and t_F, the other axes at their first value."""
    plt = _plt()
    field, label = AXIS_PLOTS[axis]
    fields = field if isinstance(field, tuple) else (field,)

    def val(r: dict):
        v = tuple(r.get(f, config.get(f)) for f in fields)
        return v if len(v) > 1 else v[0]
    others = [f for f in CELL if f not in fields]
    first = {f: records[0].get(f, config.get(f)) for f in others}
    recs = [r for r in records if all(r.get(f, config.get(f)) == v for f, v in first.items())]
    values = sorted({val(r) for r in recs}, key=lambda v: (str(type(v)), v))
    numeric = all(isinstance(v, (int, float)) for v in values)
    xs = {v: (v if numeric else i) for i, v in enumerate(values)}
    fig, ax = plt.subplots(figsize=(7, 4.5))
    lines = list(dict.fromkeys((r["scheme"], _tf(r["t_f"])) for r in recs))
    xv = list(xs.values())
    span = (max(xv) - min(xv)) or 1.0
    for i, (sc, t) in enumerate(lines):
        dx = (i - (len(lines) - 1) / 2) * 0.012 * span
        pts = []
        for v in values:
            runs = [r for r in recs if r["scheme"] == sc and _tf(r["t_f"]) == t and val(r) == v]
            if runs:
                pts.append((xs[v] + dx, *_errorbars(runs)))
        if pts:
            x, m, dn, up = zip(*pts)
            ax.errorbar(x, m, yerr=[dn, up], fmt="o-", color=f"C{i % 10}", capsize=3,
                        label=f"{sc}, t_F = {_tf_text(t)} s")
    if not numeric:
        ax.set_xticks(list(xs.values()), [f"{v[0]:g}-{v[1]:g}" if isinstance(v, tuple) else str(v) for v in values])
    ax.set_xlabel(label)
    ax.set_ylabel("collisions per run (mean, 95% interval)")
    fixed = ", ".join(f"{k} {v}" for k, v in first.items())
    ax.set_title(f"Collisions vs {label}" + (f" ({fixed})" if fixed else ""), fontsize=10)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def trajectories(scenario: Scenario, records: dict, path: Path) -> None:
    """The path of every scheme on the same world (same seed, t_F and cell), side by side."""
    plt = _plt()
    recs = [(sc, r) for sc, r in records.items() if r.get("trajectory")]
    n = len(recs)
    cols = min(n, 4)
    rows = math.ceil(n / cols)
    w, h = _figsize(scenario)
    fig, axes = plt.subplots(rows, cols, figsize=(w * cols * 0.6, h * rows * 0.6), squeeze=False)
    for ax, (sc, r) in zip(axes.flat, recs):
        _paths(ax, scenario, alpha=0.2)
        tr = np.array(r["trajectory"])
        ax.plot(tr[:, 1], tr[:, 2], "k-", lw=1.0)
        ct = set(r.get("collision_times") or [])
        hits = np.array([row for row in tr if round(row[0], 6) in ct])
        if len(hits):
            ax.plot(hits[:, 1], hits[:, 2], "rx", ms=8, mew=2)
        ax.plot(tr[0, 1], tr[0, 2], "k*", ms=10)
        ax.set_title(f"{sc}: {r['collisions']} collisions, {r['goals_reached']} goals", fontsize=9)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    r0 = recs[0][1]
    fig.suptitle(f"Every scheme on the same world: seed {r0['seed']}, t_F = {r0['t_f']} s (x: collisions)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def decision_times(records: dict, path: Path) -> None:
    """Histogram of each scheme's decision times in its trajectory run (the same world for all), log
    scale, with the median and p99 marked."""
    plt = _plt()
    recs = [(sc, np.asarray(r["decision_times_ms"], float)) for sc, r in records.items() if r.get("decision_times_ms")]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    lo = max(min(float(x.min()) for _, x in recs), 1e-3)
    hi = max(float(x.max()) for _, x in recs)
    bins = np.logspace(math.log10(lo), math.log10(hi * 1.01), 60)
    for i, (sc, x) in enumerate(recs):
        ax.hist(np.clip(x, lo, None), bins=bins, histtype="step", color=f"C{i}", lw=1.3,
                label=f"{sc}: median {np.median(x):.2f} ms, p99 {np.percentile(x, 99):.2f} ms")
    ax.set_xscale("log")
    ax.set_xlabel("decision time (ms, log scale)")
    ax.set_ylabel("decisions")
    r0 = next(iter(records.values()))
    ax.set_title(f"Decision times, seed {r0['seed']}, t_F = {r0['t_f']} s (one process, the run's own timing)",
                 fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def animate(scenario: Scenario, record: dict, path: Path, frames: int = 240, fps: int = 10,
            slice_cells: int = 28, slice_window: float = 30.0) -> Path:
    """An animation (GIF, matplotlib's Pillow writer) of the run ``record`` (with its trajectory): the
    robot and its path so far, every obstacle's disk and - dashed - the future its world model
    predicts over the next t_F (at most 5 s: the known part, then the straight tail), the obstacles
    touching the robot in red, the robot's braking reach (the disk it can stop within), and under
    them the ICS slice at the robot's current velocity (grey: positions that are ICS under the
    model; ``slice_cells`` x ``slice_cells`` cells over ``slice_window`` m around the robot, cheap
    with the compiled checker; 0 cells: none). At most ``frames`` frames, evenly spaced in time;
    returns ``path``."""
    plt = _plt()
    from matplotlib.animation import FuncAnimation, PillowWriter
    c = scenario.config
    robot = c.robot()
    tr = np.array(record["trajectory"])
    t_f = _tf(record["t_f"])
    horizon = min(t_f, 5.0)
    idx = np.unique(np.linspace(0, len(tr) - 1, min(frames, len(tr))).round().astype(int))
    vmax = math.inf if robot.v_max is None else float(robot.v_max)
    stop = vmax ** 2 / (2 * robot.a_max)
    fig, ax = plt.subplots(figsize=_figsize(scenario))
    _map(ax, scenario)
    ws = c.workspace()
    n = len(scenario.obstacles)
    disks = [ax.add_patch(_circle((0, 0), o.radius, color=f"C{i % 10}", alpha=0.8)) for i, o in enumerate(scenario.obstacles)]
    futures = [ax.plot([], [], "--", lw=0.8, color=f"C{i % 10}", alpha=0.7)[0] for i in range(n)]
    path_line, = ax.plot([], [], "k-", lw=1.0)
    body = ax.add_patch(_circle((0, 0), robot.radius, color="k"))
    reach = ax.add_patch(_circle((0, 0), robot.radius, fill=False, ls=":", color="k"))
    goal_mark, = ax.plot([], [], "g^", ms=9)
    title = ax.set_title("")
    ax.set_xlim(ws.xmin, ws.xmax)
    ax.set_ylim(ws.ymin, ws.ymax)
    ax.set_aspect("equal")
    taus = np.linspace(0.0, horizon, 25) if horizon > 0 else np.zeros(1)
    ctimes = sorted(record.get("collision_times") or [])
    checker = ICSChecker(robot) if slice_cells > 0 else None
    half = min(slice_window, ws.xmax - ws.xmin, ws.ymax - ws.ymin) / 2
    img = ax.imshow(np.zeros((max(slice_cells, 1), max(slice_cells, 1))), origin="lower", cmap="Greys", vmin=0,
                    vmax=2.5, zorder=-1, extent=(0, 1, 0, 1), visible=checker is not None)
    grid = (np.arange(max(slice_cells, 1)) + 0.5) / max(slice_cells, 1) * 2 * half - half

    def draw(k: int):
        t, x, y = tr[k]
        truth = scenario.truth(float(t))
        model = world_model(truth, t_f)
        if k > 0:
            dtk = float(tr[k, 0] - tr[k - 1, 0]) or c.dt
            vel = ((tr[k, 1] - tr[k - 1, 1]) / dtk, (tr[k, 2] - tr[k - 1, 2]) / dtk)
        else:
            vel = (0.0, 0.0)
        v = math.hypot(*vel)
        if checker is not None:
            cx = float(np.clip(x, ws.xmin + half, ws.xmax - half))
            cy = float(np.clip(y, ws.ymin + half, ws.ymax - half))
            X, Y = np.meshgrid(cx + grid, cy + grid)
            if checker.body:       # heading along the motion, forward speed |v|
                head = math.atan2(vel[1], vel[0]) if v > 0 else 0.0
                sts = np.stack([X.ravel(), Y.ravel(), np.full(X.size, head), np.full(X.size, min(v, vmax))], 1)
                verdicts = [checker.check(st, model) for st in sts]
            else:
                sts = np.stack([X.ravel(), Y.ravel(), np.full(X.size, vel[0]), np.full(X.size, vel[1])], 1)
                verdicts = checker.check_many(sts, model)
            img.set_data(np.array([vd.is_ics for vd in verdicts], float).reshape(X.shape))
            img.set_extent((cx - half, cx + half, cy - half, cy + half))
        for i, (o, m) in enumerate(zip(truth.obstacles, model.obstacles)):
            p = o.position(0.0)
            disks[i].center = (float(p[0]), float(p[1]))
            hit = math.hypot(p[0] - x, p[1] - y) < o.radius + robot.radius
            disks[i].set_color("red" if hit else f"C{i % 10}")
            fut = m.positions(taus)
            futures[i].set_data(fut[:, 0], fut[:, 1])
        path_line.set_data(tr[: k + 1, 1], tr[: k + 1, 2])
        body.center = (float(x), float(y))
        reach.set_radius(robot.radius + min(v * v / (2 * robot.a_max), stop))
        reach.center = (float(x), float(y))
        done = sum(1 for ct in ctimes if ct <= t)
        goal_i = min(record["goals_reached"], len(scenario.goals) - 1)
        goal_mark.set_data([scenario.goals[goal_i][0]], [scenario.goals[goal_i][1]])
        title.set_text(f"{record['scheme']}, t_F = {record['t_f']} s, seed {record['seed']}: t = {t:5.1f} s, "
                       f"{done} collisions so far")
        return [img, *disks, *futures, path_line, body, reach, goal_mark, title]

    anim = FuncAnimation(fig, draw, frames=list(idx), blit=False)
    anim.save(str(path), writer=PillowWriter(fps=fps), dpi=70)
    plt.close(fig)
    return path


def plot_all(records: list[dict], scenario: Scenario, traj_record: dict | None, out: Path,
             slice_tf: float, paper: bool = True, slice_velocity: tuple[float, float] = (3.0, 0.0),
             trajectories_of: dict | None = None, config: dict | None = None) -> list[Path]:
    """Every plot of the sweep ``records`` into ``out`` (the paths made); a plot that cannot be made
    (no trajectory recorded) is absent, never an earlier sweep's. ``paper``: the paper's settings
    (its Table I values drawn beside ours). ``trajectories_of``: scheme -> its run on the world of
    ``scenario`` (with trajectory and decision times): the side-by-side paths and the decision-time
    histogram. A collisions plot against each axis the sweep varies (``config``: the folder's)."""
    out.mkdir(parents=True, exist_ok=True)
    remove_plots(out)
    made = []
    workspace(scenario, out / "workspace.png")
    made.append(out / "workspace.png")
    ics_slice(scenario, out / "ics_slice.png", 0.0, slice_velocity, slice_tf)
    made.append(out / "ics_slice.png")
    if traj_record is not None and traj_record.get("trajectory"):
        trajectory(scenario, traj_record, out / "trajectory.png")
        made.append(out / "trajectory.png")
    with_traj = {sc: r for sc, r in (trajectories_of or {}).items() if r.get("trajectory")}
    if len(with_traj) > 1:
        trajectories(scenario, with_traj, out / "trajectories.png")
        made.append(out / "trajectories.png")
    if any(r.get("decision_times_ms") for r in with_traj.values()):
        decision_times(with_traj, out / "decision_times.png")
        made.append(out / "decision_times.png")
    collisions_vs_tf(records, out / "collisions_vs_tf.png", paper=paper)
    made.append(out / "collisions_vs_tf.png")
    cfg = config or {}
    for axis, (field, _) in AXIS_PLOTS.items():
        fields = field if isinstance(field, tuple) else (field,)
        if len({tuple(r.get(f, cfg.get(f)) for f in fields) for r in records}) > 1:
            collisions_vs_axis(records, axis, out / f"collisions_vs_{axis}.png", cfg)
            made.append(out / f"collisions_vs_{axis}.png")
    return made


# ------------------------------------------------------------------------------------------ crowds

def remove_crowd_plots(out: Path) -> list[Path]:
    """Remove the plots of an earlier crowd sweep from ``out`` (``scene_*.png`` and the collisions
    plot); the paths removed."""
    gone = []
    for q in sorted(out.glob("scene_*.png")) + [out / CROWD_COLLISIONS_FILE]:
        if q.is_file() or q.is_symlink():
            q.unlink()
            gone.append(q)
    return gone


def _crowd_variant(r: dict) -> str:
    return r["scheme"] + (f" {r['notion']}" if r.get("notion") else "")


def crowd_scene(recording, goals, record: dict, path: Path) -> None:
    """A scene with one run: the people's tracks over the run's time window (thin lines, a dot where
    each track ends), the robot's path (black), the two goals, and its contacts (red x: active,
    orange o: passive) where the robot was at the start of the step."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 7))
    t0 = float(record["start_time"])
    t1 = t0 + float(record["duration"])
    for i in range(len(recording)):
        ts, ps = recording.times[i], recording.positions[i]
        a, b = max(float(ts[0]), t0), min(float(ts[-1]), t1)
        if a > b:
            continue
        inside = (ts > a) & (ts < b)
        tt = np.concatenate([[a], ts[inside], [b]])
        xy = np.column_stack([np.interp(tt, ts, ps[:, 0]), np.interp(tt, ts, ps[:, 1])])
        ax.plot(xy[:, 0], xy[:, 1], "-", lw=0.6, alpha=0.45, color=f"C{i % 10}")
        ax.plot(xy[-1, 0], xy[-1, 1], ".", ms=3, alpha=0.6, color=f"C{i % 10}")
    tr = np.array(record["trajectory"])
    ax.plot(tr[:, 1], tr[:, 2], "k-", lw=1.6, label="robot")
    ax.plot(tr[0, 1], tr[0, 2], "k*", ms=14, label="start")
    g = np.asarray(goals, float)
    ax.plot(g[:, 0], g[:, 1], "g^", ms=10, label="goals")
    at = {round(float(row[0]), 6): row[1:] for row in tr}
    for active, mark, colour, name in ((True, "x", "red", "active contact"), (False, "o", "orange", "passive contact")):
        pts = [at[round(float(e["t"]), 6)] for e in record.get("events") or []
               if bool(e["active"]) == active and round(float(e["t"]), 6) in at]
        if pts:
            h = np.array(pts)
            ax.plot(h[:, 0], h[:, 1], mark, color=colour, ms=10, mew=2, fillstyle="none", label=name)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    tf = record["t_f"]
    ax.set_title(f"{record['scene']}: {_crowd_variant(record)}, t_F = {tf} s, seed {record['seed']}, "
                 f"t = {t0:.0f}-{t1:.0f} s\n{record['collisions']} contacts ({record['active_collisions']} active, "
                 f"{record['passive_collisions']} passive), {record['goals_reached']} goals", fontsize=10)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def crowd_collisions(records: list[dict], scenes: list[str], variants: list[str], path: Path) -> None:
    """Collisions per run (mean; active solid, passive hatched on top) per scheme, grouped by scene
    (over all the records' t_F; the title names it when there is one)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(max(6.0, 1.6 * len(scenes) * max(len(variants), 1) / 3), 4.5))
    width = 0.8 / max(len(variants), 1)
    x = np.arange(len(scenes))
    top = 0.0
    for j, v in enumerate(variants):
        act, pas = [], []
        for sc in scenes:
            runs = [r for r in records if r["scene"] == sc and _crowd_variant(r) == v]
            act.append(float(np.mean([r["active_collisions"] for r in runs])) if runs else 0.0)
            pas.append(float(np.mean([r["passive_collisions"] for r in runs])) if runs else 0.0)
        pos = x - 0.4 + width * (j + 0.5)
        ax.bar(pos, act, width, color=f"C{j}", label=v)
        ax.bar(pos, pas, width, bottom=act, color=f"C{j}", alpha=0.45, hatch="//")
        top = max([top, *(a_ + p_ for a_, p_ in zip(act, pas))])
    ax.set_ylim(0.0, 1.15 * top if top > 0 else 1.0)
    ax.set_xticks(x)
    ax.set_xticklabels(scenes)
    ax.set_ylabel("collisions per run (mean)")
    tfs = sorted({str(r["t_f"]) for r in records})
    ax.set_title("Collisions per scheme and scene (solid: active, hatched: passive)"
                 + (f", t_F = {tfs[0]} s" if len(tfs) == 1 else ", all t_F together"), fontsize=10)
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def crowd_plot_all(records: list[dict], scenes: list[dict], traj_records: dict, out: Path,
                   variants: list[str]) -> list[Path]:
    """Every plot of the crowd sweep ``records`` into ``out`` (the paths made), after removing the
    earlier sweep's: ``scene_<label>.png`` for each scene in ``scenes`` (dicts with ``scene``,
    ``recording`` and ``goals``) whose run in ``traj_records`` (label -> record) has a trajectory,
    and :data:`CROWD_COLLISIONS_FILE`."""
    import re
    out.mkdir(parents=True, exist_ok=True)
    remove_crowd_plots(out)
    made = []
    for sc in scenes:
        rec = traj_records.get(sc["scene"])
        if rec is None or not rec.get("trajectory"):
            continue
        q = out / f"scene_{re.sub(r'[^A-Za-z0-9.-]', '-', sc['scene'])}.png"
        crowd_scene(sc["recording"], sc["goals"], rec, q)
        made.append(q)
    if records:
        crowd_collisions(records, [sc["scene"] for sc in scenes], variants, out / CROWD_COLLISIONS_FILE)
        made.append(out / CROWD_COLLISIONS_FILE)
    return made
