"""Gymnasium environments: `hopper_env/Balance-v0`, `hopper_env/Balance-v1` and `hopper_env/Hop-v0`."""

from hopper_env.envs.single import BalanceEnv, BalanceV1Env, HopEnv, HopperEnv
from hopper_env.envs.vector import BalanceV1VectorEnv, BalanceVectorEnv, HopperVectorEnv, HopVectorEnv

__all__ = [
    "BalanceEnv",
    "BalanceV1Env",
    "BalanceV1VectorEnv",
    "BalanceVectorEnv",
    "HopEnv",
    "HopVectorEnv",
    "HopperEnv",
    "HopperVectorEnv",
]
