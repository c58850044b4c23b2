"""The README's examples run as written."""

import re
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"


def _blocks():
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_readme_has_examples():
    assert len(_blocks()) >= 2


def test_readme_examples_run(capsys):
    for code in _blocks():
        ns: dict = {"__name__": "readme"}
        exec(compile(code, str(README), "exec"), ns)
        for name, obj in list(ns.items()):
            if name.startswith("test_") and callable(obj):
                obj()
    assert "Verdict" in capsys.readouterr().out
