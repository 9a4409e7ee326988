"""Gymnasium environments: `hopper_env/Balance-v0`, `-v1` and `hopper_env/Hop-v0`, `-v1`."""

from hopper_env.envs.single import BalanceEnv, BalanceV1Env, HopEnv, HopperEnv, HopV1Env
from hopper_env.envs.vector import (
    BalanceV1VectorEnv,
    BalanceVectorEnv,
    HopperVectorEnv,
    HopV1VectorEnv,
    HopVectorEnv,
)

__all__ = [
    "BalanceEnv",
    "BalanceV1Env",
    "BalanceV1VectorEnv",
    "BalanceVectorEnv",
    "HopEnv",
    "HopV1Env",
    "HopV1VectorEnv",
    "HopVectorEnv",
    "HopperEnv",
    "HopperVectorEnv",
]
