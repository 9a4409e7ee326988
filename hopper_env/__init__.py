"""hopper_env: the planar one-joint knee-leg hopper of Azad & Featherstone.

A Rust simulator of the floating-base two-link hopper (paper eqs 1–4) on a
compliant ground with Coulomb friction and tangential deformation (eq 7),
stepped in batches. This package re-exports the compiled core and adds only
what is Pythonic.

    >>> import numpy as np, hopper_env
    >>> sim = hopper_env.Simulator(4)            # 4 hoppers, paper parameters
    >>> sim.step(np.zeros(4), substeps=4)        # 1 ms at the default 0.25 ms step
    >>> sim.contact_force.shape
    (4, 2)
"""

import gymnasium as _gym

from hopper_env._core import (
    DEFAULT_DT,
    DEFAULT_MAX_PENETRATION,
    HOP_TOLERANCE,
    STATE_NAMES,
    AnalyticController,
    MassEstimates,
    Params,
    Simulator,
    __version__,
    balance_error,
    balance_gains,
    balanced_q1,
    foot_path,
    lane_width,
    plan_hop,
    rest_state,
    set_lane_width,
    sine_reference,
)

# Old versions stay registered (Gymnasium's convention); see each env's Version History.
for _id, _cls in (
    ("Balance-v0", "Balance"),
    ("Balance-v1", "BalanceV1"),
    ("Hop-v0", "Hop"),
    ("Hop-v1", "HopV1"),
    ("HopSequence-v0", "HopSequence"),
):
    if f"hopper_env/{_id}" not in _gym.registry:
        _gym.register(
            id=f"hopper_env/{_id}",
            entry_point=f"hopper_env.envs:{_cls}Env",
            vector_entry_point=f"hopper_env.envs:{_cls}VectorEnv",
            disable_env_checker=False,
        )

from hopper_env.policy import AnalyticPolicy  # noqa: E402  (needs the core above)

__all__ = [
    "DEFAULT_DT",
    "DEFAULT_MAX_PENETRATION",
    "HOP_TOLERANCE",
    "STATE_NAMES",
    "AnalyticController",
    "AnalyticPolicy",
    "MassEstimates",
    "Params",
    "Simulator",
    "__version__",
    "balance_error",
    "balance_gains",
    "balanced_q1",
    "foot_path",
    "lane_width",
    "plan_hop",
    "rest_state",
    "set_lane_width",
    "sine_reference",
]
