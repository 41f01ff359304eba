"""The compute device of a run's networks (``--device``): where PPO, BC and the reward ensemble train.

``auto`` takes the first CUDA device where torch sees one and the CPU elsewhere; ``cpu``, ``cuda`` and ``cuda:N``
name one. The device says where a stage computes, not what it computes: it enters no fingerprint (a run folder
made on a CPU is gone on with, or skipped, on a GPU machine and the other way round; the same seed gives other
numbers on another device, as on another CPU), and every saved network is moved to the CPU before it is written
(safetensors), so that it loads on any machine. The device a stage ran on is in its marker's stack record
(``device``: ``cpu``, or ``cuda:0 (NVIDIA H100 ...)``; :meth:`lerp.pipeline.stage.StageContext.device`).

:func:`check_device` reads the name alone (no torch: the config is checked without it, and a run folder made on a
GPU reads back on a machine without one); :func:`select_device` refuses a CUDA device this machine lacks.
"""

from __future__ import annotations

import re
from typing import TYPE_CHECKING

from lerp.errors import LerpError

if TYPE_CHECKING:
    import torch

DEVICE_CHOICES = "auto, cpu, cuda or cuda:N"
_NAME = re.compile(r"auto|cpu|cuda(:\d+)?")


def check_device(name: str) -> None:
    """Refuse a device name that is none of :data:`DEVICE_CHOICES` (whether this machine has it is
    :func:`select_device`'s question)."""
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise LerpError(f"unknown device {name!r}; choose {DEVICE_CHOICES}")


def select_device(name: str) -> torch.device:
    """The torch device ``name`` means on this machine: ``auto`` is ``cuda:0`` where torch sees a CUDA device and
    ``cpu`` elsewhere; ``cuda`` is ``cuda:0``. A CUDA device this machine lacks is a :class:`LerpError`."""
    import torch

    check_device(name)
    if name == "cpu" or (name == "auto" and not torch.cuda.is_available()):
        return torch.device("cpu")
    index = int(name.partition(":")[2] or 0)
    if not torch.cuda.is_available():
        raise LerpError(f"--device {name}: torch sees no CUDA device on this machine (torch {torch.__version__}); "
                        "give --device cpu or auto")
    if index >= torch.cuda.device_count():
        raise LerpError(f"--device {name}: this machine has {torch.cuda.device_count()} CUDA device(s), "
                        f"cuda:0 to cuda:{torch.cuda.device_count() - 1}")
    return torch.device("cuda", index)


def describe_device(device: torch.device) -> str:
    """The device as a stage's stack record keeps it: ``cpu``, or ``cuda:N (the GPU's name)``."""
    if device.type != "cuda":
        return device.type
    import torch

    index = 0 if device.index is None else device.index
    return f"cuda:{index} ({torch.cuda.get_device_name(index)})"


__all__ = ["DEVICE_CHOICES", "check_device", "describe_device", "select_device"]
