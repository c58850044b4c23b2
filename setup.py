"""The install's build step, beside pyproject.toml (which holds all the metadata).

An editable install (``pip install -e .``, the README's set-up) also compiles the numba kernels
into numba's cache, so that a fresh environment's first check and first decision load them
instead of compiling them (12-16 s on 2 cores; docs/choices.md, "The first call"): after the usual
build, ``python -m schemes.precompile`` runs from the source tree with the build environment's
numba (numba and numpy are build requirements, which pip installs there from the same index as
the rest). Numba keys its cache by each source file (its content in numba 0.68, its modification
time and size before), its version, the bytecode and the CPU: a cache that does not match
(another numba at run time, an edited file, another machine) is ignored and the kernels compile
on first use as before. The step compiles the very files the install points to and saves time
only; any failure in it is reported (``pip install -v`` shows it) and skipped, never fatal.

The step first deletes the tree's numba cache files (:func:`clear_caches`), so reinstalling after
a ``git pull`` that changed a kernel rebuilds a cache that matches every file (numba alone would
keep a cached caller of an edited kernel from another file). A regular (non-editable) install
copies the sources into site-packages, where this cache would not be found; run
``python -m schemes.precompile`` once after installing. ``ICS_SAFETY_PRECOMPILE=0`` skips the step.
"""

import os
import subprocess
import sys
import time

from setuptools import setup
from setuptools.command.build_py import build_py


#: the packages whose numba kernels are cached beside their sources
KERNEL_PACKAGES = ("safety", "schemes", "benchmarks")


def clear_caches(root: str) -> int:
    """Delete the numba cache files (``*.nbi``, ``*.nbc``) in the ``__pycache__`` folders of
    :data:`KERNEL_PACKAGES` under ``root``; returns how many. Numba checks each cached kernel against
    its own source file only, not against the kernels of other files that it calls and has compiled
    in: rebuilding from an empty cache is what makes the whole cache match the tree."""
    n = 0
    for pkg in KERNEL_PACKAGES:
        folder = os.path.join(root, pkg, "__pycache__")
        if not os.path.isdir(folder):
            continue
        for name in os.listdir(folder):
            if name.endswith((".nbi", ".nbc")):
                try:
                    os.remove(os.path.join(folder, name))
                    n += 1
                except OSError:
                    pass
    return n


class BuildPyPrecompiled(build_py):
    """``build_py``, then (editable installs only) the kernels compiled into the source tree's cache."""

    def run(self) -> None:
        super().run()
        if not getattr(self, "editable_mode", False) or os.environ.get("ICS_SAFETY_PRECOMPILE", "1") == "0":
            return
        root = os.path.dirname(os.path.abspath(__file__))
        clear_caches(root)            # a reinstall after a pull rebuilds every kernel from this tree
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
