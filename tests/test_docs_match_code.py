"""The tables users read (env docstrings, docs/model.md) agree with the code's one
definition of each parameter, option and observation component."""

from __future__ import annotations

import inspect
import math
import re
from pathlib import Path

import numpy as np
import pytest

import hopper_env
from hopper_env._core import TaskBatch
from hopper_env.envs import BalanceEnv, BalanceV1Env, HopEnv, HopV1Env
from hopper_env.envs.core import OBS_HIGH, OBS_LOW, OBS_NAMES

ROOT = Path(__file__).resolve().parent.parent


def _number(text: str) -> float:
    """A table cell such as `−2π`, `0.375` or `$m_2 l_{c2}^2 = 1.96875$`."""
    text = text.strip().strip("$").replace("−", "-")
    text = text.split("=")[-1].strip()
    if text.endswith("π"):
        k = {"": "1", "-": "-1"}.get(text[:-1], text[:-1])
        return float(k) * math.pi
    m = re.fullmatch(r"([\d.]+) \\times 10\^\{?(-?\d+)\}?", text)
    return float(m.group(1)) * 10 ** int(m.group(2)) if m else float(text)


def _rows(doc: str, header: str) -> list[list[str]]:
    """The rows of the Markdown table that follows `header` in `doc`."""
    after = doc[doc.index(header) :]
    lines = [ln.strip() for ln in after.splitlines()[1:]]
    rows = []
    for ln in lines:
        if ln.startswith("|"):
            cells = [c.strip() for c in ln.strip("|").split("|")]
            if not set(cells[0]) <= set("-"):
                rows.append(cells)
        elif rows:
            break
    return rows[1:]  # without the header row


@pytest.mark.parametrize("cls", [BalanceEnv, BalanceV1Env, HopEnv, HopV1Env])
def test_observation_table_matches_the_core_layout_and_space(cls: type) -> None:
    rows = _rows(cls.__doc__, "## Observation Space")
    d = TaskBatch.observation_dim(cls.task, cls.version)
    assert [int(r[0]) for r in rows] == list(range(d)) and d <= len(OBS_NAMES)
    assert f"`Box({d},)`" in cls.__doc__
    env = cls()
    np.testing.assert_allclose([_number(r[2]) for r in rows], OBS_LOW[:d], rtol=1e-6)
    np.testing.assert_allclose([_number(r[3]) for r in rows], OBS_HIGH[:d], rtol=1e-6)
    np.testing.assert_array_equal(env.observation_space.low, OBS_LOW[:d])
    np.testing.assert_array_equal(env.observation_space.high, OBS_HIGH[:d])


@pytest.mark.parametrize(("cls", "task"), [(BalanceEnv, "balance"), (HopEnv, "hop")])
def test_arguments_table_lists_every_option_with_the_default_the_env_uses(cls: type, task: str) -> None:
    rows = {r[0].strip("`"): r for r in _rows(cls.__doc__, "## Arguments")}
    config = cls().config
    for opt in TaskBatch.options():
        assert opt["name"] in rows, opt["name"]
        default = opt[f"default_{task}"]
        if opt["kind"] == "params":
            assert cls(params=default).unwrapped.config == config
            continue
        assert config[opt["name"]] == pytest.approx(default), opt["name"]
        # Every documented option is a keyword the env accepts, with that value.
        assert cls(**{opt["name"]: default}).config == config
    assert set(rows) == {o["name"] for o in TaskBatch.options()} | {"render_mode"}


def test_params_defaults_and_docs_agree_with_the_one_parameter_list() -> None:
    p = hopper_env.Params()
    sig = inspect.signature(hopper_env.Params)
    assert list(sig.parameters) == hopper_env.Params.names
    assert {k: v.default for k, v in sig.parameters.items()} == p.to_dict()
    # docs/model.md lists each parameter with the paper's value (§1.5 and §3).
    text = (ROOT / "docs" / "model.md").read_text()
    for name, value in p.to_dict().items():
        m = re.search(rf"^\| `{name}` \|[^|]*\| ([^|]+) \|", text, re.M)
        assert m, f"docs/model.md has no row for `{name}`"
        assert _number(m.group(1)) == pytest.approx(value), name


def test_no_reference_points_outside_the_repository() -> None:
    # Files outside the repository that comments once cited; users cannot follow them.
    outside = re.compile("MODEL" + r"\.md|shared/" + "paper")
    sources = [
        p
        for d in ("rust", "hopper_env", "training", "tests", "benchmarks", "docs")
        for p in (ROOT / d).rglob("*")
    ]
    sources += [ROOT / "README.md", ROOT / "Makefile", ROOT / "pyproject.toml"]
    texts = {
        p: p.read_text()
        for p in sources
        if p.suffix in {".rs", ".py", ".pyi", ".md", ".toml", ""} and p.is_file()
    }
    assert [str(p.relative_to(ROOT)) for p, t in texts.items() if outside.search(t)] == []
