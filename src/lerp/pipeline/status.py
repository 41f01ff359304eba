"""``lerp status RUN...``: where runs stand, read from their folders (no lock taken, nothing written).

One row per run: its task, method and seed; the stages finished of those its method runs; the one under way
(a partial folder) and, for a learner or a demonstrator with a snapshot (under way or interrupted), the step it
would go on from, the last point of its learning curve (the demonstrator's: its last checkpoint's evaluation) and
how long ago that snapshot was saved (while it runs, its speed in this attempt and the time left at that speed);
the process working on it (the lock's owner note, if that process holds the lock now); and, once evaluated, the
final return against the demonstrations'. A long run is looked at, not waited for or disturbed.

A sweep folder (``lerp sweep``'s ``--out``), or any of its entries (``SWEEP/*``), stands for the run folders in
it: its shared folders (``SWEEP/shared/``) and its runs (``SWEEP/runs/``).
"""

from __future__ import annotations

import contextlib
import os
import socket
import time
from pathlib import Path
from typing import Any

from lerp.config import Config, from_dict
from lerp.errors import LerpError
from lerp.io import read_json
from lerp.pipeline.runs import LOCK, LOCK_OWNER, MARKER, partial_dir, snapshot_dir
from lerp.pipeline.stage import RunOptions


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, another user's
        return True
    return True


def _flock_holders(path: Path) -> set[int] | None:
    """The processes holding an flock on ``path``, from Linux's /proc/locks (None where it cannot be read)."""
    try:
        st = os.stat(path)
        lines = Path("/proc/locks").read_text().splitlines()
    except OSError:
        return None
    want = (os.major(st.st_dev), os.minor(st.st_dev), st.st_ino)
    pids = set()
    for line in lines:
        fields = line.split()
        if len(fields) >= 6 and fields[1] == "FLOCK" and fields[5].count(":") == 2:
            major, minor, inode = fields[5].split(":")
            with contextlib.suppress(ValueError):
                if (int(major, 16), int(minor, 16), int(inode)) == want:
                    pids.add(int(fields[4]))
    return pids


def held_by(root: Path) -> str:
    """Who works on the run: the lock's owner note, if its process holds the lock now (read from /proc/locks; where
    that cannot be read, if the process is alive)."""
    try:
        who = read_json(root / LOCK_OWNER)
    except LerpError:
        return ""
    pid = who.get("pid") if isinstance(who, dict) else None
    if not isinstance(pid, int):
        return ""
    if who.get("host") != socket.gethostname():
        return f"pid {pid} on {who.get('host')} (since {who.get('since')}; not checked from here)"
    holders = _flock_holders(root / LOCK)
    held = pid in holders if holders is not None else _alive(pid)
    return f"pid {pid} since {who.get('since')}" if held else ""


def _steps(n: int) -> str:
    return f"{n / 1e6:.2f}M" if n >= 100_000 else str(n)


def _last_point(curve: list[dict[str, Any]]) -> str:
    if not curve:
        return ""
    p = curve[-1]
    return f"{_steps(int(p['timesteps']))}: {p['mean_return']:.1f}"


def _pace(partial: Path, timesteps: int, saved: float, steps: int, owner: Path) -> dict[str, float]:
    """The learner's speed in this attempt (steps from where it started, or went on from, to its last snapshot,
    over the time between; the attempt starts with its partial folder's config record, so the set-up counts) and
    the time left at it from now; nothing for a partial folder older than the lock's holder (a killed attempt's,
    the folder held by another command)."""
    try:
        started = (partial / "config.json").stat().st_mtime
        held_since = owner.stat().st_mtime
        resumed = read_json(partial / "resumed.json") if (partial / "resumed.json").exists() else []
    except (OSError, LerpError):
        return {}
    start = int(resumed[-1].get("from_timesteps", 0)) if isinstance(resumed, list) and resumed else 0
    if timesteps <= start or saved <= started or started < held_since:  # no snapshot of this attempt yet, or dead
        return {}
    rate = (timesteps - start) / (saved - started)
    left = max(steps - timesteps, 0) / rate - max(time.time() - saved, 0.0)  # it has run on since the snapshot
    return {"steps_per_s": round(rate, 1), "eta_s": round(max(left, 0.0))}


def _duration(seconds: float) -> str:
    return f"{seconds / 3600:.1f} h" if seconds >= 5400 else f"{seconds / 60:.0f} min" if seconds >= 90 \
        else f"{seconds:.0f} s"


def _budget(cfg: Config, stage: str, state: dict[str, Any]) -> tuple[int, list[dict[str, Any]]]:
    """The steps the PPO of a stage with a snapshot (its ``state.json``) trains for, and its curve so far: the
    learner's budget and learning curve; the demonstrator's (to its freeze and the unseen steps after it, once it
    froze) and its checkpoints' evaluations."""
    if stage != "demonstrator":
        return cfg.rl.steps, (state.get("progress") or {}).get("curve", [])
    d = cfg.demonstrator
    kept = (state.get("kept") or {}).get("checkpoints") or {}
    frozen, most = kept.get("frozen_at"), d.steps + d.unseen_steps
    steps = most if frozen is None else min(int(frozen) + d.unseen_steps, most)
    return steps, [{"timesteps": c["timesteps"], "mean_return": c["eval_return"]} for c in kept.get("saved", [])]


def run_status(root: str | Path) -> dict[str, Any]:
    """Where the run in ``root`` stands (see the module docstring), as a dict."""
    from lerp.pipeline import method_stages

    root = Path(root)
    if not (root / "config.json").is_file():
        raise LerpError(f"{root} is not a lerp run folder (no config.json)")
    cfg = from_dict(read_json(root / "config.json"))
    try:  # demonstrations imported from a file: the run has no demonstrator stages
        from_file = read_json(root / "demos" / "config.json")["config"].get("source") in ("file", "minari")
    except (LerpError, KeyError, TypeError, AttributeError):
        from_file = False
    names = [s.name for s in method_stages(cfg, RunOptions(demos_file="given" if from_file else None))]
    done = [n for n in names if (root / n / MARKER).exists()]
    under_way = [n for n in names if partial_dir(root, n).exists()]  # a rebuild of a finished one too
    out: dict[str, Any] = {"run": str(root), "task": cfg.task, "method": cfg.method, "seed": cfg.seed,
                           "preset": cfg.preset, "stages": names, "done": done, "under_way": under_way,
                           "held_by": held_by(root), "learner": None, "final": None}
    for n in names:  # under way, or interrupted: it goes on from its snapshot
        try:  # the snapshot may be replaced or dropped between two reads: then it is seen on the next look
            saved = (snapshot_dir(root, n) / "state.json").stat().st_mtime
            state = read_json(snapshot_dir(root, n) / "state.json")
        except (OSError, LerpError):
            continue
        timesteps = int(state.get("timesteps", 0))
        steps, curve = _budget(cfg, n, state)
        out["learner"] = {"stage": n, "snapshot_timesteps": timesteps, "steps": steps, "curve": curve,
                          "snapshot_age_s": round(max(time.time() - saved, 0.0)),
                          **(_pace(partial_dir(root, n), timesteps, saved, steps, root / LOCK_OWNER)
                             if out["held_by"] else {})}
    if (root / "report.json").is_file():
        report = read_json(root / "report.json")
        if report.get("rl") and report.get("demos"):
            out["final"] = {"mean": report["rl"]["mean"], "policy_mode": report["rl"].get("policy_mode"),
                            "demos": report["demos"]["mean"]}
    return out


def _is_run(path: Path) -> bool:
    return (path / "config.json").is_file() or (path / "run.json").is_file()


def _is_sweep(path: Path) -> bool:
    """A ``lerp sweep`` folder: its ``sweep.json``, or a ``runs/`` of run folders."""
    runs = path / "runs"
    return (path / "sweep.json").is_file() or (runs.is_dir() and any(map(_is_run, runs.iterdir())))


def run_folders(roots: list[str | Path]) -> list[Path]:
    """The folders named, with a sweep folder standing for the run folders in it (its ``shared/`` and
    ``runs/``), each of those for its run folders, and a sweep's other entries (``logs/``, ``sweep.json``) for
    none; any other path stays, to be reported as no run folder. In order, each folder once."""
    out: list[Path] = []
    for root in map(Path, roots):
        if _is_run(root) or not root.exists():
            out.append(root)
        elif root.is_dir() and _is_sweep(root):
            out += [p for sub in ("shared", "runs") if (root / sub).is_dir()
                    for p in sorted((root / sub).iterdir()) if _is_run(p)]
        elif _is_sweep(root.parent):
            if root.is_dir() and root.name in ("shared", "runs"):
                out += [p for p in sorted(root.iterdir()) if _is_run(p)]
        else:
            out.append(root)
    return list(dict.fromkeys(out))


def statuses(roots: list[str | Path]) -> list[dict[str, Any]]:
    """:func:`run_status` of each folder (:func:`run_folders`: a sweep folder gives its runs); one that is no run
    gives a row with its error, not an end to the list."""
    rows = []
    for root in run_folders(roots):
        try:
            rows.append(run_status(root))
        except LerpError as exc:
            rows.append({"run": str(root), "error": str(exc)})
    return rows


def markdown(rows: list[dict[str, Any]]) -> str:
    lines = ["| run | task | method | seed | stages done | under way | learner (snapshot, last curve point) | "
             "held by | final (demonstrations) |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['run']} | {r['error']} | | | | | | | |")
            continue
        learner = r["learner"]
        where = (f"{learner['stage']} at {_steps(learner['snapshot_timesteps'])} of {_steps(learner['steps'])}"
                 f"{', ' + _last_point(learner['curve']) if learner['curve'] else ''}"
                 f" (saved {_duration(learner['snapshot_age_s'])} ago"
                 + (f"; {learner['steps_per_s']:.0f} steps/s, about {_duration(learner['eta_s'])} left"
                    if "eta_s" in learner else "") + ")") if learner else ""
        final = r["final"]
        end = f"{final['mean']:.1f} {final['policy_mode'] or ''} ({final['demos']:.1f})" if final else ""
        lines.append(f"| {r['run']} | {r['task']} | {r['method']} | {r['seed']} | {len(r['done'])}/{len(r['stages'])} "
                     f"| {', '.join(r['under_way'])} | {where} | {r['held_by'] or 'no process'} | {end} |")
    return "\n".join(lines) + "\n"
