"""The public API is typed and documented: mypy passes on the four packages (with the
``[tool.mypy]`` configuration of pyproject.toml), and every public name - each package's
``__all__`` and every public method and property of the classes there - has a docstring."""

import inspect
from pathlib import Path

import pytest

import proofs
import safety
import schemes

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = (safety, schemes, proofs)
OURS = {p.__name__ for p in PACKAGES}


def test_mypy_passes_on_the_four_packages(tmp_path):
    pytest.importorskip("mypy")
    from mypy import api
    import benchmarks

    paths = [str(Path(p.__file__).resolve().parent) for p in PACKAGES + (benchmarks,)]
    out, err, status = api.run(["--config-file", str(ROOT / "pyproject.toml"),
                                "--cache-dir", str(tmp_path / "mypy_cache"), *paths])
    assert status == 0, out + err


def _members(cls: type):
    """``(qualified name, function or property)`` for each public method and property of ``cls``
    defined in this project (inherited ones under the class that defines them)."""
    for name in dir(cls):
        if name.startswith("_"):
            continue
        owner = next((k for k in cls.__mro__ if name in vars(k)), None)
        if owner is None or owner.__module__.split(".")[0] not in OURS:
            continue                                  # e.g. Exception.add_note
        attr = vars(owner)[name]
        if isinstance(attr, (staticmethod, classmethod)):
            attr = attr.__func__
        if isinstance(attr, property) or inspect.isfunction(attr):
            yield f"{owner.__module__}.{owner.__qualname__}.{name}", attr


def _public_api() -> dict:
    """Every documentable public name: modules, classes and functions in the packages' ``__all__``
    (data such as ``__version__``, ``DEFAULT_MARGIN`` or ``SCHEMES`` has no docstring of its own;
    its ``#:`` comment documents it), and the public methods and properties of those classes."""
    found = {}
    for pkg in PACKAGES:
        for name in pkg.__all__:
            obj = getattr(pkg, name)
            if not (inspect.ismodule(obj) or inspect.isclass(obj) or inspect.isroutine(obj)):
                continue
            found[f"{pkg.__name__}.{name}"] = obj
            if inspect.isclass(obj):
                found.update(_members(obj))
    return found


def test_the_walk_sees_the_api():
    api = _public_api()
    for name in ("safety.ICSChecker", "safety.world.SampledPrediction.positions", "safety.filter.SafetyFilter.filter",
                 "schemes.tvdw.TVDW.decide", "schemes.ics_avoid.ICSAvoid.reset", "proofs.reference.ReferenceChecker.check",
                 "safety.certify.Certificate.t_stop", "safety.certify.Certificate.from_json",
                 "safety.maneuvers.BrakingManeuvers.brake_control"):
        assert name in api, name
    assert not any(".add_note" in n or ".with_traceback" in n for n in api)


def test_every_public_name_has_a_docstring():
    # the object's own __doc__ (inspect.getdoc would inherit an overridden method's docstring)
    missing = sorted(name for name, obj in _public_api().items() if not (obj.__doc__ or "").strip())
    assert not missing, missing
