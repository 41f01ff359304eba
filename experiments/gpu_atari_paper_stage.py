"""The demonstrator's PPO of an Atari game at the paper preset, for a bounded number of steps, on a GPU if present.

    python -m experiments.gpu_atari_paper_stage [--task ALE/KungFuMaster-v5] [--steps 65536] [--device auto]
        [--threads 1] [--out FILE.json]

Not run in this repository: its machines have no GPU, so no result of it is kept under results/. On a machine with
one it prints the device PPO trained on (``--device``, :mod:`lerp.devices`: auto is the first CUDA device where
torch sees one) and the agent steps per second of the demonstrator stage's PPO at the task's paper preset (the
Atari presets' PPO: 8 environments x 128 steps, the Nature CNN, ``--ppo-precision auto``), without the stage's
checkpoints; the seconds include building the environments and starting CUDA. ``--device cpu`` on the same machine
gives the number to compare it with. ``--out`` also writes the numbers, the PPO settings and the stack as JSON.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path
from typing import Any

from lerp.algorithms.ppo import train_ppo
from lerp.config import resolve, to_dict
from lerp.devices import describe_device, select_device
from lerp.errors import LerpError
from lerp.pipeline.stage import stage_seed
from lerp.stack import stack_versions


def measure(task: str, steps: int, device_name: str, threads: int) -> dict[str, Any]:
    """PPO of the demonstrator stage of ``task`` at the paper preset for ``steps`` steps on ``device_name``."""
    cfg = resolve(task, "paper", threads=threads, device=device_name)
    device = select_device(cfg.device)
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        ppo, _, _ = train_ppo(cfg.task, cfg.ppo, steps, stage_seed(cfg.seed, "demonstrator"), Path(folder),
                              threads=cfg.threads, desc="demonstrator", device=device)
        seconds = time.perf_counter() - start
    done = int(ppo.num_timesteps)
    return {"task": cfg.task, "preset": "paper", "stage": "demonstrator (PPO only)", "device": describe_device(device),
            "steps": done, "seconds": round(seconds, 2), "steps_per_second": round(done / seconds, 1),
            "threads": cfg.threads, "ppo": to_dict(cfg.ppo), "stack": stack_versions()}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m experiments.gpu_atari_paper_stage", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="ALE/KungFuMaster-v5")
    ap.add_argument("--steps", type=int, default=65_536, help="PPO steps (64 rollouts of 8 x 128)")
    ap.add_argument("--device", default="auto", help="auto, cpu, cuda or cuda:N")
    ap.add_argument("--threads", type=int, default=1, help="torch threads")
    ap.add_argument("--out", type=Path, default=None, help="also write the numbers here (JSON)")
    args = ap.parse_args(argv)
    try:
        result = measure(args.task, args.steps, args.device, args.threads)
    except LerpError as exc:  # a device this machine lacks, an unknown task: one line
        ap.error(str(exc))
    print(f"{result['task']} paper preset, {result['stage']}: {result['steps']} steps in {result['seconds']} s, "
          f"{result['steps_per_second']} steps/s on {result['device']}")
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
