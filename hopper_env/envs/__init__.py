"""Gymnasium environments: `hopper_env/Balance-v0`, `-v1`, `hopper_env/Hop-v0`, `-v1` and
`hopper_env/HopSequence-v0`."""

from hopper_env.envs.single import BalanceEnv, BalanceV1Env, HopEnv, HopperEnv, HopSequenceEnv, HopV1Env
from hopper_env.envs.vector import (
    BalanceV1VectorEnv,
    BalanceVectorEnv,
    HopperVectorEnv,
    HopSequenceVectorEnv,
    HopV1VectorEnv,
    HopVectorEnv,
)

__all__ = [
    "BalanceEnv",
    "BalanceV1Env",
    "BalanceV1VectorEnv",
    "BalanceVectorEnv",
    "HopEnv",
    "HopSequenceEnv",
    "HopSequenceVectorEnv",
    "HopV1Env",
    "HopV1VectorEnv",
    "HopVectorEnv",
    "HopperEnv",
    "HopperVectorEnv",
]
