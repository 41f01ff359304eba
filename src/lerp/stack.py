"""The stack record: the versions of Python, of the packages and of the processor that made a result.

Every finished stage's marker (:mod:`lerp.pipeline.runs`) and every learner snapshot
(:mod:`lerp.algorithms.snapshot`) keeps :func:`stack_versions`: the same seed on another stack gives other
numbers, and a result says which stack made it. A stage's marker adds ``device``, the device its networks
trained on (``cpu``, or ``cuda:0 (NVIDIA H100 ...)``: :mod:`lerp.devices`).
"""

from __future__ import annotations

import functools
import platform
from contextlib import suppress
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

STACK_PACKAGES = ("lerp", "numpy", "torch", "gymnasium", "mujoco", "stable-baselines3", "ale-py")
"""The distributions whose versions decide a stage's numbers (a MuJoCo or SB3 release changes the episodes)."""


@functools.cache
def stack_versions() -> dict[str, str]:
    """Python's version and those of :data:`STACK_PACKAGES` that are installed, as each stage's marker keeps
    them: the same seed on another stack gives other numbers, and a result says which stack made it.

    ``cpu`` is part of the stack too: the machine, the vector instructions torch's kernels use (AVX2, AVX512)
    and the processor's name. The same code and packages on an AVX2 and an AVX-512 machine sum in other
    orders, and a seed's PPO run, which amplifies the last bit, then takes another course (seen here)."""
    import torch  # here: a run folder's own module, which imports this one, needs no torch until a stage ends

    out = {"python": platform.python_version()}
    for name in STACK_PACKAGES:
        with suppress(PackageNotFoundError):
            out[name] = version(name)
    out["cpu"] = ", ".join(p for p in (platform.machine(), torch.backends.cpu.get_cpu_capability(), _cpu_name()) if p)
    return out


def _cpu_name() -> str:
    """The processor's model name (Linux's /proc/cpuinfo; else what :mod:`platform` knows)."""
    with suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    return platform.processor()
