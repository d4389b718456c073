"""Trials per second of the protocol runner with 1 and 2 workers, and their ratio.

Not a test. Runs a fixed subset of protocols/paper.toml -- both conditions at
the offsets 0, 10, 20 and 30 mm, ``--runs`` (default 6) runs each -- through
``run_protocol`` into a temporary folder (store, traces and all), ``--repeats``
times per worker count, and prints the medians::

    python benchmarks/protocol_speed.py [--runs 6] [--repeats 3]

48 trials by default: with fewer, each worker's one-off start (its PyBullet
worlds, ~0.2 s) and the last trial's tail weigh more than they do in the
140-trial protocol (16 trials gave 1.75x where 48 gave 1.87x).

Every sample runs in a fresh Python process, 1 and 2 workers interleaved, as
``pegexp run`` does: a process keeps its worlds, trajectory and remembered
virtual steps between trials, so repeats in one process would be flattered by
what the earlier ones left behind. The time is that of ``run_protocol`` alone
(not the interpreter's start or imports).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from pegexp.experiment.runner import run_protocol
from pegexp.experiment.schema import load_protocol

PAPER = Path(__file__).resolve().parents[1] / "protocols" / "paper.toml"
OFFSETS_MM = (0.0, 10.0, 20.0, 30.0)


def subset(runs: int):
    paper = load_protocol(PAPER)
    design = dataclasses.replace(paper.design, offsets_x_mm=OFFSETS_MM, runs=runs)
    return dataclasses.replace(paper, name="speed", design=design)


def one_sample(runs: int, workers: int) -> None:
    """In this (fresh) process: run the subset once and print its wall time, s."""
    protocol = subset(runs)
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        summary = run_protocol(protocol, Path(tmp) / "r", workers=workers)
        wall = time.perf_counter() - start
    assert summary.complete
    print(f"wall {wall!r}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=6, help="runs per offset and condition")
    parser.add_argument("--repeats", type=int, default=3, help="repeats per worker count")
    parser.add_argument("--one", type=int, metavar="WORKERS", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one is not None:
        one_sample(args.runs, args.one)
        return
    protocol = subset(args.runs)
    n = len(protocol.conditions) * len(OFFSETS_MM) * args.runs
    print(f"{n} trials of {PAPER.name} (offsets {OFFSETS_MM} mm, {args.runs} run(s) each)")
    samples: dict[int, list[float]] = {1: [], 2: []}
    for _ in range(args.repeats):
        for workers in (1, 2):
            out = subprocess.run(
                [sys.executable, __file__, "--runs", str(args.runs), "--one", str(workers)],
                check=True,
                capture_output=True,
                text=True,
            ).stdout
            wall = float(out.split("wall ")[-1])
            samples[workers].append(n / wall)
    rates = {}
    for workers, values in samples.items():
        rates[workers] = statistics.median(values)
        spread = ", ".join(f"{v:.2f}" for v in values)
        print(f"workers={workers}: {rates[workers]:.2f} trials/s (median of {spread})")
    print(f"ratio 2/1 workers: {rates[2] / rates[1]:.2f}x")


if __name__ == "__main__":
    main()
