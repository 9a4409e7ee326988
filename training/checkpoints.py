"""A run's periodic checkpoints, named as SB3's `CheckpointCallback` names them
(``name_prefix="model"``, ``save_vecnormalize=True``): ``RUN/checkpoints/model_<N>_steps.zip``
with its normalisation statistics ``model_vecnormalize_<N>_steps.pkl`` beside it, N the
env steps. `training.train` writes them through the callback, `training.robust_search`
writes them in the same form, `training.select_checkpoint` and `training.compare` read
them."""

from __future__ import annotations

import re
from pathlib import Path

FOLDER = "checkpoints"
PREFIX = "model"  # the callback's name_prefix
_MODEL = re.compile(rf"{PREFIX}_(\d+)_steps\.zip")


def steps(path: Path) -> int | None:
    """The env steps of a periodic checkpoint's model file, None for any other path."""
    m = _MODEL.fullmatch(path.name)
    return int(m[1]) if m else None


def model_path(run: Path, env_steps: int) -> Path:
    """Where the checkpoint of `run` after `env_steps` env steps lies."""
    return run / FOLDER / f"{PREFIX}_{env_steps}_steps.zip"


def stats_path(model: Path) -> Path:
    """The normalisation statistics saved with the checkpoint `model`."""
    n = steps(model)
    if n is None:
        raise ValueError(f"{model} is not a periodic checkpoint (model_<N>_steps.zip)")
    return model.with_name(f"{PREFIX}_vecnormalize_{n}_steps.pkl")


def in_run(run: Path) -> list[Path]:
    """The periodic checkpoints of `run`, in the order they were saved."""
    found = [p for p in (run / FOLDER).glob(f"{PREFIX}_*_steps.zip") if steps(p) is not None]
    return sorted(found, key=lambda p: steps(p) or 0)
