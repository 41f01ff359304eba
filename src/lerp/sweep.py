"""``lerp sweep``: a grid of runs (tasks x methods x seeds) on Ray, resumable, with shared stages made once.

Layout of a sweep folder::

    SWEEP/sweep.json                     the grid and each run's status (done, failed with its error line)
    SWEEP/shared/<task>-<seed>/          the stages every method of a (task, seed) reads, demonstrator to
                                         pairs, made once (``lerp run --until pairs``)
    SWEEP/runs/<task>-<method>-<seed>/   one run folder per cell, copying the shared stages (``--reuse``)
    SWEEP/logs/<name>.log                each run's output

Each run is a Ray task declaring the CPUs it needs (``--cpus-per-run``; a GPU too once a task family asks
for one), and runs ``lerp run`` in a subprocess so that a failing run cannot take its worker down. By
default an embedded local Ray sized to this machine runs the grid (two runs at a time on two cores);
``--address`` names a running cluster. A cell's runs wait for their (task, seed)'s shared stages.

Rerunning the same command skips finished runs, resumes interrupted ones from their last finished stage
(the run folders do that), and lists failed runs with their one-line error; ``--retry-failed`` runs them
again.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lerp.errors import LerpError
from lerp.io import read_json, write_json


@dataclass(frozen=True)
class Cell:
    """One run of the grid (or the shared stages of a task and seed, with ``method=None``)."""

    task: str
    method: str | None
    seed: int

    @property
    def name(self) -> str:
        return f"{self.task.replace('/', '_')}-{self.method or 'shared'}-{self.seed}"


@dataclass(frozen=True)
class SweepSpec:
    tasks: tuple[str, ...]
    methods: tuple[str, ...]
    seeds: tuple[int, ...]
    preset: str = "quick"
    options: tuple[str, ...] = ()
    """Further ``lerp run`` options given to every run (e.g. ``--rl-steps 1e6``)."""

    def cells(self) -> list[Cell]:
        return [Cell(t, m, s) for t in self.tasks for s in self.seeds for m in self.methods]


def parse_seeds(text: str) -> tuple[int, ...]:
    """``0-8`` or ``0,3,5`` or ``0-2,7``."""
    out: list[int] = []
    try:
        for part in text.split(","):
            part = part.strip()
            if "-" in part:
                lo, hi = part.split("-", 1)
                out += range(int(lo), int(hi) + 1)
            elif part:
                out.append(int(part))
    except ValueError:
        raise LerpError(f"--seeds {text!r}: give seeds as 0-8, 0,3,5 or 0-2,7") from None
    if not out:
        raise LerpError("--seeds names no seed")
    return tuple(dict.fromkeys(out))


def validate(spec: SweepSpec) -> None:
    """Every cell's config resolves (tasks, methods, preset and options checked before anything starts)."""
    from lerp.cli import build_parser, config_from_args

    parser = build_parser()
    for task in spec.tasks:
        for method in spec.methods:
            try:
                args = parser.parse_args(["run", "--task", task, "--method", method, "--preset", spec.preset,
                                          *spec.options])
            except LerpError as exc:  # the parser's own refusal, naming the option or value
                raise LerpError(f"--set {' '.join(spec.options)}: {exc}") from None
            config_from_args(args)


def paths(root: Path, cell: Cell) -> tuple[Path, Path]:
    """The run folder and the log of a cell."""
    folder = root / ("shared" if cell.method is None else "runs") / (
        f"{cell.task.replace('/', '_')}-{cell.seed}" if cell.method is None else cell.name)
    return folder, root / "logs" / f"{cell.name}.log"


SHARED_UNTIL = "pairs"
"""The last stage every method of a (task, seed) shares: the shared folder is made up to it."""
SHARED_METHOD = "lerp"
"""The method whose run makes the shared folder (its stages up to SHARED_UNTIL read no setting of a method,
so every method of the grid, preference or not, copies them with ``--reuse``; GIRIL takes those it has)."""


def command(root: Path, spec: SweepSpec, cell: Cell, threads: int) -> list[str]:
    out, _ = paths(root, cell)
    base = [sys.executable, "-m", "lerp.cli", "run", "--task", cell.task, "--preset", spec.preset,
            "--seed", str(cell.seed), "--out", str(out), "--threads", str(threads), *spec.options]
    if cell.method is None:
        # the stages before the reward are the same for every preference method: make them once
        return [*base, "--method", SHARED_METHOD, "--until", SHARED_UNTIL]
    return [*base, "--method", cell.method, "--reuse", str(paths(root, reuse_from(spec, cell))[0])]


def reuse_from(spec: SweepSpec, cell: Cell) -> Cell:
    """The cell whose folder a method's run copies finished stages from: the (task, seed)'s shared stages, or
    the run of the method it builds on (``Method.builds_on``) where that method is in the grid too."""
    from lerp.methods import get_method

    base = get_method(cell.method).builds_on if cell.method else None
    if base is not None and base in spec.methods:
        return Cell(cell.task, base, cell.seed)
    return Cell(cell.task, None, cell.seed)


def _error_line(log: Path) -> str:
    try:
        lines = log.read_text(errors="replace").splitlines()
    except OSError:
        return "no log"
    errors = [ln for ln in lines if ln.startswith("lerp: error:")]
    if errors:
        return errors[-1]
    tail = [ln for ln in lines if ln.strip()]
    return tail[-1][:300] if tail else "failed without output"


def _die_with_parent() -> None:
    """In the child: be killed when the Ray worker that started it dies (Linux), so that no orphaned run
    keeps a run folder's lock after the sweep is stopped."""
    try:
        import ctypes
        import signal

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def execute(cmd: list[str], log: str, after: Any = None) -> dict[str, Any]:
    """Run one ``lerp run`` command with its output in ``log``; ``after`` is the result of the run it copies
    stages from (the shared stages, or the run of the method it builds on)."""
    if after is not None and not after["ok"]:
        return {"ok": False, "error": f"the run it builds on failed: {after['error']}"}
    Path(log).parent.mkdir(parents=True, exist_ok=True)
    start = time.time()
    with open(log, "a") as f:
        f.write(f"\n$ {' '.join(cmd)}\n")
        f.flush()
        rc = subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT, env={**os.environ, "PYTHONUNBUFFERED": "1"},
                            preexec_fn=_die_with_parent if sys.platform == "linux" else None).returncode
    return {"ok": rc == 0, "error": None if rc == 0 else _error_line(Path(log)), "seconds": time.time() - start}


def is_finished(folder: Path, method: str, shared: bool = False) -> bool:
    """All stages of the method (up to SHARED_UNTIL for a shared folder) have their marker and the report is
    written. Their files' checksums are checked when a run reads them, not here."""
    from lerp.methods import get_method

    stages = get_method(method).stages
    if shared:
        stages = stages[:stages.index(SHARED_UNTIL) + 1]
    return (folder / "report.json").exists() and all((folder / s / "DONE").exists() for s in stages)


def running_stage(folder: Path) -> str | None:
    partial = sorted(folder.glob(".*.partial"))
    return partial[0].name[1:].removesuffix(".partial") if partial else None


def run_sweep(root: Path, spec: SweepSpec, address: str | None = None, cpus_per_run: int = 1,
              retry_failed: bool = False, num_cpus: int | None = None, interval: float = 30.0) -> dict[str, Any]:
    """Run (or resume) the grid and return the status of every cell."""
    import ray

    validate(spec)
    root.mkdir(parents=True, exist_ok=True)
    state_path = root / "sweep.json"
    state: dict[str, Any] = read_json(state_path) if state_path.exists() else {}
    status: dict[str, dict[str, Any]] = state.get("status", {})
    state = {"spec": dataclasses.asdict(spec), "status": status}
    write_json(state_path, state)

    cells = spec.cells()
    todo = [c for c in cells if c.method is not None and not is_finished(paths(root, c)[0], c.method)]
    for c in cells:
        if c not in todo:
            status[c.name] = {"status": "done"}
    failed_before = [c for c in todo if status.get(c.name, {}).get("status") == "failed"]
    if not retry_failed:
        todo = [c for c in todo if c not in failed_before]
    if not todo:
        write_json(state_path, state)
        _print_status(cells, status, root, {})
        return status

    if address is None:
        ray.init(num_cpus=num_cpus or os.cpu_count() or 1, include_dashboard=False, log_to_driver=False,
                 configure_logging=False)
    else:
        ray.init(address=address, log_to_driver=False, configure_logging=False)
    try:
        remote = ray.remote(num_cpus=cpus_per_run)(execute)
        shared: dict[tuple[str, int], Any] = {}
        refs: dict[Any, Cell] = {}
        made: dict[Cell, Any] = {}
        for c in sorted(todo, key=lambda c: reuse_from(spec, c).method is not None):  # builds_on runs last
            key = (c.task, c.seed)
            if key not in shared:
                s = Cell(c.task, None, c.seed)
                if is_finished(paths(root, s)[0], SHARED_METHOD, shared=True):
                    shared[key] = None
                else:
                    shared[key] = remote.remote(command(root, spec, s, cpus_per_run), str(paths(root, s)[1]))
                    refs[shared[key]] = s
            after = made.get(reuse_from(spec, c), shared[key])  # the run it builds on, if that one is running
            ref = remote.remote(command(root, spec, c, cpus_per_run), str(paths(root, c)[1]), after)
            refs[ref] = c
            made[c] = ref
            status[c.name] = {"status": "pending"}
        write_json(state_path, state)
        pending = list(refs)
        last = 0.0
        while pending:
            ready, pending = ray.wait(pending, num_returns=1, timeout=min(interval, 5.0))
            for ref in ready:
                cell = refs[ref]
                result = ray.get(ref)
                status[cell.name] = ({"status": "done", "seconds": round(result.get("seconds", 0), 1)}
                                     if result["ok"] else {"status": "failed", "error": result["error"]})
                write_json(state_path, state)
            if time.time() - last >= interval or not pending:
                last = time.time()
                _print_status(cells, status, root, {refs[r]: None for r in pending})
    finally:
        ray.shutdown()
    return status


def _print_status(cells: list[Cell], status: dict[str, dict[str, Any]], root: Path, pending: dict[Cell, None]
                  ) -> None:
    done = sum(status.get(c.name, {}).get("status") == "done" for c in cells)
    failed = [c for c in cells if status.get(c.name, {}).get("status") == "failed"]
    running = [(c, running_stage(paths(root, c)[0])) for c in pending]  # shared stages too
    running = [(c, s) for c, s in running if s]
    line = f"sweep: {done}/{len(cells)} done, {len(running)} running, {len(failed)} failed"
    if running:
        line += "; " + ", ".join(f"{c.name} ({s})" for c, s in running)
    print(f"[lerp {time.strftime('%H:%M:%S')}] {line}", flush=True)
    for c in failed:
        print(f"  failed: {c.name}: {status[c.name].get('error')}", flush=True)
