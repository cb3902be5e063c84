"""Pytest plugin (``-p tests.cpu_dispatch``, loaded before numpy): one numpy dispatch class.

numpy picks SIMD kernels at import by the CPU: on AVX-512 machines (``X86_V4`` and up)
its float64 ``sin``/``cos``/``exp`` come from SVML and differ from glibc's in the last
ulp, which moves a controller's decision at a cell boundary now and then, and so the
behaviour pins (``tests/test_behaviour_pins.py``) would hold on one CPU class only.
Disabling the AVX-512 targets before numpy loads gives every x86-64 machine with AVX2
the same kernels (glibc's functions); the variable is inherited by every subprocess the
tests start (bench workers, examples). A user who wants bit-equal runs across machines
sets the same variable (see the docs' determinism note).
"""

from __future__ import annotations

import os
import sys
import warnings

AVX512_TARGETS = "X86_V4 AVX512_ICL AVX512_SPR"

if "numpy" in sys.modules:  # pragma: no cover - only when a plugin imported numpy first
    warnings.warn(
        "tests.cpu_dispatch: numpy was imported before NPY_DISABLE_CPU_FEATURES could be "
        "set; the behaviour pins may not hold on AVX-512 machines",
        stacklevel=1,
    )
os.environ.setdefault("NPY_DISABLE_CPU_FEATURES", AVX512_TARGETS)
