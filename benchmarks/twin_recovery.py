"""Parameter recovery of ``pegexp fit-operator``: a synthetic person with known profile
values records trials, the fit gets them back, and we see whether its intervals cover
the truth, and how long it took.

    python benchmarks/twin_recovery.py --out /tmp/recovery            (70 trials, 4 fields)
    python benchmarks/twin_recovery.py --out /tmp/recovery-pop --population

The person is the synthetic expert with non-default visual delay, Fitts slope, motor
noise and force compensation (``TRUE``), recorded by ``pegexp run`` into a results
folder as any operator's trials are (the paper's design: 7 offsets x 10 runs, shared
control). ``--population`` records two subjects drawn from ``[operator.population.
expert]`` spreads around those values instead; their drawn values (run.json) are the
truth. The fit runs as a user runs it, ``pegexp fit-operator``, in a fresh
interpreter, and its wall time is what it printed to the clock here.
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import time
from pathlib import Path

TRUE = {
    "visual_delay_s": 0.3,
    "fitts_b_s_per_bit": 0.2,
    "motor_noise_fraction": 0.1,
    "force_compensation": 0.5,
}
SPREAD_SHARE = 0.15  # a population's sd, as a share of each true value


def person_protocol(runs: int, offsets: list[float], population: bool, seed: int) -> str:
    lines = [
        'name = "twin-recovery"',
        f"seed = {seed}",
        "[design]",
        f"offsets_x_mm = [{', '.join(f'{x:g}' for x in offsets)}]",
        f"runs = {runs}",
        f"subjects = {2 if population else 0}",
        "[conditions.shared]",
        'policy = "uncertainty"',
        "filter_time_constant_s = 0.08",
        'operator = "expert"',
    ]
    if population:
        lines.append("[operator.population.expert]")
        for field, value in TRUE.items():
            sd = SPREAD_SHARE * value
            lines.append(f'{field} = {{ dist = "normal", mean = {value}, sd = {sd:.4g} }}')
    else:
        lines.append("[operator.expert]")
        lines += [f"{field} = {value}" for field, value in TRUE.items()]
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="folder for the run and the fit")
    parser.add_argument("--runs", type=int, default=10, help="runs per offset (10: 70 trials)")
    parser.add_argument("--offsets-mm", default="0,5,10,15,20,25,30", help="lateral offsets")
    parser.add_argument("--population", action="store_true", help="two subjects, fitted apart")
    parser.add_argument("--fields", default=",".join(TRUE), help="fields to fit")
    parser.add_argument("--design", type=int, default=None, help="candidates (fit-operator's)")
    parser.add_argument("--seed", type=int, default=777, help="the person protocol's seed")
    args = parser.parse_args()
    offsets = [float(x) for x in args.offsets_mm.split(",")]
    args.out.mkdir(parents=True, exist_ok=True)
    protocol = args.out / "person.toml"
    protocol.write_text(person_protocol(args.runs, offsets, args.population, args.seed))
    person = args.out / "person"
    pegexp = [sys.executable, "-m", "pegexp"]
    subprocess.run([*pegexp, "run", str(protocol), "--out", str(person)], check=True)
    fit = [*pegexp, "fit-operator", str(person), "--fields", args.fields]
    if args.population:
        fit.append("--population")
    if args.design is not None:
        fit += ["--design", str(args.design)]
    started = time.perf_counter()
    subprocess.run(fit, check=True, stdout=subprocess.DEVNULL)
    wall_s = time.perf_counter() - started
    run = json.loads((person / "run.json").read_text())
    truths = {
        f"subject {s['subject']}": {f: s["expert"][f] for f in TRUE}
        for s in run.get("subjects", [])
    } or {"person": TRUE}
    rows = list(csv.DictReader(((person / "fit") / "fit.csv").read_text().splitlines()))
    n_trials = int(rows[0]["trials"])
    print(f"fit of {len(truths)} person(s), {n_trials} trials each: {wall_s:.0f} s wall")
    print("| person | field | true | estimate | 95 % interval | covered |")
    print("|:--|:--|--:|--:|:--|:--|")
    covered = 0
    for row in rows:
        person_name = row["person"] if row["person"] in truths else next(iter(truths))
        true = truths[person_name][row["field"]]
        lo, hi = float(row["low"]), float(row["high"])
        ok = lo <= true <= hi
        covered += ok
        print(
            f"| {row['person']} | {row['field']} | {true:.4g} | {float(row['estimate']):.4g} "
            f"| [{lo:.4g}, {hi:.4g}] | {'yes' if ok else 'NO'} |"
        )
    print(f"{covered} of {len(rows)} intervals cover the true value")


if __name__ == "__main__":
    main()
