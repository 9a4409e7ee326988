"""The benchmark scripts run end to end with tiny budgets; the NumPy peer agrees with Rust."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run_script(script: str, *args: str) -> str:
    return subprocess.run(
        [sys.executable, f"benchmarks/{script}", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
    ).stdout


def test_bench_simulator_smoke() -> None:
    out = run_script("bench_simulator.py", "--min-time", "0.01", "--sizes", "1", "8")
    match = re.search(r"agrees with Rust to (\S+)", out)
    assert match is not None, out
    assert float(match.group(1)) < 1e-10, out
    rows = [line.split() for line in out.splitlines() if re.match(r"\s+\d+\s+[12]\s", line)]
    assert [(r[0], r[1]) for r in rows] == [("1", "1"), ("1", "2"), ("8", "1"), ("8", "2")], out
    assert all(float(r[2].replace(",", "")) > 0 for r in rows)


def test_bench_envs_smoke() -> None:
    out = run_script("bench_envs.py", "--min-time", "0.05", "--sizes", "1", "4")
    rows = [line for line in out.splitlines() if line.startswith("hopper_env Balance-v0")]
    assert len(rows) == 2, out
