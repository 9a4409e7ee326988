"""`python -m hopper_env.paper` regenerates every figure and the table."""

from __future__ import annotations

from pathlib import Path

from hopper_env import paper


def test_paper_figures_and_table(tmp_path: Path, capsys) -> None:
    paper.main([str(tmp_path), "--lengths", "0.5"])
    for name in (
        "fig2_balance",
        "fig3_sine",
        "fig4_launch",
        "fig5_forces",
        "fig6_flight",
        "fig7_landing",
    ):
        f = tmp_path / f"{name}.png"
        assert f.exists() and f.stat().st_size > 10_000, name
    table = (tmp_path / "table.md").read_text()
    assert "launch end state" in table and "hop 0.5 m: flight time" in table
    assert "(FAIL)" not in table
    assert "| quantity |" in capsys.readouterr().out
