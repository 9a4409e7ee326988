"""Gymnasium environments: `hopper_env/Balance-v0` and `hopper_env/Hop-v0`."""

from hopper_env.envs.single import BalanceEnv, HopEnv, HopperEnv
from hopper_env.envs.vector import BalanceVectorEnv, HopperVectorEnv, HopVectorEnv

__all__ = [
    "BalanceEnv",
    "BalanceVectorEnv",
    "HopEnv",
    "HopVectorEnv",
    "HopperEnv",
    "HopperVectorEnv",
]
