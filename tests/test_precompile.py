"""The first call in a fresh environment (docs/contract.md §17; docs/choices.md, "The first call"):
``python -m schemes.precompile`` (what an editable install runs, setup.py) must leave numba's cache
holding every kernel that typical first uses need, so that they compile nothing; and the install
step must never fail an install or run where it cannot help."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: typical first uses, in a fresh process: every project kernel that numba compiles is printed
TYPICAL = r"""
import numpy as np
import numba.core.event as ev

class Compiles(ev.Listener):
    def on_start(self, event):
        f = event.data["dispatcher"].py_func
        if f.__module__.split(".")[0] in ("safety", "schemes", "proofs"):
            print("COMPILED", f.__module__, f.__qualname__, event.data["args"], flush=True)
    def on_end(self, event):
        pass

ev.register("numba:compile", Compiles())
import safety as S
from proofs import check_certificate
from schemes import ICSAvoid, NLVO, TVDW

pm = S.PointMass(0.5, 3.0, 0.1, 5.0)
crowd = S.PointMass(0.3, 2.0, 0.1, 1.5)
base = S.Unicycle(radius=0.3, a_max=2.0, omega_max=1.5, dt=0.1, v_max=1.5)
offsets, radius = S.car_footprint(4.0, 1.8, 0.75)
car = S.Bicycle(radius, 2.5, 2.0, 0.5, 0.1, 3.0, footprint=offsets)
ws = S.Workspace(-20, -20, 20, 20)
paper = S.WorldModel([S.LinearPrediction([12.0, 0.2], [-3.0, 0.0], 1.0),
                      S.PeriodicPrediction([[4.0, -6.0], [8.0, 6.0], [2.0, 6.0]], speed=2.0, radius=1.0)], ws)
room = S.WorldModel([S.StaticPolygon([[4.0, -1.0], [5.0, -1.0], [5.0, 1.0], [4.0, 1.0]]),
                     S.LinearPrediction((0.0, 6.0), (0.0, -0.5), 0.3)], S.Workspace(-10, -10, 10, 10))
people = S.WorldModel([S.LinearPrediction([3.0, 0.5], [-1.2, 0.0], 0.3, growth=0.5),
                       S.SampledPrediction([0.0, 1.0, 2.0], [[-3.0, 2.0], [-2.5, 2.0], [-2.0, 2.0]], 0.3,
                                           growth=0.5)])
frozen = np.array([0.0, 0.0, 1.0, 0.0]); frozen.setflags(write=False)          # read-only input
goal = np.array([8.0, 1.0])
for robot, s in ((pm, frozen), (base, np.array([0.0, -3.0, 0.0, 1.0])), (car, np.array([0.0, -3.0, 0.0, 1.0]))):
    for world in (paper, room):
        c = S.ICSChecker(robot)
        c.check(s, world); c.check_many(np.stack([s, s]), world)
        cert = S.certify(c, s, [0.0, 0.0], world)
        if cert.ok:
            check_certificate(S.Certificate.from_json(cert.to_json()) if robot is pm else cert, world, robot)
        for scheme in (ICSAvoid(robot), TVDW(robot), NLVO(robot)):
            scheme.decide(s, goal, world)
        S.ICSChecker(robot).check(s, world.shifted(robot.dt))
for world in (paper, people, room):
    p = S.ICSChecker(crowd, notion="passive")
    p.check([0.0, 0.0, 1.0, 0.0], world); ICSAvoid(crowd, notion="passive").decide([0.0, 0.0, 1.0, 0.0], goal, world)
filt = S.SafetyFilter(S.ICSChecker(pm))
state = np.array([0.0, 0.0, 0.0, 0.0])
for k in range(10):
    r = filt.filter(state, [3.0, 0.0], paper)                     # admissible, then corrected
    state = pm.step(state, r.control)
print("DONE")
"""


@pytest.fixture(scope="module")
def precompiled(tmp_path_factory) -> dict:
    cache = tmp_path_factory.mktemp("numba_cache")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    subprocess.run([sys.executable, "-m", "schemes.precompile"], cwd=ROOT, env=env, check=True,
                   capture_output=True, text=True, timeout=1200)
    return env


def test_precompile_covers_typical_first_uses(precompiled):
    """After the precompile, a fresh process's checks, certificates, decisions of every robot model
    and scheme, both notions, polygons, growth and the filter compile no kernel of the project
    (a kernel path or argument type the precompile misses is listed, and fails this test)."""
    p = subprocess.run([sys.executable, "-c", TYPICAL], cwd=ROOT, env=precompiled, capture_output=True, text=True,
                       timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    assert "DONE" in p.stdout
    compiled = [line for line in p.stdout.splitlines() if line.startswith("COMPILED")]
    assert compiled == [], "\n".join(compiled)


def test_the_listener_sees_compilation(tmp_path):
    """The test above could fail: with an empty cache the same script reports the kernels it compiles."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    script = TYPICAL.split("pm = S.PointMass")[0] + "S.ICSChecker(S.PointMass(0.5, 3.0, 0.1, 5.0)).check(" \
        "[0.0, 0.0, 1.0, 0.0], S.WorldModel([S.LinearPrediction([6.0, 0.0], [-1.0, 0.0], 1.0)]))\nprint('DONE')\n"
    p = subprocess.run([sys.executable, "-c", script], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    assert any(line.startswith("COMPILED safety._kernel check_kernel") for line in p.stdout.splitlines())


def _setup_module():
    spec = importlib.util.spec_from_file_location("ics_safety_setup", ROOT / "setup.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)                    # not __main__: setup() is not called
    return mod


@pytest.mark.parametrize("editable, switch, runs", [(True, None, True), (False, None, False), (True, "0", False),
                                                    (True, "1", True)])
def test_install_step_runs_only_for_editable_installs(monkeypatch, editable, switch, runs):
    from setuptools.command.build_py import build_py
    from setuptools.dist import Distribution
    mod = _setup_module()
    calls = []
    monkeypatch.setattr(build_py, "run", lambda self: None)
    monkeypatch.setattr(mod, "clear_caches", lambda root: 0)      # not this tree's real cache
    monkeypatch.setattr(mod.subprocess, "run",
                        lambda *a, **k: calls.append((a, k)) or subprocess.CompletedProcess(a[0], 0, "", ""))
    if switch is None:
        monkeypatch.delenv("ICS_SAFETY_PRECOMPILE", raising=False)
    else:
        monkeypatch.setenv("ICS_SAFETY_PRECOMPILE", switch)
    cmd = mod.BuildPyPrecompiled(Distribution({"name": "x"}))
    cmd.editable_mode = editable
    cmd.run()
    assert len(calls) == int(runs)
    if runs:
        (argv,), kw = calls[0]
        assert argv == [sys.executable, "-m", "schemes.precompile"] and Path(kw["cwd"]) == ROOT


@pytest.mark.parametrize("outcome", ["exit", "oserror", "timeout"])
def test_install_step_never_fails_the_install(monkeypatch, capsys, outcome):
    from setuptools.command.build_py import build_py
    from setuptools.dist import Distribution
    mod = _setup_module()

    def fake(*a, **k):
        if outcome == "oserror":
            raise OSError("no such interpreter")
        if outcome == "timeout":
            raise subprocess.TimeoutExpired(a[0], 1800)
        return subprocess.CompletedProcess(a[0], 1, "", "ModuleNotFoundError: No module named 'numba'\n")

    monkeypatch.setattr(build_py, "run", lambda self: None)
    monkeypatch.setattr(mod, "clear_caches", lambda root: 0)      # not this tree's real cache
    monkeypatch.setattr(mod.subprocess, "run", fake)
    monkeypatch.delenv("ICS_SAFETY_PRECOMPILE", raising=False)
    cmd = mod.BuildPyPrecompiled(Distribution({"name": "x"}))
    cmd.editable_mode = True
    cmd.run()                                           # no exception
    err = capsys.readouterr().err
    assert "not precompiled" in err and "compile on first use" in err


def test_install_step_clears_the_trees_numba_caches_first(tmp_path, monkeypatch):
    """A reinstall rebuilds the cache from an empty one: the step deletes every ``.nbi`` / ``.nbc`` of
    the kernel packages' ``__pycache__`` (numba would keep a cached caller of an edited kernel from
    another file) and nothing else, before it runs the precompile."""
    mod = _setup_module()
    for pkg in ("safety", "schemes", "benchmarks", "proofs"):
        d = tmp_path / pkg / "__pycache__"
        d.mkdir(parents=True)
        for name in ("_kernel.check-1.py311.nbi", "_kernel.check-1.py311.1.nbc", "world.cpython-311.pyc"):
            (d / name).write_bytes(b"x")
    assert mod.clear_caches(str(tmp_path)) == 6
    left = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*") if p.is_file())
    assert left == sorted([f"{pkg}/__pycache__/world.cpython-311.pyc" for pkg in ("safety", "schemes", "benchmarks")]
                          + ["proofs/__pycache__/_kernel.check-1.py311.nbi", "proofs/__pycache__/_kernel.check-1.py311.1.nbc",
                             "proofs/__pycache__/world.cpython-311.pyc"])
    from setuptools.command.build_py import build_py
    from setuptools.dist import Distribution
    order = []
    monkeypatch.setattr(build_py, "run", lambda self: None)
    monkeypatch.setattr(mod, "clear_caches", lambda root: order.append(("clear", root)) or 0)
    monkeypatch.setattr(mod.subprocess, "run",
                        lambda *a, **k: order.append(("precompile", k["cwd"])) or subprocess.CompletedProcess(a[0], 0, "", ""))
    monkeypatch.delenv("ICS_SAFETY_PRECOMPILE", raising=False)
    cmd = mod.BuildPyPrecompiled(Distribution({"name": "x"}))
    cmd.editable_mode = True
    cmd.run()
    assert [o[0] for o in order] == ["clear", "precompile"] and Path(order[0][1]) == ROOT
