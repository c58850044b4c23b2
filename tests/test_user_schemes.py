"""Users' own schemes in the benchmark (docs/contract.md §16): ``--schemes module:factory`` runs a
scheme from a temporary module exactly like the built-ins (records, file names, report, both the
paper and the indoor scenario, one worker or two); bad specs and bad decisions are clear errors."""

import json
import textwrap

import numpy as np
import pytest

import safety as S
from benchmarks.__main__ import main
from benchmarks.user import UserScheme, load_factory, user_scheme

MODULE = textwrap.dedent('''
    import numpy as np
    from schemes import Decision

    class GoStraight:
        """Full acceleration towards the goal, braking near it: no avoidance at all."""
        def __init__(self, robot, t_f):
            self.robot, self.t_f, self.resets = robot, t_f, 0

        def reset(self):
            self.resets += 1

        def decide(self, state, goal, world):
            d = np.asarray(goal, float) - np.asarray(state[:2], float)
            n = float(np.hypot(*d))
            u = self.robot.a_max * d / n if n > 0 else np.zeros(2)
            return Decision(u, True, 1, 1, float("nan"))

    def make(robot, t_f):
        return GoStraight(robot, t_f)

    def bad(robot, t_f):
        class Bad:
            def decide(self, state, goal, world):
                return Decision(np.array([float("nan"), 0.0]), True, 1, 1, 0.0)
        return Bad()

    def raises(robot, t_f):
        raise RuntimeError("no robot of that kind here")
''')


@pytest.fixture
def usermod(tmp_path, monkeypatch):
    (tmp_path / "my_user_schemes.py").write_text(MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    return "my_user_schemes"


@pytest.mark.parametrize("workers", [1, 2])
def test_a_users_scheme_runs_like_the_built_ins(usermod, tmp_path, workers):
    out = tmp_path / f"r{workers}"
    spec = f"{usermod}:make"
    assert main(["--schemes", "ICS-AVOID", spec, "--runs", "1", "--duration", "3", "--tf", "1", "--no-plots",
                 "--out", str(out), "--workers", str(workers)]) == 0
    runs = json.loads((out / "results.json").read_text())["runs"]
    assert [r["scheme"] for r in runs] == ["ICS-AVOID", spec]
    assert (out / "runs" / f"{usermod}~make_tf1_seed0.json").is_file()
    assert spec in (out / "report.md").read_text()
    mine = runs[1]
    assert mine["steps"] == 30 and mine["distance"] > 0 and mine["no_admissible_steps"] == 0


def test_a_users_scheme_on_the_indoor_map(usermod, tmp_path):
    out = tmp_path / "ind"
    assert main(["--scenario", "indoor", "--schemes", f"{usermod}:make", "--runs", "1", "--duration", "3",
                 "--tf", "1", "--no-plots", "--out", str(out), "--workers", "1"]) == 0
    r = json.loads((out / "results.json").read_text())["runs"][0]
    assert r["scheme"] == f"{usermod}:make" and r["collisions"] == r["obstacle_collisions"] + r["wall_collisions"]


def test_bad_specs_are_one_line_errors(usermod, tmp_path, capsys):
    for bad, why in ((f"{usermod}:missing", "callable 'missing'"), ("no_such_module_xyz:make", "importable module"),
                     ("not a spec", "invalid choice"), (f"{usermod}:raises", None)):
        args = ["--schemes", bad, "--runs", "1", "--duration", "1", "--tf", "1", "--out", str(tmp_path / "x")]
        if why is None:      # imports, but the factory fails when the run builds it: a failed run, reported
            assert main(args + ["--workers", "1", "--no-plots"]) == 1
            err = capsys.readouterr().err
            assert "no robot of that kind" in err and "1 run(s) failed" in err
            continue
        with pytest.raises(SystemExit) as e:
            main(args)
        assert e.value.code == 2 and why in capsys.readouterr().err


def test_a_decision_without_a_finite_control_is_refused(usermod):
    robot = S.PointMass(0.5, 3.0, 0.1, 5.0)
    sch = user_scheme(f"{usermod}:bad", robot, 1.0)
    with pytest.raises(S.InvalidInputError, match="finite control"):
        sch.decide([0, 0, 0, 0], [5, 0], S.WorldModel([]))
    ok = user_scheme(f"{usermod}:make", robot, 1.0)
    assert isinstance(ok, UserScheme) and ok.name == f"{usermod}:make"
    ok.reset()
    assert ok.inner.resets == 1
    d = ok.decide([0, 0, 0, 0], [5, 0], S.WorldModel([]))
    assert np.allclose(d.control, [3.0, 0.0]) and d.admissible
    assert callable(load_factory(f"{usermod}:make"))
