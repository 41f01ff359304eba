"""Fault injection on real run folders; writes results/reliability.md (and .json beside it).

    python -m experiments.reliability [--kills 10] [--seed 0] [--out results/reliability.md]

On a CartPole-v1 smoke run (every stage, seconds): SIGKILL at random moments then a rerun; every artifact
of a finished run truncated and, separately, one byte flipped, then the next command; a second process
started on a busy folder; a full disk (ENOSPC injected into each stage in turn), then a rerun. Each case
passes only if the final report equals a clean run's (timing aside) and nothing finished was lost.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

SMOKE = ["--task", "CartPole-v1", "--preset", "smoke"]
CLI = [sys.executable, "-m", "lerp.cli"]


def lerp(*args: str, **kw: Any) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=900, **kw)


def report(out: Path) -> dict[str, Any]:
    rep = json.loads((out / "report.json").read_text())
    rep.pop("timing")
    return rep


def kills(clean: Path, work: Path, n: int, rng: np.random.Generator, span: float) -> dict[str, Any]:
    ok, moments = 0, []
    for k in range(n):
        out = work / f"kill{k}"
        delay = float(rng.uniform(0.3, span))
        proc = subprocess.Popen([*CLI, "run", *SMOKE, "--out", str(out)], stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        time.sleep(delay)
        killed = proc.poll() is None
        if killed:
            os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        done_before = sorted(p.parent.name for p in out.glob("*/DONE"))
        res = lerp("run", *SMOKE, "--out", str(out))  # the same command again (killed early, nothing was saved)
        good = res.returncode == 0 and report(out) == report(clean) and not list(out.glob(".*.partial"))
        ok += good
        moments.append({"delay_s": round(delay, 2), "killed": killed, "stages_done_at_kill": done_before,
                        "rerun_equal_to_clean": good})
        shutil.rmtree(out)
    return {"kills": n, "survived": ok, "moments": moments}


def corruptions(clean: Path, work: Path) -> dict[str, Any]:
    files = sorted(p.relative_to(clean).as_posix() for stage in clean.iterdir() if (stage / "DONE").exists()
                   for p in stage.rglob("*") if p.is_file())
    rows = []
    for rel in files:
        for how in ("truncate", "flip"):
            out = work / "corrupt"
            shutil.copytree(clean, out)
            path = out / rel
            data = path.read_bytes()
            if not data:
                shutil.rmtree(out)
                continue
            i = len(data) // 2
            path.write_bytes(data[:i] if how == "truncate" else data[:i] + bytes([data[i] ^ 0xFF]) + data[i + 1:])
            res = lerp("report", "--out", str(out))
            errors = [ln for ln in res.stderr.splitlines() if ln.startswith("lerp: error:")]
            detected = res.returncode == 2 and len(errors) == 1 and "Traceback" not in res.stderr
            stage = rel.split("/")[0]
            fixed = lerp("run", "--out", str(out), "--redo", stage)
            mended = fixed.returncode == 0 and report(out) == report(clean)
            rows.append({"file": rel, "how": how, "detected": detected, "named": detected and
                         (rel in errors[0] or f"{stage}/DONE" in errors[0]), "mended_by_redo": mended})
            shutil.rmtree(out)
    return {"cases": len(rows), "detected": sum(r["detected"] for r in rows),
            "named": sum(r["named"] for r in rows), "mended": sum(r["mended_by_redo"] for r in rows), "rows": rows}


def concurrency(work: Path, attempts: int) -> dict[str, Any]:
    """A folder held by another process (this script, through the same lock lerp takes): every start is
    refused naming the holder's pid; a start with --wait waits and then runs once the lock is released."""
    from lerp.pipeline.runs import RunFolder

    out = work / "busy"
    folder = RunFolder(out, "CartPole-v1", 0)
    refused = named = 0
    with folder.lock():
        for _ in range(attempts):
            res = lerp("run", *SMOKE, "--out", str(out))
            refused += res.returncode == 2 and "in use by another lerp process" in res.stderr
            named += f"pid {os.getpid()}" in res.stderr
        waiter = subprocess.Popen([*CLI, "run", *SMOKE, "--out", str(out), "--wait"], stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL)
        time.sleep(3.0)
        still_waiting = waiter.poll() is None and not (out / "demonstrator" / "DONE").exists()
    waited = waiter.wait() == 0 and (out / "report.json").exists()
    return {"attempts": attempts, "refused": refused, "named": named, "waited_while_held": still_waiting,
            "wait_succeeded": waited}


FULL_DISK = """
import errno, os, sys
import lerp.pipeline.stages as st
from lerp.cli import main
name = sys.argv[1]
stage = st.STAGES[name]
inner = stage.run
def run(ctx):
    (ctx.out / "partly-written.bin").write_bytes(b"x" * 1000)
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(ctx.out / "partly-written.bin"))
import dataclasses
st.STAGES[name] = dataclasses.replace(stage, run=run)
raise SystemExit(main(sys.argv[2:]))
"""


def full_disk(clean: Path, work: Path) -> dict[str, Any]:
    rows = []
    script = work / "full_disk.py"
    script.write_text(FULL_DISK)
    for name in ("demonstrator", "demos", "unseen", "bc", "rollouts", "pairs", "reward", "rl", "eval"):
        out = work / f"disk-{name}"
        res = subprocess.run([sys.executable, str(script), name, "run", *SMOKE, "--out", str(out)],
                             capture_output=True, text=True, timeout=900)
        done = sorted(p.parent.name for p in out.glob("*/DONE"))
        one_line = res.returncode == 2 and "No space left on device" in res.stderr and "Traceback" not in res.stderr
        kept = lerp("report", "--out", str(out)).returncode == 0  # every finished stage still intact
        again = lerp("run", *SMOKE, "--out", str(out))
        rows.append({"stage": name, "one_error_line": one_line, "finished_before": done,
                     "finished_intact": kept, "no_partial_left": not list(out.glob(".*.partial")),
                     "rerun_equal_to_clean": again.returncode == 0 and report(out) == report(clean)})
        shutil.rmtree(out)
    return {"stages": len(rows), "ok": sum(all(v for k, v in r.items() if k not in ("stage", "finished_before"))
                                           for r in rows), "rows": rows}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m experiments.reliability", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--kills", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="results/reliability.md")
    ap.add_argument("--only", default=None, help="comma-separated phases to redo (kill, corrupt, concurrent, "
                    "full_disk), keeping the others from the existing .json")
    args = ap.parse_args(argv)
    only = set(args.only.split(",")) if args.only else None
    rng = np.random.default_rng(args.seed)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        clean = work / "clean"
        start = time.time()
        assert lerp("run", *SMOKE, "--out", str(clean)).returncode == 0
        span = time.time() - start
        phases = {"kill": lambda: kills(clean, work, args.kills, rng, span),
                  "corrupt": lambda: corruptions(clean, work), "concurrent": lambda: concurrency(work, 3),
                  "full_disk": lambda: full_disk(clean, work)}
        old = json.loads(Path(args.out).with_suffix(".json").read_text()) if only else {}
        result: dict[str, Any] = {"clean_run_s": round(span, 1)}
        for name, phase in phases.items():
            result[name] = phase() if only is None or name in only else old[name]
    k, c, q, d = result["kill"], result["corrupt"], result["concurrent"], result["full_disk"]
    md = ["# Reliability: fault injection on run folders", "",
          f"Made by `python -m experiments.reliability {' '.join(argv if argv is not None else sys.argv[1:])}` on "
          f"{time.strftime('%Y-%m-%d')}: a CartPole-v1 smoke run "
          f"(every stage; {result['clean_run_s']} s clean) under each fault; a case passes only if nothing "
          "finished is lost and the final report equals the clean run's (timing aside).", "",
          "| fault | cases | passed | what passing means |", "|---|---|---|---|",
          f"| SIGKILL at a random moment, then `lerp run` again | {k['kills']} | {k['survived']} | "
          "report equal to the clean run's, no partial folder left |",
          f"| an artifact truncated or a byte flipped (every file of every stage, both ways) | {c['cases']} | "
          f"{c['detected']} detected, {c['named']} named, {c['mended']} mended | the next command (`lerp report`) "
          "exits 2 with one line naming the file; `lerp run --redo STAGE` then gives the clean report |",
          f"| `lerp run` on a folder another process holds | {q['attempts']} | {q['refused']} refused, {q['named']} "
          f"naming the holder | exit 2 naming the holder's pid; with `--wait` it waited while the folder was held: "
          f"{q['waited_while_held']}, then ran to the end: {q['wait_succeeded']} |",
          f"| a full disk (ENOSPC) inside each stage in turn | {d['stages']} | {d['ok']} | one error line, the "
          "stages finished before intact, no partial folder, the rerun gives the clean report |", "",
          "## Kill moments", "", "| delay (s) | killed | stages finished at the kill | rerun = clean |",
          "|---|---|---|---|"]
    md += [f"| {m['delay_s']} | {m['killed']} | {', '.join(m['stages_done_at_kill']) or '-'} | "
           f"{m['rerun_equal_to_clean']} |" for m in k["moments"]]
    md += ["", "## Full disk, per stage", "", "| stage | one error line | finished before | intact | no partial | "
           "rerun = clean |", "|---|---|---|---|---|---|"]
    md += [f"| {r['stage']} | {r['one_error_line']} | {', '.join(r['finished_before']) or '-'} | "
           f"{r['finished_intact']} | {r['no_partial_left']} | {r['rerun_equal_to_clean']} |" for r in d["rows"]]
    missed = [r for r in c["rows"] if not (r["detected"] and r["mended_by_redo"])]
    md += ["", f"Damaged files not detected or not mended: {len(missed)}" +
           ("" if not missed else " (" + ", ".join(f"{r['file']} {r['how']}" for r in missed) + ")"), ""]
    Path(args.out).write_text("\n".join(md))
    Path(args.out).with_suffix(".json").write_text(json.dumps(result, indent=2) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
