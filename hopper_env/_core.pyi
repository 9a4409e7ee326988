"""Type stub of the compiled core (`rust/hopper_py`)."""

from collections.abc import Sequence
from typing import Any, Final, final

import numpy as np
import numpy.typing as npt
from typing_extensions import Self

__all__ = [
    "DEFAULT_DT",
    "DEFAULT_MAX_PENETRATION",
    "STATE_NAMES",
    "AnalyticController",
    "Params",
    "Simulator",
    "TaskBatch",
    "__version__",
    "_params_from_dict",
    "balance_gains",
    "balanced_q1",
    "foot_path",
    "plan_hop",
    "sine_reference",
]

__version__: Final[str]
STATE_NAMES: Final[list[str]]
DEFAULT_DT: Final[float]
DEFAULT_MAX_PENETRATION: Final[float]

@final
class Params:
    """Model parameters (MODEL.md §1 and §3); defaults are the paper's values."""

    names: list[str]
    def __new__(
        cls,
        *,
        m1: float = 2.0,
        m2: float = 14.0,
        l1: float = 0.5,
        l2: float = 0.75,
        lc1: float = 0.0,
        lc2: float = 0.375,
        i1: float = 0.0,
        i2: float = 1.96875,
        g: float = 9.81,
        kn: float = 8.5e6,
        kt: float = 12.75e6,
        dn: float = 3.1e5,
        dt: float = 3.1e5,
        mu: float = 0.4,
    ) -> Self: ...
    @property
    def m1(self) -> float: ...
    @property
    def m2(self) -> float: ...
    @property
    def l1(self) -> float: ...
    @property
    def l2(self) -> float: ...
    @property
    def lc1(self) -> float: ...
    @property
    def lc2(self) -> float: ...
    @property
    def i1(self) -> float: ...
    @property
    def i2(self) -> float: ...
    @property
    def g(self) -> float: ...
    @property
    def kn(self) -> float: ...
    @property
    def kt(self) -> float: ...
    @property
    def dn(self) -> float: ...
    @property
    def dt(self) -> float: ...
    @property
    def mu(self) -> float: ...
    def to_dict(self) -> dict[str, float]: ...
    def replace(self, **changes: float) -> Params: ...
    def __reduce__(self) -> tuple[Any, tuple[dict[str, float]]]: ...
    def __eq__(self, other: object, /) -> bool: ...

def _params_from_dict(d: dict[str, float]) -> Params: ...

@final
class Simulator:
    """N independent hoppers stepped together in Rust (the GIL is released while stepping)."""

    def __new__(
        cls,
        num_systems: int,
        params: Params | Sequence[Params] | None = None,
        *,
        dt: float = ...,  # DEFAULT_DT
        max_penetration: float = ...,  # DEFAULT_MAX_PENETRATION
        num_threads: int = 0,
    ) -> Self: ...
    @property
    def num_systems(self) -> int: ...
    def __len__(self) -> int: ...
    @property
    def dt(self) -> float: ...
    @property
    def max_penetration(self) -> float: ...
    @property
    def num_threads(self) -> int: ...
    def get_params(self, index: int) -> Params: ...
    def set_params(self, params: Params, indices: Sequence[int] | None = None) -> None: ...
    def get_state(self, out: npt.NDArray[np.float64] | None = None) -> npt.NDArray[np.float64]: ...
    def set_state(self, state: npt.NDArray[np.float64], indices: Sequence[int] | None = None) -> None: ...
    def step(self, torque: npt.NDArray[np.float64], substeps: int = 1) -> None: ...
    @property
    def contact_force(self) -> npt.NDArray[np.float64]: ...
    @property
    def in_contact(self) -> npt.NDArray[np.bool_]: ...
    @property
    def slipping(self) -> npt.NDArray[np.bool_]: ...
    @property
    def diverged(self) -> npt.NDArray[np.bool_]: ...
    def divergence(self, index: int) -> str | None: ...
    @property
    def foot_position(self) -> npt.NDArray[np.float64]: ...
    @property
    def knee_position(self) -> npt.NDArray[np.float64]: ...
    @property
    def com_position(self) -> npt.NDArray[np.float64]: ...
    @property
    def com_velocity(self) -> npt.NDArray[np.float64]: ...
    @property
    def X(self) -> npt.NDArray[np.float64]: ...
    @property
    def X_dot(self) -> npt.NDArray[np.float64]: ...
    @property
    def L(self) -> npt.NDArray[np.float64]: ...
    @property
    def L_com(self) -> npt.NDArray[np.float64]: ...
    @property
    def energy(self) -> npt.NDArray[np.float64]: ...

def balance_gains(q1d: float, q2d: float, params: Params | None = None) -> dict[str, float]: ...
def balanced_q1(q2: float, params: Params | None = None) -> float: ...

@final
class AnalyticController:
    """The paper's analytic controller for a batch of hoppers, as a policy."""

    def __new__(
        cls,
        num_systems: int,
        params: Params | None = None,
        *,
        control_period: float = 1e-3,
        torque_limit: float = 400.0,
    ) -> Self: ...
    @property
    def num_systems(self) -> int: ...
    def __len__(self) -> int: ...
    @property
    def control_period(self) -> float: ...
    @property
    def torque_limit(self) -> float: ...
    def set_balance(self, q2: float = 0.0, indices: Sequence[int] | None = None) -> None: ...
    def set_hop(
        self,
        length: float,
        start_q2: float = 0.0,
        landing_q2: float = 0.0,
        indices: Sequence[int] | None = None,
    ) -> None: ...
    def set_hop_from(
        self,
        launch_state: Sequence[float],
        length: float,
        start_q2: float = 0.0,
        landing_q2: float = 0.0,
        correct: bool = True,
        indices: Sequence[int] | None = None,
    ) -> None: ...
    def set_sine(
        self, rho: float, omega: float, q2: float = 0.0, indices: Sequence[int] | None = None
    ) -> None: ...
    def reset(self, indices: Sequence[int] | None = None) -> None: ...
    def phases(self) -> list[str]: ...
    def hop_plan(self, index: int) -> dict[str, Any] | None: ...
    def act(
        self,
        state: npt.NDArray[np.float64],
        contact: npt.NDArray[np.bool_],
        out: npt.NDArray[np.float64] | None = None,
    ) -> npt.NDArray[np.float64]: ...

def plan_hop(
    length: float,
    start_q2: float = 0.0,
    landing_q2: float = 0.0,
    params: Params | None = None,
    *,
    control_period: float = 1e-3,
    torque_limit: float = 400.0,
) -> dict[str, Any]: ...
def foot_path(
    t: npt.NDArray[np.float64], x_start: float, length: float, duration: float
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
def sine_reference(
    t: npt.NDArray[np.float64],
    rho: float,
    omega: float,
    q2: float = 0.0,
    params: Params | None = None,
) -> dict[str, npt.NDArray[np.float64]]: ...

@final
class TaskBatch:
    """The Rust side of the Gymnasium environments (see `hopper_env.envs`)."""

    obs_dim: int
    reward_terms: list[str]
    metric_names: list[str]
    def __new__(
        cls,
        num_envs: int,
        task: str,
        options: dict[str, Any] | None = None,
        *,
        num_threads: int = 1,
    ) -> Self: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def control_period(self) -> float: ...
    @property
    def torque_limit(self) -> float: ...
    @property
    def max_episode_steps(self) -> int: ...
    @property
    def dt(self) -> float: ...
    @property
    def params(self) -> Params: ...
    def config(self) -> dict[str, Any]: ...
    def reset(
        self,
        index: int,
        obs: npt.NDArray[np.float32],
        seed: int | None = None,
        target: float | None = None,
        state: Sequence[float] | None = None,
    ) -> None: ...
    def step(
        self,
        actions: npt.NDArray[np.float64],
        same_step: bool,
        obs: npt.NDArray[np.float32],
        reward: npt.NDArray[np.float64],
        terminated: npt.NDArray[np.bool_],
        truncated: npt.NDArray[np.bool_],
        terms: npt.NDArray[np.float64],
        ended: npt.NDArray[np.bool_],
        metrics: npt.NDArray[np.float64],
        final_obs: npt.NDArray[np.float32],
        diverged: npt.NDArray[np.bool_],
    ) -> None: ...
    def state(self, index: int) -> npt.NDArray[np.float64]: ...
    def render_data(self, index: int) -> dict[str, Any]: ...
    def episode_params(self, index: int) -> Params: ...
