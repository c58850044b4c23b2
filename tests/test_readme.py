"""The README's examples run as written."""

import re
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"


def _blocks():
    """The python blocks, each padded with blank lines to its place in README.md, so that line
    numbers (tracebacks, and the source Hypothesis reads back for a test) are the file's own."""
    text = README.read_text()
    return ["\n" * text[: m.start(1)].count("\n") + m.group(1)
            for m in re.finditer(r"```python\n(.*?)```", text, flags=re.S)]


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
