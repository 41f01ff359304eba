"""How long the command line takes to answer what needs no work: ``--help``, ``lerp methods``, a command's help and
a refused option, each a new interpreter, as a ratio to ``python -c "import lerp.cli"`` and to the bare interpreter.

Every command runs ``--repeat`` times, interleaved with the two references so that a busy machine slows all alike;
the median of each is shown, with whether the command imported torch, Ray or Stable-Baselines3 (which it should
not: its parser reads the registries only). All numbers of one table come from one run of this script.

    python benchmarks/cli_startup.py [--repeat 5]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time

REFERENCES = {"python -c pass": ["-c", "pass"], "python -c 'import lerp.cli'": ["-c", "import lerp.cli"]}
COMMANDS = (["--help"], ["methods"], ["run", "--help"], ["gail", "--help"], ["run", "--preset", "nope"])
_PROBE = ("import json, sys\nfrom lerp.cli import main\ntry:\n    main({args!r})\nexcept SystemExit:\n    pass\n"
          "print(json.dumps([m for m in ('torch', 'ray', 'stable_baselines3') if m in sys.modules]), file=sys.stderr)")


def seconds(argv: list[str]) -> float:
    """Wall time of one new interpreter running ``argv`` (its output discarded)."""
    start = time.perf_counter()
    subprocess.run([sys.executable, *argv], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)
    return time.perf_counter() - start


def heavy_imports(args: list[str]) -> list[str]:
    """Which of torch, ray and stable_baselines3 ``lerp ARGS`` imported."""
    res = subprocess.run([sys.executable, "-c", _PROBE.format(args=args)], capture_output=True, text=True,
                         check=False)
    return json.loads(res.stderr.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs of each command (default: 5)")
    a = parser.parse_args()
    names = [*REFERENCES, *(f"lerp {' '.join(c)}" for c in COMMANDS)]
    argvs = [*REFERENCES.values(), *(["-m", "lerp.cli", *c] for c in COMMANDS)]
    times: dict[str, list[float]] = {n: [] for n in names}
    seconds(["-m", "lerp.cli", "--help"])  # warm the file cache (and the bytecode) before anything is timed
    for _ in range(a.repeat):
        for name, argv in zip(names, argvs, strict=True):
            times[name].append(seconds(argv))
    median = {n: statistics.median(t) for n, t in times.items()}
    bare, imported = median["python -c pass"], median["python -c 'import lerp.cli'"]
    print(f"| command | median s ({a.repeat} runs) | / import lerp.cli | / bare python | imports |")
    print("|---|---|---|---|---|")
    for name in names:
        heavy = ", ".join(heavy_imports(COMMANDS[names.index(name) - len(REFERENCES)])) if name.startswith("lerp ") \
            else ""
        print(f"| {name} | {median[name]:.2f} | {median[name] / imported:.2f} | {median[name] / bare:.1f} | "
              f"{heavy or ('none of torch, ray, SB3' if name.startswith('lerp ') else '')} |")


if __name__ == "__main__":
    main()
