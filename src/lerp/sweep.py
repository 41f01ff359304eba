"""``lerp sweep``: a grid of runs (tasks x methods x seeds) on Ray, resumable, with shared stages made once.

Layout of a sweep folder::

    SWEEP/sweep.json                     the grid and each run's status (done, failed with its error line)
    SWEEP/shared/<task>-<seed>/          the stages every method of a (task, seed) reads, demonstrator to
                                         pairs, made once (``lerp run --until pairs``)
    SWEEP/runs/<task>-<method>-<seed>/   one run folder per cell, copying the shared stages (``--reuse``)
    SWEEP/logs/<name>.log                each run's output

Each run is a Ray task declaring the CPUs it needs (``--cpus-per-run``; a GPU too once a task family asks
for one), and runs ``lerp run`` in a subprocess so that a failing run cannot take its worker down. By
default an embedded local Ray of its own, sized to this machine, runs the grid (two runs at a time on two
cores), whatever Ray cluster runs on the machine too; ``--address`` names a running cluster, checked to answer
before anything starts. A cell's runs wait for their (task, seed)'s shared stages.

A run whose worker or node is lost (a machine going down, its ``lerp run`` SIGKILLed) is run again by
Ray on another worker (:data:`RETRIES` times at most), and goes on from its run folder's last finished stage
(the demonstrator and the learner from their snapshot): the folder's lock dies with the process that held it, and
the new attempt waits for it (``--wait``) where a lost machine's lock outlives it on a shared file system for a
while.

Rerunning the same command skips finished runs, resumes interrupted ones from their last finished stage
(the run folders do that), and lists failed runs with their one-line error; ``--retry-failed`` runs them
again. :func:`plan` (``--plan``) says what a grid still needs, in CPU-hours, without starting anything.
A folder whose finished stages were made with other settings than the sweep's preset and options give now (a
preset changed since) is listed as stale, by ``--plan`` and by the sweep; ``--remake-stale`` moves it to
``SWEEP/stale/`` and makes it again.
"""

from __future__ import annotations

import dataclasses
import os
import shlex
import signal
import socket
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lerp.errors import LerpError
from lerp.io import read_json, write_json
from lerp.progress import log
from lerp.seeds import format_seeds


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


def validate(spec: SweepSpec) -> None:
    """Every cell's config resolves (tasks, methods, preset and options checked before anything starts)."""
    from lerp.options import build_parser, config_from_args

    parser = build_parser()
    for task in spec.tasks:
        for method in spec.methods:
            try:
                args = parser.parse_args(cell_args(spec, Cell(task, method, 0)))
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


def shared_method() -> str:
    """The method whose run makes the shared folder (``Method.makes_shared_folder``: its stages up to
    SHARED_UNTIL read no setting of a method, so every method of the grid, preference or not, copies them with
    ``--reuse``; GIRIL takes those it has)."""
    from lerp.pipeline.method import shared_folder_method

    return shared_folder_method().name


def command(root: Path, spec: SweepSpec, cell: Cell, threads: int) -> list[str]:
    out, _ = paths(root, cell)
    base = [sys.executable, "-m", "lerp.cli", "run", "--task", cell.task, "--preset", spec.preset,
            "--seed", str(cell.seed), "--out", str(out), "--threads", str(threads), "--wait", *spec.options]
    if cell.method is None:
        # the stages before the reward are the same for every preference method: make them once
        return [*base, "--method", shared_method(), "--until", SHARED_UNTIL]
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
    tail = [ln for ln in lines if ln.strip() and not ln.startswith(ATTEMPT)]
    return tail[-1][:300] if tail else "failed without output"


def _die_with_parent() -> None:
    """In the child: be killed when the Ray worker that started it dies (Linux), so that no orphaned run
    keeps a run folder's lock after the sweep is stopped."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


RETRIES = 3
"""How many times Ray runs a run again whose worker or node was lost, or whose ``lerp run`` was SIGKILLed;
each attempt goes on from the run folder's last finished stage. A run that fails with an error is not run
again (``--retry-failed`` does that)."""

ATTEMPT = "# lerp sweep attempt"
"""The line each attempt of a run writes to its log first: the sweep's token, the node, host and pid."""


class RunKilled(RuntimeError):
    """A run's ``lerp run`` was SIGKILLed while its worker lives on (the OOM killer, a kill -9): Ray runs it
    again, up to :data:`RETRIES` times, as it does a run whose worker or node was lost."""


def _node_id() -> str:
    try:
        import ray

        return str(ray.get_runtime_context().get_node_id())
    except Exception:  # not in a Ray worker
        return "-"


def execute(cmd: list[str], log: str, after: Any = None, token: str = "") -> dict[str, Any]:
    """Run one ``lerp run`` command with its output in ``log``; ``after`` is the result of the run it copies
    stages from (the shared stages, or the run of the method it builds on). ``token`` names the sweep command
    that runs it: the attempts of the run under one command are counted from the log (an attempt on a lost
    node leaves its line there too). A SIGKILLed ``lerp run`` raises :class:`RunKilled`."""
    if after is not None and not after["ok"]:
        return {"ok": False, "error": f"the run it builds on failed: {after['error']}"}
    Path(log).parent.mkdir(parents=True, exist_ok=True)
    start = time.time()
    with open(log, "a") as f:
        f.write(f"\n{ATTEMPT} {token} node {_node_id()} host {socket.gethostname()} pid {os.getpid()} "
                f"at {time.strftime('%Y-%m-%dT%H:%M:%S')}\n$ {' '.join(cmd)}\n")
        f.flush()
        rc = subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT, env={**os.environ, "PYTHONUNBUFFERED": "1"},
                            preexec_fn=_die_with_parent if sys.platform == "linux" else None).returncode
    if rc == -signal.SIGKILL:  # not SIGINT or SIGTERM: a stop of the sweep itself is no loss to make good
        raise RunKilled("lerp run was killed (SIGKILL)")
    return {"ok": rc == 0, "error": None if rc == 0 else _error_line(Path(log)) if rc > 0 else
            f"lerp run was stopped by {signal.Signals(-rc).name if -rc in signal.valid_signals() else -rc}",
            "seconds": time.time() - start,
            "attempts": len(attempts(Path(log), token)) if token else 1}


def attempts(log: Path, token: str) -> list[dict[str, str]]:
    """The attempts a sweep command (its ``token``) made of a run, read from the run's log: node, host, pid."""
    try:
        lines = log.read_text(errors="replace").splitlines()
    except OSError:
        return []
    out = []
    for line in lines:
        words = line.split()
        if line.startswith(f"{ATTEMPT} {token} ") and len(words) >= 13:  # ATTEMPT is 4 words
            out.append({"node": words[6], "host": words[8], "pid": words[10]})
    return out


def is_finished(folder: Path, method: str, shared: bool = False) -> bool:
    """All stages of the method (up to SHARED_UNTIL for a shared folder) have their marker and the report is
    written. Their files' checksums are checked when a run reads them, not here."""
    from lerp.methods import get_method

    stages = get_method(method).stages
    if shared:
        stages = stages[:stages.index(SHARED_UNTIL) + 1]
    return (folder / "report.json").exists() and all((folder / s / "DONE").exists() for s in stages)


def cell_args(spec: SweepSpec, cell: Cell) -> list[str]:
    """The ``lerp run`` arguments a fresh run of the cell resolves its config from (a shared cell: with
    :func:`shared_method`), without its folder."""
    method = shared_method() if cell.method is None else cell.method
    return ["run", "--task", cell.task, "--method", method, "--preset", spec.preset, "--seed", str(cell.seed),
            *spec.options]


def cell_config(spec: SweepSpec, cell: Cell) -> Any:
    """The config a fresh run of the cell gets from the sweep's preset and options, whatever its folder holds."""
    from lerp.options import build_parser, config_from_args

    return config_from_args(build_parser().parse_args(cell_args(spec, cell)))[0]


def stale(root: Path, spec: SweepSpec, cell: Cell) -> dict[str, str]:
    """The finished stages of the cell's folder made with other settings than the sweep's preset and options
    give now (a preset changed since the folder was made), each with what differs (:func:`changed_stages`).

    ``lerp run`` on such a folder goes on with the settings saved in it, and the methods' runs do not copy a
    stale shared folder's stages (their fingerprints differ) but make them again themselves; ``--remake-stale``
    moves the folder aside (:func:`set_aside`) and makes it again."""

    return changed_in(paths(root, cell)[0], spec, cell)


def changed_in(folder: Path, spec: SweepSpec, cell: Cell) -> dict[str, str]:
    """:func:`stale` for the cell's stages in ``folder``."""
    from lerp.methods import get_method
    from lerp.pipeline.registry import get_stage
    from lerp.pipeline.stage import changed_stages

    if not (folder / "config.json").exists():
        return {}
    names = shared_stages() if cell.method is None else get_method(cell.method).stages
    return changed_stages(folder, cell_config(spec, cell), [get_stage(n) for n in names])


def set_aside(root: Path, cell: Cell) -> Path:
    """Move the cell's folder to ``SWEEP/stale/<name>-<time>`` (kept, never deleted) so that the sweep makes it
    again; returns where it went."""
    folder = paths(root, cell)[0]
    dest = root / "stale" / f"{folder.name}-{time.strftime('%Y%m%dT%H%M%S')}"
    dest.parent.mkdir(parents=True, exist_ok=True)
    folder.rename(dest)
    return dest


def _change_line(changed: dict[str, str]) -> str:
    """The first changed stage with what differs, and how many stages after it changed with it."""
    first = next(iter(changed))
    more = len(changed) - 1
    return f"{first}: {changed[first]}" + (f" (and {more} stage{'s' * (more > 1)} built on it)" if more else "")


def running_stage(folder: Path) -> str | None:
    partial = sorted(folder.glob(".*.partial"))
    return partial[0].name[1:].removesuffix(".partial") if partial else None


def check_address(address: str, timeout: float = 5.0) -> str:
    """The cluster address ``ray.init`` is given for ``--address``, once its head answers, or a
    :class:`LerpError` naming the address. ``auto`` is ``RAY_ADDRESS``, else the cluster of the last ``ray
    start`` on this machine (its address file), and nothing else: Ray's own ``auto`` falls back to any Ray
    process it finds on the machine, another user's embedded sweep included. A TCP connect to the head's port,
    ``timeout`` seconds at most, stands for Ray's own attempts, which go on for minutes where nothing listens."""
    from ray._private.services import canonicalize_bootstrap_address
    from ray._private.utils import read_ray_address

    local = "leave --address out for a local Ray of this command's own"
    target = address
    if address == "auto":
        target = os.environ.get("RAY_ADDRESS") or read_ray_address() or ""
        if not target:
            raise LerpError(f"--address auto: no Ray cluster started with `ray start` on this machine (and no "
                            f"RAY_ADDRESS); start one with `ray start --head`, give its HOST:PORT, or {local}")
    if "://" in target:  # ray://HOST:PORT, Ray Client: ray.init takes it as it is
        hostport, resolved = target.split("://", 1)[1].split("/", 1)[0], target
    else:
        try:
            hostport = resolved = canonicalize_bootstrap_address(target) or ""
        except ValueError as exc:
            raise LerpError(f"--address {address}: {exc} (give HOST:PORT, e.g. 10.0.0.1:6379)") from None
    host, _, port = hostport.rpartition(":")
    if not host or not port.isdigit():
        raise LerpError(f"--address {address}: give HOST:PORT, e.g. 10.0.0.1:6379")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as exc:
        reason = "no answer" if isinstance(exc, TimeoutError) else (exc.strerror or str(exc)).lower()
        where = (f" at {hostport} (from {'RAY_ADDRESS' if os.environ.get('RAY_ADDRESS') else 'the last `ray start`'})"
                 if address == "auto" else " there")
        raise LerpError(f"--address {address}: no Ray cluster answers{where} ({reason} within "
                        f"{timeout:.0f} s); check the head node's address (`ray start --head` prints it), or "
                        f"{local}") from None
    return resolved


def connect(address: str | None, num_cpus: int | None = None) -> None:
    """``ray.init``: without ``address`` an embedded local Ray of this command's own, sized to ``num_cpus`` (this
    machine's CPUs), whatever cluster runs on the machine (``address="local"``: a plain ``ray.init()`` would
    join the cluster of ``RAY_ADDRESS`` or of the last ``ray start`` here, and refuse ``num_cpus`` there);
    with one, the cluster there, once :func:`check_address` has it answer."""
    import ray

    if address is None or address == "local":
        ray.init(address="local", num_cpus=num_cpus or os.cpu_count() or 1, include_dashboard=False,
                 log_to_driver=False, configure_logging=False)
    else:
        ray.init(address=check_address(address), log_to_driver=False, configure_logging=False)


def _ray_error(exc: BaseException) -> str:
    """One line for a Ray error (a run lost on every attempt, a worker that crashed)."""
    cause = getattr(exc, "cause", None)
    err = cause if isinstance(cause, BaseException) else exc
    text = str(err).strip().splitlines()
    return f"{type(err).__name__}: {text[0] if text else ''}"[:300]


def _alive_nodes() -> dict[str, str]:
    import ray

    try:
        return {n["NodeID"]: str(n.get("NodeManagerAddress", "?")) for n in ray.nodes() if n.get("Alive")}
    except Exception:  # the head is gone: ray.wait and ray.get say so
        return {}


def remote_execute(cpus_per_run: int) -> Any:
    """:func:`execute` as a Ray task declaring its CPUs, run again (:data:`RETRIES`) where its worker or node is
    lost or its ``lerp run`` SIGKILLed (:class:`RunKilled`), not where the run fails with an error."""
    import ray

    return ray.remote(num_cpus=cpus_per_run, max_retries=RETRIES,  # type: ignore[call-overload]
                      retry_exceptions=[RunKilled])(execute)  # Ray takes a list of exceptions; its stub says bool


def run_sweep(root: Path, spec: SweepSpec, address: str | None = None, cpus_per_run: int = 1,
              retry_failed: bool = False, num_cpus: int | None = None, interval: float = 30.0,
              remake_stale: bool = False) -> dict[str, Any]:
    """Run (or resume) the grid and return the status of every cell. Folders whose finished stages were made
    with other settings (:func:`stale`) are listed, and with ``remake_stale`` moved aside and made again."""
    import ray

    validate(spec)
    _handle_stale(root, spec, remake_stale)
    root.mkdir(parents=True, exist_ok=True)
    state_path = root / "sweep.json"
    state: dict[str, Any] = read_json(state_path) if state_path.exists() else {}
    status: dict[str, dict[str, Any]] = state.get("status", {})
    state = {"spec": dataclasses.asdict(spec), "status": status, "nodes_lost": state.get("nodes_lost", [])}
    write_json(state_path, state)

    cells = spec.cells()
    todo = [c for c in cells if c.method is not None and not is_finished(paths(root, c)[0], c.method)]
    for c in cells:
        if c not in todo:
            status[c.name] = {**status.get(c.name, {}), "status": "done"}
    failed_before = [c for c in todo if status.get(c.name, {}).get("status") == "failed"]
    if not retry_failed:
        todo = [c for c in todo if c not in failed_before]
    if not todo:
        write_json(state_path, state)
        _print_status(cells, status, root, {})
        _print_next(root, cells, status)
        return status

    connect(address, num_cpus)
    token = f"{socket.gethostname()}:{os.getpid()}:{time.time():.0f}"
    try:
        remote = remote_execute(cpus_per_run)
        shared: dict[tuple[str, int], Any] = {}
        refs: dict[Any, Cell] = {}
        made: dict[Cell, Any] = {}
        for c in sorted(todo, key=lambda c: reuse_from(spec, c).method is not None):  # builds_on runs last
            key = (c.task, c.seed)
            if key not in shared:
                s = Cell(c.task, None, c.seed)
                if is_finished(paths(root, s)[0], shared_method(), shared=True):
                    shared[key] = None
                else:
                    shared[key] = remote.remote(command(root, spec, s, cpus_per_run), str(paths(root, s)[1]),
                                                None, token)
                    refs[shared[key]] = s
            after = made.get(reuse_from(spec, c), shared[key])  # the run it builds on, if that one is running
            ref = remote.remote(command(root, spec, c, cpus_per_run), str(paths(root, c)[1]), after, token)
            refs[ref] = c
            made[c] = ref
            status[c.name] = {"status": "pending"}
        write_json(state_path, state)
        pending = list(refs)
        nodes = _alive_nodes()
        last = 0.0
        while pending:
            ready, pending = ray.wait(pending, num_returns=1, timeout=min(interval, 5.0))
            for ref in ready:
                cell = refs[ref]
                try:
                    result = ray.get(ref)
                except ray.exceptions.RayError as exc:  # lost on every attempt, or a worker crash
                    result = {"ok": False, "error": _ray_error(exc)}
                tries = len(attempts(paths(root, cell)[1], token))
                status[cell.name] = ({"status": "done", "seconds": round(result.get("seconds", 0), 1),
                                      "attempts": tries} if result["ok"]
                                     else {"status": "failed", "error": result["error"], "attempts": tries})
                write_json(state_path, state)
            now = _alive_nodes()
            if now:
                for node in set(nodes) - set(now):
                    on_it = [refs[r].name for r in pending if (a := attempts(paths(root, refs[r])[1], token))
                             and a[-1]["node"] == node]
                    state["nodes_lost"].append({"node": node, "address": nodes[node], "runs": on_it,
                                                "at": time.strftime("%Y-%m-%dT%H:%M:%S")})
                    write_json(state_path, state)
                    log(f"sweep: lost node {node[:12]} ({nodes[node]}) with {', '.join(on_it) or 'no run'} on it; "
                        f"Ray runs them again elsewhere (from their last finished stage, up to {RETRIES} times)")
                nodes = now
            if time.time() - last >= interval or not pending:
                last = time.time()
                _print_status(cells, status, root, {refs[r]: None for r in pending})
    finally:
        ray.shutdown()
    again = sorted(c.name for c in cells if status.get(c.name, {}).get("attempts", 1) > 1)
    if again:
        print(f"  ran again after a lost node or worker: {', '.join(again)}", flush=True)
    _print_next(root, cells, status)
    return status


def _handle_stale(root: Path, spec: SweepSpec, remake: bool) -> None:
    """Say which folders of the grid are stale (:func:`stale`); with ``remake``, set them aside (not one that
    a process holds now)."""
    from lerp.pipeline.status import held_by

    shared_cells = list(dict.fromkeys(Cell(c.task, None, c.seed) for c in spec.cells()))
    for cell in [*shared_cells, *spec.cells()]:
        changed = stale(root, spec, cell)
        if not changed:
            continue
        folder = paths(root, cell)[0]
        holder = held_by(folder)
        if remake and not holder:
            dest = set_aside(root, cell)
            log(f"sweep: {folder.name}: made with other settings ({_change_line(changed)}); moved to {dest}, "
                "made again")
        else:
            why = (f"held by {holder}, not moved" if holder else
                   "kept: the methods' runs make these stages themselves" if cell.method is None else "kept")
            log(f"sweep: {folder.name}: made with other settings ({_change_line(changed)}); {why}"
                + ("" if holder else "; --remake-stale makes it again"))


def _print_status(cells: list[Cell], status: dict[str, dict[str, Any]], root: Path, pending: dict[Cell, None]
                  ) -> None:
    done = sum(status.get(c.name, {}).get("status") == "done" for c in cells)
    failed = [c for c in cells if status.get(c.name, {}).get("status") == "failed"]
    running = [(c, running_stage(paths(root, c)[0])) for c in pending]  # shared stages too
    running = [(c, s) for c, s in running if s]
    line = f"sweep: {done}/{len(cells)} done, {len(running)} running, {len(failed)} failed"
    if running:
        line += "; " + ", ".join(f"{c.name} ({s})" for c, s in running)
    log(line)
    for c in failed:
        print(f"  failed: {c.name}: {status[c.name].get('error')}", flush=True)


def _print_next(root: Path, cells: list[Cell], status: dict[str, dict[str, Any]]) -> None:
    """The command that comes next: the table of the finished runs (and, with failed runs, how to redo them)."""
    folder = shlex.quote(str(root))
    if any(status.get(c.name, {}).get("status") == "failed" for c in cells):
        print("  once their error is mended: this command again with --retry-failed", flush=True)
    if any(status.get(c.name, {}).get("status") == "done" for c in cells):
        print(f"next: lerp table {folder} --out {shlex.quote(str(root / 'table'))}   "
              "(Table 1, Figure 1 and the aggregates of the finished runs)", flush=True)


# --- the plan: what a grid still needs, before anything is spent -------------------------------------------

POLICY_STAGES = frozenset({"rl", "gail", "airl", "giril", "me-irl"})
"""Stages that train a policy with PPO for the preset's learner budget: estimated as ``rl`` by the table."""
REWARD_STAGES = frozenset({"reward", "ssrr_reward"})

def _atari(rl: float, **stages: float) -> dict[str, float]:
    """An Atari row of :data:`STAGE_ESTIMATES` whose learner's PPO takes ``rl`` seconds: GAIL's and GIRIL's PPO
    from it (per step GAIL's about 4.2 times the learner's, its discriminator's 4 steps of 1024 + 1024 stacks a
    rollout; GIRIL's about 1.65 times, plus its CVAE's 5000 updates first: about 500 s), the other stages as
    Kung Fu Master's at the quick preset unless given."""
    row = {"demonstrator": 100.0, "demos": 45.0, "bc": 160.0, "rollouts": 130.0, "reward": 1400.0, "eval": 60.0,
           "*": 5.0}
    return {**row, "rl": rl, "gail": 4.2 * rl, "giril": 1.65 * rl + 500.0, **stages}


STAGE_ESTIMATES: dict[tuple[str, str], dict[str, float]] = {
    # wall seconds of a stage with one CPU, two runs at a time on the 2-core AMD EPYC machines these numbers were
    # measured on (AVX2; the Atari quick rows AVX-512); "*" is any other stage (demos, bc, rollouts, pairs, eval)
    ("*", "smoke"): {"demonstrator": 5.0, "reward": 2.0, "rl": 5.0, "*": 1.0},
    # CartPole-v1 and Hopper-v5 smoke runs: 7-40 s of stages, under a minute with the process start
    ("*", "quick"): {"demonstrator": 70.0, "reward": 500.0, "rl": 600.0, "*": 5.0},
    # MuJoCo quick: the demonstrator 23-118 s (nine Hopper-v5 seeds), the reward 400-640 s and PPO 470-680 s
    # (results/levers.md): a method's run 15-25 min, its shared stages 1-2 min
    ("*", "paper"): {"demonstrator": 3400.0, "reward": 1570.0, "rl": 7800.0, "unseen": 60.0, "*": 20.0},
    # MuJoCo paper (medians of results/paper-preset's AVX2 runs; their PPO resumed across days, so its
    # last attempt's time is a lower bound: README, about 4 hours a run two at a time)
    ("atari", "quick"): _atari(1400.0),
    # Kung Fu Master's seed 0 in sweeps/table1-atari-quick on the 2-core AVX-512 AMD EPYC, two runs at a time: the
    # reward 1404 s, PPO 364 steps/s (the CNN in bfloat16) for 500k steps, the evaluation 55 s: about 50 min a run.
    # Kung Fu Master probes of 8192 steps beside two runs (68% of a core): GAIL's PPO at 56-59 steps/s (about 85
    # at a whole core), GIRIL's at 140-158 (about 220) after its CVAE's 7 updates/s (about 10)
    ("atari", "paper"): _atari(43200.0, reward=950.0, eval=300.0),
    # the learner's 12.5M steps at 270-330 steps/s, 11-13 h (README; never run to the end), the rest as quick
    ("ALE/Pong-v5", "quick"): _atari(4400.0, demonstrator=3000.0, eval=150.0),
    ("ALE/Enduro-v5", "quick"): _atari(8200.0, demonstrator=10100.0, reward=1120.0, eval=125.0),
    ("ALE/Qbert-v5", "quick"): _atari(2900.0, demonstrator=1600.0, eval=100.0),
    ("ALE/SpaceInvaders-v5", "quick"): _atari(8200.0, demonstrator=8500.0),
    # the games with longer quick budgets (lerp.envs.atari.SLOW_GAMES). Enduro measured: its seed-0 LERP run in
    # results/table1-atari-quick (the demonstrator at its 2M-step cap, 198 steps/s with its checkpoints' games; the
    # learner's 2M steps at 244 steps/s), beside another run. Pong from rates: PPO on the true score took 82 min for
    # 2M steps with a checkpoint every 51.2k (results/atari-budget) and reached -10 at about 1.1M steps; its
    # learner's 1.5M steps at a quick learner's 364 steps/s (Kung Fu Master above). Q*bert passed 500 at about 460k
    # steps (a demonstrator of 500-600k steps at 400 steps/s), its learner's 1M steps at 364. Space Invaders at
    # Enduro's rates, its demonstrator at the 2M-step cap (its 2M-step curve passes 300 late: SLOW_GAMES)
}
"""Per-stage estimates for :func:`plan` where the sweep folder has no finished stage of the same task, preset
and method to measure: keyed by (task, preset), else (task family, preset), else (``*``, preset). A stage without
its own entry is estimated as ``rl`` if it trains a policy (:data:`POLICY_STAGES`), as ``reward`` if it trains a
reward, else as ``*``."""
RUN_OVERHEAD_S = 10.0
"""Seconds a ``lerp run`` command takes beside its stages (starting Python, importing torch and the simulators,
writing the report): a CartPole-v1 smoke run took 14 s for 6 s of stages on the machine of the table."""


def shared_stages() -> tuple[str, ...]:
    """The stages a (task, seed)'s shared folder makes."""
    from lerp.methods import get_method

    stages = get_method(shared_method()).stages
    return stages[:stages.index(SHARED_UNTIL) + 1]


def own_stages(spec: SweepSpec, cell: Cell) -> tuple[str, ...]:
    """The stages a cell's run makes itself (those it copies, from its shared folder or from the run of the
    method it builds on but that run's evaluation, cost nothing there)."""
    from lerp.methods import get_method

    if cell.method is None:
        return shared_stages()
    src = reuse_from(spec, cell)
    copied = set(shared_stages()) if src.method is None else set(get_method(src.method).stages[:-1])
    return tuple(s for s in get_method(cell.method).stages if s not in copied)


def _table_estimate(task: str, preset: str, stage: str) -> float:
    from lerp.envs import get_task

    family = get_task(task).family
    table = (STAGE_ESTIMATES.get((task, preset)) or STAGE_ESTIMATES.get((family, preset))
             or STAGE_ESTIMATES[("*", preset)])
    kind = stage if stage in table else "rl" if stage in POLICY_STAGES else "reward" if stage in REWARD_STAGES \
        else stage
    return table.get(kind, table["*"])


def _marker_seconds(folder: Path, stage: str) -> float | None:
    try:
        value = read_json(folder / stage / "DONE").get("seconds")
    except (LerpError, AttributeError):
        return None
    return float(value) if isinstance(value, (int, float)) else None


def measured(root: Path, spec: SweepSpec) -> dict[tuple[str, str, str], list[float]]:
    """The wall seconds of every finished stage a folder of the sweep made itself, by (task, method or
    ``shared``, stage), from the stages' markers (``report.json``'s ``timing`` holds the same), for the runs of
    the grid's preset; not those of a stage made with other settings than the grid's now (:func:`stale`: a
    budget changed since, whose old times would say little of the new)."""
    out: dict[tuple[str, str, str], list[float]] = {}
    for folder in sorted([*root.glob("shared/*"), *root.glob("runs/*")]):
        try:
            cfg = read_json(folder / "config.json")
        except LerpError:
            continue
        if not isinstance(cfg, dict) or cfg.get("preset") != spec.preset:
            continue
        shared = folder.parent.name == "shared"
        cell = Cell(str(cfg.get("task")), None if shared else str(cfg.get("method")), int(cfg.get("seed", 0)))
        try:
            stages = own_stages(spec, cell)
            changed = changed_in(folder, spec, cell)
        except (LerpError, KeyError):  # a method or task no longer known
            continue
        for stage in stages:
            if stage in changed:
                continue
            seconds = _marker_seconds(folder, stage)
            if seconds is not None:
                out.setdefault((cell.task, cell.method or "shared", stage), []).append(seconds)
    return out


def _learner_fraction(folder: Path, stage: str) -> float:
    """How far an interrupted or running learner (or demonstrator) got (its snapshot's steps over its budget), else
    0."""
    from lerp.pipeline.runs import snapshot_dir

    try:
        steps = read_json(snapshot_dir(folder, stage) / "state.json").get("timesteps", 0)
        config = read_json(folder / "config.json")
        budget = (config["demonstrator"]["steps"] + config["demonstrator"]["unseen_steps"] if stage == "demonstrator"
                  else config["rl"]["steps"])
        return min(max(float(steps) / float(budget), 0.0), 1.0)
    except (LerpError, KeyError, TypeError, ValueError, ZeroDivisionError, AttributeError):
        return 0.0


STATES = ("done", "under way", "interrupted", "failed", "stale", "to do")
"""The states of a cell in :func:`plan`."""


def plan(root: Path, spec: SweepSpec, cpus_per_run: int = 1) -> dict[str, Any]:
    """What the grid in ``root`` still needs, starting nothing: each cell (runs and shared folders) done,
    under way (its folder's lock held now), interrupted (stages finished, no process on it), failed (in
    ``sweep.json``), stale (finished stages made with other settings than the sweep's now, :func:`stale`: the
    stages that differ in ``changed``, the seconds those of remaking it with ``--remake-stale``) or to do, with
    the wall seconds its remaining stages take, measured from the sweep's own finished stages of the same task,
    method and preset (their median) or else :data:`STAGE_ESTIMATES`, and the CPU-hours (seconds times
    ``cpus_per_run``)."""
    from lerp.pipeline.status import held_by

    validate(spec)
    try:
        recorded = read_json(root / "sweep.json").get("status", {}) if (root / "sweep.json").exists() else {}
    except (LerpError, AttributeError):
        recorded = {}
    seen = measured(root, spec)
    rows: list[dict[str, Any]] = []
    shared_cells = list(dict.fromkeys(Cell(c.task, None, c.seed) for c in spec.cells()))
    for cell in [*shared_cells, *spec.cells()]:
        folder = paths(root, cell)[0]
        stages = own_stages(spec, cell)
        finished = is_finished(folder, shared_method() if cell.method is None else cell.method, cell.method is None)
        left = [] if finished else [s for s in stages if not (folder / s / "DONE").exists()]
        holder = held_by(folder) if folder.is_dir() and not finished else ""
        changed = stale(root, spec, cell)
        if changed and not holder:
            state, left = "stale", list(stages)  # remade from nothing with --remake-stale
        elif finished:
            state = "done"
        elif holder:
            state = "under way"
        elif recorded.get(cell.name, {}).get("status") == "failed":
            state = "failed"
        elif any((folder / s / "DONE").exists() for s in stages) or running_stage(folder):
            state = "interrupted"
        else:
            state = "to do"
        seconds, sources = 0.0, set[str]()
        for stage in left:
            key = (cell.task, cell.method or "shared", stage)
            if seen.get(key):
                est, sources = statistics.median(seen[key]), sources | {"measured"}
            else:
                est, sources = _table_estimate(cell.task, spec.preset, stage), sources | {"table"}
            if (stage in POLICY_STAGES or stage == "demonstrator") and state != "stale":
                est *= 1.0 - _learner_fraction(folder, stage)
            seconds += est
        if left:
            seconds += RUN_OVERHEAD_S
        rows.append({"cell": cell.name, "task": cell.task, "method": cell.method, "seed": cell.seed,
                     "state": state, "held_by": holder, "stages_left": left, "seconds": round(seconds, 1),
                     "cpu_hours": seconds * cpus_per_run / 3600,
                     "estimate": "+".join(sorted(sources)) if left else "",
                     "error": recorded.get(cell.name, {}).get("error") if state == "failed" else None,
                     "changed": changed})
    todo = [r for r in rows if r["state"] not in ("failed", "stale")]
    return {"root": str(root), "spec": dataclasses.asdict(spec), "cpus_per_run": cpus_per_run, "rows": rows,
            "runs": len(spec.cells()), "shared": len(shared_cells),
            "cpu_hours_left": sum(r["cpu_hours"] for r in todo),
            "cpu_hours_failed": sum(r["cpu_hours"] for r in rows if r["state"] == "failed"),
            "cpu_hours_stale": sum(r["cpu_hours"] for r in rows if r["state"] == "stale"),
            "counts": {s: sum(r["state"] == s for r in rows if r["method"] is not None) for s in STATES},
            "machine_cpus": os.cpu_count() or 1}


def plan_markdown(p: dict[str, Any]) -> str:
    """The plan as text: one row per (task, method) with the seeds in each state, then the runs under way,
    interrupted or failed, then the CPU-hours left and what they mean in hours on some CPUs."""
    spec = p["spec"]
    lines = [f"plan: {p['root']}: {len(spec['tasks'])} tasks x {len(spec['methods'])} methods x "
             f"{len(spec['seeds'])} seeds = {p['runs']} runs (and {p['shared']} shared folders), preset "
             f"{spec['preset']}, {p['cpus_per_run']} CPU(s) per run; nothing started", "",
             "| task | method | done | under way | interrupted | failed | stale | to do | CPU-hours left "
             "| estimated from |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in p["rows"]:
        groups.setdefault((r["task"], r["method"] or "(shared stages)"), []).append(r)
    for (task, method), rows in groups.items():
        cells = []
        for state in STATES:
            seeds = [r["seed"] for r in rows if r["state"] == state]
            cells.append(f"{len(seeds)} ({format_seeds(seeds)})" if seeds else "")
        hours = sum(r["cpu_hours"] for r in rows if r["state"] not in ("failed", "stale"))
        sources = sorted({s for r in rows for s in r["estimate"].split("+") if s})
        lines.append(f"| {task} | {method} | {' | '.join(cells)} | {hours:.2f} | {', '.join(sources)} |")
    busy = [r for r in p["rows"] if r["state"] in ("under way", "interrupted", "failed", "stale")]
    if busy:
        lines.append("")
    for r in busy:
        if r["state"] == "stale":
            lines.append(f"- {r['cell']}: stale, made with other settings ({_change_line(r['changed'])}); "
                         "--remake-stale moves it to stale/ and makes it again")
            continue
        what = (f"held by {r['held_by']}" if r["state"] == "under way" else r["error"] if r["state"] == "failed"
                else "no process on it")
        lines.append(f"- {r['cell']}: {r['state']}, {what}; left: {', '.join(r['stages_left']) or 'the report'}")
    left, cpus = p["cpu_hours_left"], p["machine_cpus"]
    lines += ["", f"CPU-hours left: {left:.2f} ({p['counts']['done']} of {p['runs']} runs done)"
              + (f"; failed runs: {p['cpu_hours_failed']:.2f} more with --retry-failed" if p["counts"]["failed"]
                 else "")
              + (f"; stale folders: {p['cpu_hours_stale']:.2f} more with --remake-stale"
                 if any(r["state"] == "stale" for r in p["rows"]) else ""),
              f"wall time at full use: about {left / cpus:.2f} h on this machine's {cpus} CPUs, "
              f"{left / 64:.2f} h on 64 CPUs (a run's stages run one after another: never under the longest "
              "run's own time)",
              "estimated from: measured = the median of the sweep's own finished stages of the same task, method "
              "and preset; table = lerp.sweep.STAGE_ESTIMATES (2-core AMD EPYC machines, AVX2 and, for "
              "Atari's quick preset, AVX-512; two runs at a time)"]
    return "\n".join(lines) + "\n"
