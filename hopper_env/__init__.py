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

from hopper_env._core import (
    DEFAULT_DT,
    DEFAULT_MAX_PENETRATION,
    STATE_NAMES,
    AnalyticController,
    Params,
    Simulator,
    __version__,
    balance_gains,
    balanced_q1,
    foot_path,
    plan_hop,
    sine_reference,
)

__all__ = [
    "DEFAULT_DT",
    "DEFAULT_MAX_PENETRATION",
    "STATE_NAMES",
    "AnalyticController",
    "Params",
    "Simulator",
    "__version__",
    "balance_gains",
    "balanced_q1",
    "foot_path",
    "plan_hop",
    "sine_reference",
]
