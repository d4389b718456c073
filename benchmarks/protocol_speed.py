"""Trials per second of the protocol runner with 1 and 2 workers, and their ratio.

Not a test. Runs a fixed subset of protocols/paper.toml -- both conditions at
the offsets 0, 10, 20 and 30 mm, ``--runs`` (default 2) runs each -- through
``run_protocol`` into a temporary folder (store, traces and all), ``--repeats``
times per worker count, and prints the medians::

    python benchmarks/protocol_speed.py [--runs 2] [--repeats 3]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import tempfile
import time
from pathlib import Path

from pegexp.experiment.runner import run_protocol
from pegexp.experiment.schema import load_protocol

PAPER = Path(__file__).resolve().parents[1] / "protocols" / "paper.toml"
OFFSETS_MM = (0.0, 10.0, 20.0, 30.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=2, help="runs per offset and condition")
    parser.add_argument("--repeats", type=int, default=3, help="repeats per worker count")
    args = parser.parse_args()
    paper = load_protocol(PAPER)
    design = dataclasses.replace(paper.design, offsets_x_mm=OFFSETS_MM, runs=args.runs)
    protocol = dataclasses.replace(paper, name="speed", design=design)
    n = len(protocol.conditions) * len(OFFSETS_MM) * args.runs
    print(f"{n} trials of {PAPER.name} (offsets {OFFSETS_MM} mm, {args.runs} run(s) each)")
    rates = {}
    for workers in (1, 2):
        samples = []
        for _ in range(args.repeats):
            with tempfile.TemporaryDirectory() as tmp:
                start = time.perf_counter()
                summary = run_protocol(protocol, Path(tmp) / "r", workers=workers)
                wall = time.perf_counter() - start
            assert summary.complete
            samples.append(n / wall)
        rates[workers] = statistics.median(samples)
        spread = ", ".join(f"{s:.2f}" for s in samples)
        print(f"workers={workers}: {rates[workers]:.2f} trials/s (median of {spread})")
    print(f"ratio 2/1 workers: {rates[2] / rates[1]:.2f}x")


if __name__ == "__main__":
    main()
