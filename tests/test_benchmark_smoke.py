"""The benchmark scripts run end to end with tiny budgets; the NumPy peer agrees with Rust."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import hopper_env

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
    # (N, threads, lanes): the widest lanes everywhere, and each narrower width at the largest N.
    widest = hopper_env.lane_width()
    narrower = [("8", "1", str(w)) for w in (1, 4, 8) if w < widest]
    expected = [
        ("1", "1", str(widest)),
        ("1", "2", str(widest)),
        *narrower,
        ("8", "1", str(widest)),
        ("8", "2", str(widest)),
    ]
    assert [tuple(r[:3]) for r in rows] == expected, out
    assert all(float(r[3].replace(",", "")) > 0 for r in rows)


def test_bench_envs_smoke() -> None:
    out = run_script("bench_envs.py", "--min-time", "0.05", "--sizes", "1", "4")
    rows = [line for line in out.splitlines() if line.startswith("hopper_env Balance-v0")]
    assert len(rows) == 2, out
