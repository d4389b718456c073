"""Every script in benchmarks/ runs to its end at a tiny size (a smoke test: the numbers
they print are not checked; a benchmark that cannot run is worse than none).

Each script runs in its own interpreter from the repository's root, as its docstring
says to call it. Adding a script to benchmarks/ without a line here fails
:func:`test_every_benchmark_has_a_smoke_run`.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BENCHMARKS = ROOT / "benchmarks"

# script -> its arguments at a tiny size (one trial, one repeat, few calls)
QUICK = {
    "autonomous_table.py": ["--runs", "1", "--offsets-mm", "0"],
    "online_estimation.py": [
        "--runs",
        "1",
        "--offsets-mm",
        "10",
        "--scale",
        "0.01",
        "--repeat",
        "1",
    ],
    "trial_speed.py": ["--repeats", "1", "--warm-ups", "1"],
    "render_speed.py": ["--size", "64x48", "--fps", "2", "--repeats", "1"],
    "trajectory_speed.py": ["--calls", "20", "--repeats", "1"],
    "env_overhead.py": ["--repeats", "1"],
    # two trials recorded, then a one-field fit on four candidates (ten simulations)
    "twin_recovery.py": [
        "--out",
        "{tmp}",
        "--runs",
        "1",
        "--offsets-mm",
        "0,30",
        "--fields",
        "visual_delay_s",
        "--design",
        "4",
    ],
}
# three fresh interpreters, one of them starting a Dask LocalCluster: tens of seconds
SLOW = {
    "protocol_speed.py": ["--runs", "1", "--repeats", "1", "--offsets-mm", "0"],
    # seven trials by the scripted person in headless Chromium, then two pegexp runs
    "station_pilot.py": ["--out", "{tmp}", "--runs", "1"],
    # the expert and one field at its two ends, on the paper's seven offsets once
    "twin_sensitivity.py": ["--out", "{tmp}", "--runs", "1", "--fields", "tremor_mm"],
}


def _run(script: str, arguments: list[str], tmp: Path) -> None:
    arguments = [a.replace("{tmp}", str(tmp)) for a in arguments]
    done = subprocess.run(
        [sys.executable, str(BENCHMARKS / script), *arguments],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, f"{script} failed:\n{done.stderr[-3000:]}"
    assert done.stdout.strip(), f"{script} printed nothing"


def test_every_benchmark_has_a_smoke_run():
    scripts = {p.name for p in BENCHMARKS.glob("*.py")}
    assert scripts == set(QUICK) | set(SLOW)


@pytest.mark.parametrize("script", sorted(QUICK))
def test_benchmark_runs_at_a_tiny_size(script, tmp_path):
    _run(script, QUICK[script], tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("script", sorted(SLOW))
def test_slow_benchmark_runs_at_a_tiny_size(script, tmp_path):
    _run(script, SLOW[script], tmp_path)
