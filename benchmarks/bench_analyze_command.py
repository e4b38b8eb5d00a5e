"""Benchmark the wall time of a repeated ``iab analyze mechanisms/paper-8iab.yaml`` (issue 11:
under 1.5 s with a warm actuator-table cache) against baselines measured in the same run.

Each command runs as a fresh process (``python -m iabcli ...``), as a user runs it, ``--repeat``
times in turn, and the median wall time is printed:

- ours: ``iab analyze mechanisms/paper-8iab.yaml`` (summary on stdout) with a warm table cache
  (one untimed run fills a private cache folder first);
- the import floor: a process that only imports what the analysis cannot run without (numpy,
  scipy.optimize, cvxpy); ours / floor is how much the command costs beyond those imports;
- ``iab --help``: the CLI's own start-up (issue 11: under 0.5 s);
- with ``--against DIR``: the same command run from another source tree (for instance
  ``git archive main | tar -x -C DIR``), the before of a change;
- with ``--cold``: the same analysis with an empty cache (every actuator table solved), the
  cost the cache saves.

Wall time on a shared machine follows its load; the CPU time (user + system) of each process is
printed beside it and is the steadier figure.

Run:  python benchmarks/bench_analyze_command.py [--repeat 5] [--against DIR] [--cold]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
LAYOUT = "mechanisms/paper-8iab.yaml"
FLOOR = "import numpy, scipy.optimize, cvxpy"


def timed(argv: list[str], env: dict[str, str], cwd: Path = REPO) -> tuple[float, float]:
    """``(wall s, CPU s)`` of one process (output discarded; a failure stops the benchmark)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(argv, cwd=cwd, env=env, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="timed runs of each command")
    ap.add_argument("--cold", action="store_true", help="also time an empty table cache")
    ap.add_argument("--against", type=Path, help="also time the command from this source tree")
    args = ap.parse_args(argv)

    py = sys.executable
    ours = [py, "-m", "iabcli", "analyze", LAYOUT]
    commands = {
        "ours   iab analyze (warm table cache)": (ours, REPO),
        f"floor  python -c '{FLOOR}'": ([py, "-c", FLOOR], REPO),
        "help   iab --help": ([py, "-m", "iabcli", "--help"], REPO),
    }
    if args.against is not None:  # run from that tree: `python -m` finds its iabcli first
        tree = args.against.resolve()
        commands[f"before iab analyze from {tree}"] = (ours, tree)
    with tempfile.TemporaryDirectory() as d:
        env = dict(os.environ, MPLBACKEND="Agg", IAB_CACHE_DIR=str(Path(d) / "cache"))
        for argv_, cwd in commands.values():
            timed(argv_, env, cwd)  # fills the caches (untimed)
        runs: dict[str, list[tuple[float, float]]] = {k: [] for k in commands}
        for _ in range(args.repeat):  # interleaved: a change of load hits every command alike
            for name, (argv_, cwd) in commands.items():
                runs[name].append(timed(argv_, env, cwd))
        cold = timed(ours, dict(env, IAB_CACHE_DIR=str(Path(d) / "empty"))) if args.cold else None
    wall = {k: statistics.median(w for w, _ in v) for k, v in runs.items()}
    cpu = {k: statistics.median(c for _, c in v) for k, v in runs.items()}
    print(f"iab analyze {LAYOUT}: {args.repeat} runs each, medians (fresh processes)")
    for name in commands:
        print(f"  {name:<58} {wall[name]:6.3f} s wall  {cpu[name]:6.3f} s CPU")
    ours_k, floor_k = list(commands)[:2]
    print(
        f"  ratio ours / floor: {wall[ours_k] / wall[floor_k]:.2f}x wall, "
        f"{cpu[ours_k] / cpu[floor_k]:.2f}x CPU"
    )
    if args.against is not None:
        before_k = list(commands)[3]
        print(
            f"  ratio before / ours: {wall[before_k] / wall[ours_k]:.2f}x wall, "
            f"{cpu[before_k] / cpu[ours_k]:.2f}x CPU"
        )
    help_k = list(commands)[2]
    print(f"  iab --help < 0.5 s: {_yes(wall[help_k] < 0.5)}")
    print(f"  iab analyze < 1.5 s: {_yes(wall[ours_k] < 1.5)} (wall, on this machine now)")
    if cold is not None:
        print(f"  baseline cold cache (every table solved): {cold[0]:.2f} s wall")
        print(f"  ratio cold / warm: {cold[0] / wall[ours_k]:.1f}x")


def _yes(ok: bool) -> str:
    return "yes" if ok else "NO"


if __name__ == "__main__":
    main()
