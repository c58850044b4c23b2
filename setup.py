"""The install's build step, beside pyproject.toml (which holds all the metadata).

An editable install (``pip install -e .``, the README's set-up) also compiles the numba kernels
into numba's cache, so that a fresh environment's first check and first decision load them
instead of compiling them (~16 s on 2 cores; docs/choices.md, "The first call"): after the usual
build, ``python -m schemes.precompile`` runs from the source tree with the build environment's
numba. Numba keys its cache by the source files' modification times and sizes, its version,
the bytecode and the CPU, so a cache that does not match (another numba at run time, an edited
file, another machine) is ignored and the kernels compile on first use as before: this step
compiles the very files the install points to, and saves time only. It cannot fail the install
either: any failure is reported and skipped. A regular (non-editable) install copies the sources
into site-packages, where this cache would not match; run ``python -m schemes.precompile`` once
after installing. ``ICS_SAFETY_PRECOMPILE=0`` skips the step.
"""

import os
import subprocess
import sys
import time

from setuptools import setup
from setuptools.command.build_py import build_py


class BuildPyPrecompiled(build_py):
    """``build_py``, then (editable installs only) the kernels compiled into the source tree's cache."""

    def run(self) -> None:
        super().run()
        if not getattr(self, "editable_mode", False) or os.environ.get("ICS_SAFETY_PRECOMPILE", "1") == "0":
            return
        root = os.path.dirname(os.path.abspath(__file__))
        t0 = time.perf_counter()
        try:
            p = subprocess.run([sys.executable, "-m", "schemes.precompile"], cwd=root, capture_output=True,
                               text=True, timeout=1800)
        except (OSError, subprocess.SubprocessError) as e:
            print(f"ics-safety: the numba kernels were not precompiled ({e}); they compile on first use",
                  file=sys.stderr)
            return
        if p.returncode != 0:
            tail = (p.stderr or p.stdout).strip().splitlines()[-1:] or ["no output"]
            print(f"ics-safety: the numba kernels were not precompiled (exit {p.returncode}: {tail[0]}); "
                  "they compile on first use", file=sys.stderr)
            return
        print(f"ics-safety: numba kernels compiled into the cache in {time.perf_counter() - t0:.0f} s",
              file=sys.stderr)


if __name__ == "__main__":      # setuptools' build backend runs this file as __main__ (tests import the class)
    setup(cmdclass={"build_py": BuildPyPrecompiled})
