"""Type stub of the compiled core (`rust/hopper_py`)."""

from collections.abc import Sequence
from typing import Any, Final, final

import numpy as np
import numpy.typing as npt
from typing_extensions import Self

__all__ = [
    "DEFAULT_DT",
    "DEFAULT_MAX_PENETRATION",
    "HOP_TOLERANCE",
    "STATE_BOUNDS",
    "STATE_NAMES",
    "AnalyticController",
    "MassEstimates",
    "Params",
    "Simulator",
    "TaskBatch",
    "__version__",
    "_controller_from_snapshot",
    "_mass_estimates_from_snapshot",
    "_params_from_dict",
    "_simulator_from_snapshot",
    "_task_batch_from_snapshot",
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

__version__: Final[str]
"""Version of the compiled core (its crate version)."""
STATE_NAMES: Final[list[str]]
"""Names of the 9 state components: x, y, q1, q2, xdot, ydot, q1dot, q2dot, u."""
STATE_BOUNDS: Final[list[float]]
"""Largest physical magnitude of each state component (10 km, 10⁴ rad, 1 km/s, 10⁴ rad/s,
1 m); `set_state` refuses states beyond them and a step that reaches them is flagged."""
DEFAULT_DT: Final[float]
"""Default physics step [s] (RK4, 0.25 ms)."""
DEFAULT_MAX_PENETRATION: Final[float]
"""Default ground penetration [m] beyond which a system is flagged diverged (5 cm)."""
HOP_TOLERANCE: Final[float]
"""A hop succeeds when it lands, rebalances and settles within this of the requested
length [m] (3 cm): Hop-v1's success, the robust controller's planner and study."""

@final
class Params:
    """Model parameters (docs/model.md §1 and §3); defaults are the paper's values.

    Immutable, picklable and compared by value. Every value is checked at construction:
    a non-finite or non-physical value raises ValueError naming the parameter.
    """

    names: list[str]
    """Names of all parameters, in constructor order."""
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
    ) -> Self:
        """Keyword-only. Raises ValueError naming the first invalid parameter: m1, m2, l1, l2,
        i2, kn, kt, dn, dt must be positive; lc1, lc2, i1, g, mu non-negative; all finite."""
    @property
    def m1(self) -> float:
        """Mass of the lower link [kg]; with lc1 = 0 a point mass at the foot."""
    @property
    def m2(self) -> float:
        """Mass of the upper link [kg]."""
    @property
    def l1(self) -> float:
        """Length of the lower link, foot to knee [m]."""
    @property
    def l2(self) -> float:
        """Length of the upper link [m]; used for drawing and the fall check only."""
    @property
    def lc1(self) -> float:
        """Distance from the foot to the lower link's CoM [m]."""
    @property
    def lc2(self) -> float:
        """Distance from the knee to the upper link's CoM [m]."""
    @property
    def i1(self) -> float:
        """Moment of inertia of the lower link about its CoM [kg m²]."""
    @property
    def i2(self) -> float:
        """Moment of inertia of the upper link about its CoM [kg m²] (the paper prints m2 lc2²)."""
    @property
    def g(self) -> float:
        """Gravitational acceleration [m/s²]."""
    @property
    def kn(self) -> float:
        """Normal contact stiffness Kn [N/m^1.5] (eq 7)."""
    @property
    def kt(self) -> float:
        """Tangential contact stiffness Kt [N/m^1.5] (eq 7)."""
    @property
    def dn(self) -> float:
        """Normal contact damping Dn [N s/m^1.5] (eq 7)."""
    @property
    def dt(self) -> float:
        """Tangential contact damping Dt [N s/m^1.5] (eq 7)."""
    @property
    def mu(self) -> float:
        """Coulomb friction coefficient µ [-]."""
    def to_dict(self) -> dict[str, float]:
        """The parameters as a dict `{name: value}`, in `names` order."""
    def replace(self, **changes: float) -> Params:
        """A copy with some parameters changed, validated like the constructor.

        Raises TypeError for an unknown parameter name and ValueError for an invalid value.
        """
    def __reduce__(self) -> tuple[Any, tuple[dict[str, float]]]:
        """Pickle support: rebuilt from `to_dict()` by `_params_from_dict`."""
    def __eq__(self, other: object, /) -> bool:
        """Equal when every parameter is equal."""

def _simulator_from_snapshot(snapshot: bytes, num_threads: int) -> Simulator:
    """A Simulator from `get_snapshot()` bytes (what unpickling calls)."""

def _task_batch_from_snapshot(snapshot: bytes, num_threads: int) -> TaskBatch:
    """A TaskBatch from `get_snapshot()` bytes (what unpickling calls)."""

def _controller_from_snapshot(snapshot: bytes, _unused: object = None) -> AnalyticController:
    """An AnalyticController from `get_snapshot()` bytes (what unpickling calls)."""

def _mass_estimates_from_snapshot(snapshot: bytes) -> MassEstimates:
    """MassEstimates from `get_snapshot()` bytes (what unpickling calls)."""

def _params_from_dict(d: dict[str, float]) -> Params:
    """Rebuilds Params from a `to_dict()` dict (used by pickle); raises like the constructor."""

@final
class Simulator:
    """N independent hoppers stepped together in Rust (the GIL is released while stepping).

    Each system has its own Params and a 9-component state (x, y, q1, q2, ẋ, ẏ, q̇1, q̇2, u)
    (`STATE_NAMES`); all start upright, at rest, with the foot on the ground surface.
    """

    def __new__(
        cls,
        num_systems: int,
        params: Params | Sequence[Params] | None = None,
        *,
        dt: float = ...,  # DEFAULT_DT
        max_penetration: float = ...,  # DEFAULT_MAX_PENETRATION
        num_threads: int = 0,
    ) -> Self:
        """`num_systems` hoppers with `params` (one Params for all, a sequence of one per system,
        or None for the paper's values), physics step `dt` [s] in (0, 0.01] and divergence bound
        `max_penetration` [m]; `num_threads` 0 uses all cores, 1 steps serially.

        Raises ValueError for num_systems < 1, num_threads < 0, a params sequence of the wrong
        length or an invalid dt / max_penetration; TypeError when params is neither form.
        """
    @property
    def num_systems(self) -> int:
        """Number of systems N."""
    def __len__(self) -> int:
        """Number of systems N."""
    def get_snapshot(self) -> bytes:
        """The exact state of every system, as bytes: `set_snapshot` (or pickling, `copy.deepcopy`)
        on it gives a copy that continues bit-identically."""
    def set_snapshot(self, snapshot: bytes) -> None:
        """Restores `get_snapshot()` bytes of every system of the same size, all or nothing.
        Raises ValueError for bytes that are not such a snapshot or a size mismatch."""
    def __reduce__(self) -> tuple[Any, tuple[bytes, int | None]]: ...
    @property
    def dt(self) -> float:
        """Physics step [s]."""
    @property
    def max_penetration(self) -> float:
        """Penetration beyond which a system is flagged diverged [m]."""
    @property
    def num_threads(self) -> int:
        """Worker threads used for large batches."""
    def get_params(self, index: int) -> Params:
        """Parameters of system `index`; IndexError when it is out of range."""
    def set_params(self, params: Params, indices: Sequence[int] | None = None) -> None:
        """Replaces the parameters of the systems in `indices` (all when None); the states are kept.

        Raises IndexError for an index out of range.
        """
    def get_state(self, out: npt.NDArray[np.float64] | None = None) -> npt.NDArray[np.float64]:
        """States as a new float64 array of shape (N, 9) `(x, y, q1, q2, ẋ, ẏ, q̇1, q̇2, u)`, or
        written into `out` (float64, shape (N, 9)) and returned.

        Raises TypeError when `out` is not a float64 2-D array, ValueError for a wrong shape.
        """
    def set_state(self, state: npt.NDArray[np.float64], indices: Sequence[int] | None = None) -> None:
        """Sets the states of `indices` (all when None) from a float64 array of shape
        (len(indices), 9), or (9,) for one index; clears their diverged flag.

        All rows are checked before any is written: TypeError for a non-float64 array,
        ValueError for a wrong shape or a non-finite value (naming the system and component),
        IndexError for an index out of range.
        """
    def step(self, torque: npt.NDArray[np.float64], substeps: int = 1) -> None:
        """Advances every system by `substeps` physics steps of `dt` with its knee torque [N m]
        from `torque` (float64, shape (N,)) held constant; diverged systems stay frozen.

        The GIL is released while stepping. Nothing moves if any input is bad: TypeError for a
        wrong dtype, ValueError for a wrong shape, a non-finite torque or substeps < 1.
        """
    @property
    def contact_force(self) -> npt.NDArray[np.float64]:
        """Ground force on each foot `(Fx, Fy)` [N], float64 shape (N, 2)."""
    @property
    def in_contact(self) -> npt.NDArray[np.bool_]:
        """Normal force positive (eq 7), bool shape (N,)."""
    @property
    def slipping(self) -> npt.NDArray[np.bool_]:
        """In contact with the friction force on the cone, |Fx| = µ Fy; bool shape (N,)."""
    @property
    def diverged(self) -> npt.NDArray[np.bool_]:
        """Diverged (non-finite state or penetration past `max_penetration`), bool shape (N,);
        such a system is frozen at its last good state until `set_state`."""
    def divergence(self, index: int) -> str | None:
        """Why system `index` diverged: "non-finite", "penetration", "out-of-bounds" (beyond
        `STATE_BOUNDS`), "unstable" (a step the integrator cannot resolve, or energy above
        what the start and the knee's work supply), or None; IndexError when out of range."""
    @property
    def foot_position(self) -> npt.NDArray[np.float64]:
        """Foot position `(x, y)` [m], float64 shape (N, 2)."""
    @property
    def knee_position(self) -> npt.NDArray[np.float64]:
        """Knee position `(x, y)` [m], float64 shape (N, 2)."""
    @property
    def com_position(self) -> npt.NDArray[np.float64]:
        """CoM position `(x, y)` [m], float64 shape (N, 2)."""
    @property
    def com_velocity(self) -> npt.NDArray[np.float64]:
        """CoM velocity `(ẋ, ẏ)` [m/s], float64 shape (N, 2)."""
    @property
    def X(self) -> npt.NDArray[np.float64]:
        """`X`, the CoM's horizontal offset from the foot, eq (8) [m], shape (N,)."""
    @property
    def X_dot(self) -> npt.NDArray[np.float64]:
        """`Ẋ`, rate of `X` (the foot's own velocity excluded) [m/s], shape (N,)."""
    @property
    def L(self) -> npt.NDArray[np.float64]:
        """`L`, angular momentum about the foot, eq (9) [kg m²/s], shape (N,)."""
    @property
    def L_com(self) -> npt.NDArray[np.float64]:
        """Angular momentum about the CoM [kg m²/s] (conserved in flight), shape (N,)."""
    @property
    def energy(self) -> npt.NDArray[np.float64]:
        """Mechanical energy, kinetic plus gravitational (zero with the CoM at y = 0) [J],
        shape (N,); the ground's elastic energy is not included."""

def balance_gains(q1d: float, q2d: float, params: Params | None = None) -> dict[str, float]:
    """Balance-controller gains of eq (17) for the balanced configuration `(q1d, q2d)` [rad].

    Returns a dict with `q1d, q2d, p` [1/s], `kp, kd, kdd, kv, kx` and `tau_d` [N m]. Raises
    ValueError for a configuration that is not balanced, violates eq (16) or has K = 0.
    """

def rest_state(q2: float, params: Params | None = None) -> npt.NDArray[np.float64]:
    """At rest in the balanced configuration with knee angle `q2` [rad], the foot at x = 0
    on the ground at its static penetration (c g / Kn)^(2/3): a state of shape (9,).
    Raises ValueError for a non-finite `q2` or invalid `params`."""

def balance_error(states: npt.NDArray[np.float64], q2d: float, params: Params | None = None) -> Any:
    """Balance error ‖(q1 − q1d, q2 − q2d, q̇1, q̇2)‖ of each state (shape (8,) or (9,): a
    float; (N, 8) or (N, 9): an array of N) against the balanced configuration with knee
    angle `q2d` [rad]. The tasks' recovery and rebalance and the planner's landings use
    this norm. Raises ValueError for any other shape."""

def lane_width() -> int:
    """Lanes the core steps systems in: the widest this CPU has (8 with AVX-512, 4 with
    AVX2, else 1), at most the width set by `set_lane_width`."""

def set_lane_width(width: int) -> None:
    """Steps systems in at most `width` lanes (1, 4 or 8) from now on, in the whole process.
    Results are bit-identical at every width: this is for benchmarks and tests that
    compare the widths on one machine. Raises ValueError for any other width."""

def balanced_q1(q2: float, params: Params | None = None) -> float:
    """The `q1` [rad] that balances knee angle `q2` [rad] (X = 0, eq 8), with the CoM above the foot."""

@final
class MassEstimates:
    """Online estimates of how much heavier each robot is than the model `params`, from its
    observed motion and the knee torques applied (the knee row of the equations of
    motion, an instrumental-variable least-squares fit; docs/model.md §5.6)."""

    def __new__(
        cls, num_systems: int, params: Params | None = None, prior: float = 0.01, limit: float = 2.0
    ) -> Self:
        """`num_systems` estimates on the model `params` (default: the paper's), each 1
        until data outweighs `prior` [(N m s)²]; estimates stay within `[1/limit, limit]`.
        ValueError for a `prior` that is not positive or a `limit` below 1, MemoryError for
        more estimates than the memory holds."""
    def __len__(self) -> int:
        """Number of systems N."""
    def get_snapshot(self) -> bytes:
        """Every estimate's exact state (its sums and last observation) and the model, as bytes
        (`set_snapshot`; pickling and `copy.deepcopy` use it): a copy continues bit-identically."""
    def set_snapshot(self, snapshot: bytes) -> None:
        """Restores `get_snapshot()` bytes of as many estimates; all or nothing (ValueError
        for bytes that are not such a snapshot or hold another number)."""
    def __reduce__(self) -> tuple[Any, tuple[bytes]]: ...
    def factors(self) -> npt.NDArray[np.float64]:
        """The current estimate of each system's mass factor (true / model), shape (N,)."""
    def update(
        self,
        states: npt.NDArray[np.float64],
        tau: npt.NDArray[np.float64],
        z: npt.NDArray[np.float64],
        period: float,
    ) -> None:
        """Adds the control period that ends at observation `states` (float64 (N, 8) or
        (N, 9), the observation's first columns): torque `tau` [N m] (as applied, after the
        limit) was held over it for `period` [s], and `z` [N m] is the instrument, a torque
        computed from an earlier observation than the period's start (the torque of the
        period before, while balancing). The first period after a restart only records its
        observation. ValueError (nothing changed) for a wrong shape, a non-finite value or a
        period that is not positive."""
    def restart(self, states: npt.NDArray[np.float64], mask: npt.NDArray[np.bool_] | None = None) -> None:
        """Starts the estimates of the systems where `mask` (bool (N,); default: all) is True
        again (estimate 1) from observation `states`: a new episode's first."""

@final
class AnalyticController:
    """The paper's analytic controller for a batch of hoppers, as a policy.

    Each system has a task (balancing upright to start with) and its own phase; `act` returns
    the knee torques for one control period, clamped to ±`torque_limit`.
    """

    def __new__(
        cls,
        num_systems: int,
        params: Params | None = None,
        *,
        control_period: float = 1e-3,
        torque_limit: float = 400.0,
        robust: bool = False,
    ) -> Self:
        """`num_systems` controllers for the model `params` (None: the paper's values), run at
        `control_period` [s] (zero-order hold) with torques clamped to ±`torque_limit` [N m].

        `robust=True` (docs/model.md §5.6): the controllers estimate the robot's mass factor
        and scale their torques by it (balancing: from its own torques as it goes; each hop:
        0.3 s of torque dither and 1 s of balancing before the launch), balancing runs the
        recovery layer over eq (13) (gentler poles, or a searched torque sequence, while eq
        (13) would fall), hops are planned to land also at friction µ 0.3 and 0.8, the
        balancing before the launch tests the friction with two short torque pulses and
        re-plans the hop (and the rest of a sequence) for the bracket found (µ < 0.25 or
        0.25-0.35; the first act() after the tests may take seconds when that plan is not
        cached yet), and the flight's foot path is re-planned at lift-off. Sine tracking is
        the paper's either way. False: the paper's controller.

        Raises ValueError for num_systems < 1, a non-positive or non-finite period or limit, or a
        period that is not a multiple of the physics step `DEFAULT_DT`.
        """
    @property
    def num_systems(self) -> int:
        """Number of systems N."""
    def __len__(self) -> int:
        """Number of systems N."""
    def get_snapshot(self) -> bytes:
        """The exact state of every controller (task, phase, plan), as bytes: `set_snapshot`
        (or pickling, `copy.deepcopy`) on it gives a copy that continues bit-identically."""
    def set_snapshot(self, snapshot: bytes) -> None:
        """Restores `get_snapshot()` bytes of every controller (task, phase, plan) of the same
        size, all or nothing. Raises ValueError for bytes that are not such a snapshot or a
        size mismatch."""
    def __reduce__(self) -> tuple[Any, tuple[bytes, int | None]]: ...
    @property
    def control_period(self) -> float:
        """Control period [s]; the torque is held between calls of `act`."""
    @property
    def torque_limit(self) -> float:
        """Actuator torque limit [N m]."""
    @property
    def robust(self) -> bool:
        """Whether hops are the robust variant (see the constructor) or the paper's."""
    def set_balance(self, q2: float = 0.0, indices: Sequence[int] | None = None) -> None:
        """Balance in the balanced configuration with knee angle `q2` [rad] (eq 13), for the systems
        in `indices` (all when None); resets their phase.

        Raises ValueError when `q2` has no valid balanced configuration (eq 16), IndexError for an
        index out of range.
        """
    def set_hop(
        self,
        length: float,
        start_q2: float = 0.0,
        landing_q2: float = 0.0,
        indices: Sequence[int] | None = None,
    ) -> None:
        """Hop `length` [m] and rebalance, from the balanced configuration with knee angle
        `start_q2` to the one with `landing_q2` [rad]; the planner chooses the launch state
        (seconds for a new length, then cached). The GIL is released while planning.

        Raises ValueError for a non-finite length, invalid knee angles or a length no launch
        state reaches, IndexError for an index out of range.
        """
    def set_hops(
        self,
        lengths: Sequence[float],
        start_q2: float = 0.0,
        landing_q2: float = 0.0,
        indices: Sequence[int] | None = None,
    ) -> None:
        """Hop the `lengths` [m] back to back, for the systems in `indices` (all when None):
        the first from the balanced configuration with knee angle `start_q2`, each landing in
        `landing_q2` and the next starting there once the landing is balanced (error < 0.01);
        with `robust=True` only the first hop identifies the mass. Every hop is planned here.
        Raises ValueError for an empty list, a non-finite length or one that cannot be planned
        (nothing changes then)."""
    def hops_queued(self) -> list[int]:
        """Hops still to come after each system's current one (0 unless it runs a sequence)."""
    def set_hop_from(
        self,
        launch_state: Sequence[float],
        length: float,
        start_q2: float = 0.0,
        landing_q2: float = 0.0,
        correct: bool = True,
        indices: Sequence[int] | None = None,
    ) -> None:
        """Hop `length` [m] from a given launch state `(q1, q2, q1dot, q2dot)` [rad, rad/s] (the
        paper's η_d, say); with `correct`, the launch reference is shot to end exactly there.

        The GIL is released while planning. Raises ValueError for non-finite input or a launch
        state whose reference cannot be built, IndexError for an index out of range.
        """
    def set_sine(
        self, rho: float, omega: float, q2: float = 0.0, indices: Sequence[int] | None = None
    ) -> None:
        """Track `X_d = rho sin(omega t)` (rho [m], omega [rad/s]) about the balanced configuration
        with knee angle `q2` [rad] (eq 18).

        Raises ValueError unless rho is finite and omega positive, or when `q2` has no valid
        balanced configuration; IndexError for an index out of range.
        """
    def reset(self, indices: Sequence[int] | None = None) -> None:
        """Restarts the phase of the systems in `indices` (all when None), keeping their tasks;
        IndexError for an index out of range."""
    def phases(self) -> list[str]:
        """Phase of each system: "balance", "launch", "flight" or "landing" (balance and sine
        tasks report "balance")."""
    def hop_plan(self, index: int) -> dict[str, Any] | None:
        """The hop plan of system `index` as a dict (launch state, `path_length` LH [m],
        `flight_duration` TH [s], the launch reference, the planner's predicted metrics), or None
        when its task is not a hop; IndexError for an index out of range."""
    def act(
        self,
        state: npt.NDArray[np.float64],
        contact: npt.NDArray[np.bool_],
        out: npt.NDArray[np.float64] | None = None,
    ) -> npt.NDArray[np.float64]:
        """Knee torques [N m] for one control period, float64 shape (N,) (written into `out` when
        given), from observations `state` of shape (N, 8) or (N, 9) float64 (`u`, if present, is
        not read) and foot contact switches `contact` of shape (N,) bool.

        Each call advances the controllers' clocks by one control period; the GIL is released.
        Raises TypeError for a wrong dtype or a non-contiguous `out`, ValueError for a wrong
        shape or a non-finite state.
        """

def plan_hop(
    length: float,
    start_q2: float = 0.0,
    landing_q2: float = 0.0,
    params: Params | None = None,
    *,
    control_period: float = 1e-3,
    torque_limit: float = 400.0,
) -> dict[str, Any]:
    """Plans a hop of `length` [m] from the balanced configuration with knee angle `start_q2` to
    the one with `landing_q2` [rad] (cached process-wide), and returns the plan and the
    planner's own simulation of it as a dict (as `AnalyticController.hop_plan`).

    The GIL is released while planning. Raises ValueError for a non-finite length, invalid
    settings (as `AnalyticController`) or a length no launch state reaches.
    """

def foot_path(
    t: npt.NDArray[np.float64], x_start: float, length: float, duration: float
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Eq (20): the flight foot path `x_d(t)` [m] and its rate [m/s] at times `t` [s] from lift-off,
    for a foot starting at `x_start` [m], hop length `length` [m] and flight duration `duration` [s].

    Returns two 1-D float64 arrays of `t.size`. Raises TypeError for a non-float64 `t`,
    ValueError unless `duration` is positive and finite.
    """

def sine_reference(
    t: npt.NDArray[np.float64],
    rho: float,
    omega: float,
    q2: float = 0.0,
    params: Params | None = None,
) -> dict[str, npt.NDArray[np.float64]]:
    """The sine reference of eq (18), `X_d = rho sin(omega t)` with the amplitude ramped in over
    2 s, at times `t` [s]: a dict of 1-D float64 arrays `X` [m], `X_dot` [m/s], `L` [kg m²/s].

    Raises TypeError for a non-float64 `t`, ValueError when `q2` has no valid balanced
    configuration.
    """

@final
class TaskBatch:
    """The Rust side of the Gymnasium environments (see `hopper_env.envs`).

    `num_envs` environments of one task stepped together. Python owns the buffers (allocated
    once); each call fills them in place with the GIL released.
    """

    reward_terms: list[str]
    """Names of the reward terms: the columns of `step`'s `terms`."""
    metric_names: list[str]
    """Names of the episode metrics, in the columns of the `metrics` buffer."""
    max_hop_length: float
    """Longest hop length a Hop target may ask for [m]."""
    max_target_q2: float
    """Largest |q2d| a Balance target may ask for [rad]."""
    max_hops: int
    """Most hops a HopSequence episode may ask for."""
    obs_names: list[str]
    """Names of the observation's components, in index order (the largest version's; an
    env of task t and version v observes the first `observation_dim(t, v)`)."""
    obs_low: list[float]
    """Lower bounds of the observation space."""
    obs_high: list[float]
    """Upper bounds of the observation space."""
    @property
    def obs_dim(self) -> int:
        """Length of this batch's observations: the first `obs_dim` of `obs_names`."""
    @property
    def version(self) -> int:
        """The env version the batch was made for (see the env docstrings)."""
    @staticmethod
    def observation_dim(task: str, version: int) -> int:
        """Observation length of `task`'s env version `version` (an unknown task or
        version raises ValueError)."""
    @staticmethod
    def options() -> list[dict[str, Any]]:
        """The option table: one dict per option (`name`, `kind`, `unit`, `task`, `doc`,
        `default_balance`, `default_hop`, `default_hop_sequence`); the env docstrings'
        Arguments tables are made from it."""
    """Names of the episode metrics: the columns of `step`'s `metrics` (NaN where not applicable)."""
    def __new__(
        cls,
        num_envs: int,
        task: str,
        options: dict[str, Any] | None = None,
        *,
        num_threads: int = 1,
        version: int = 0,
    ) -> Self:
        """`num_envs` environments of `task` ("balance", "hop" or "hop_sequence") configured by
        `options` (the env keywords: control_rate, torque_limit, params, mu, noise, pushes, ...);
        `num_threads` 0 uses all cores, 1 steps serially; `version` is the env version (Balance
        and Hop: 0 or 1, HopSequence: 0).

        Raises ValueError for an unknown task or version, num_envs < 1, num_threads < 0 or an
        invalid option value, TypeError for an unknown option or one of the wrong type.
        """
    def get_snapshot(self) -> bytes:
        """The exact state of every environment (robot, episode, random stream), as bytes:
        `set_snapshot` (or pickling, `copy.deepcopy`) on it gives a copy that continues
        bit-identically."""
    def set_snapshot(self, snapshot: bytes) -> None:
        """Restores `get_snapshot()` bytes of every environment (robot, episode, random
        stream) of the same size, all or nothing. Raises ValueError for bytes that are not
        such a snapshot or a size mismatch."""
    def get_env_snapshot(self, index: int, obs: npt.NDArray[np.float32]) -> bytes:
        """Env `index` alone (robot, episode, random stream) with row `index` of `obs`, the
        observation it last gave, as bytes: `set_env_snapshot` puts it into any env of a
        batch of the same configuration, which then continues as this env would have."""
    def set_env_snapshot(self, index: int, snapshot: bytes, obs: npt.NDArray[np.float32]) -> None:
        """Replaces env `index` by `get_env_snapshot()` bytes of an env of a batch of the same
        configuration and writes its observation into row `index` of `obs`; all or nothing
        (ValueError for bytes that are not such a snapshot)."""
    def __reduce__(self) -> tuple[Any, tuple[bytes, int | None]]: ...
    @property
    def num_envs(self) -> int:
        """Number of environments."""
    @property
    def control_period(self) -> float:
        """Control period [s]: one `step` is this long."""
    @property
    def torque_limit(self) -> float:
        """Torque [N m] that an action of 1 maps to."""
    @property
    def max_episode_steps(self) -> int:
        """Steps after which an episode is truncated."""
    @property
    def dt(self) -> float:
        """Physics step [s]."""
    @property
    def params(self) -> Params:
        """The nominal parameters (what the task was configured with)."""
    def config(self) -> dict[str, Any]:
        """The resolved configuration as a dict (control_rate [Hz], dt, torque_limit,
        episode_length [s], max_episode_steps and every other option)."""
    def reset(
        self,
        index: int,
        obs: npt.NDArray[np.float32],
        seed: int | None = None,
        target: float | None = None,
        state: Sequence[float] | None = None,
        targets: Sequence[float] | None = None,
    ) -> None:
        """Resets env `index` and writes its first observation into row `index` of `obs` (float32,
        C-contiguous, shape (num_envs, obs_dim)).

        `seed` re-seeds its random stream; `target` fixes the hop length [m] (hop) or the target
        knee angle [rad] (balance); `targets` (hop_sequence only) the episode's hop lengths, 1 to
        `max_hops` of them; `state` (9 values) replaces the drawn start state. Raises
        IndexError for a bad index, TypeError or ValueError for a wrong `obs` buffer, ValueError
        for an invalid target, both `target` and `targets`, or a non-finite state.
        """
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
    ) -> None:
        """One control period for all envs; every buffer is written in place.

        `actions`: float64 (num_envs,), in [-1, 1] (clipped) times `torque_limit`. `same_step`:
        same-step autoreset (the final observation goes to `final_obs`) instead of next-step.
        Buffers, C-contiguous with N = num_envs: `obs`, `final_obs` float32 (N, obs_dim);
        `reward` float64 (N,); `terminated`, `truncated`, `ended` (the episode ended this step),
        `diverged` bool (N,); `terms` float64 (N, len(reward_terms)); `metrics` float64
        (N, len(metric_names)). Raises TypeError for a wrong dtype, ValueError for a wrong shape,
        a non-finite action, or, with `same_step`, an env with no episode running (never
        reset, or given a next-step batch's snapshot taken after its episode ended), before
        anything moves.
        """
    def state(self, index: int) -> npt.NDArray[np.float64]:
        """True state `(x, y, q1, q2, ẋ, ẏ, q̇1, q̇2, u)` of env `index`, float64 shape (9,);
        IndexError when out of range."""
    def render_data(self, index: int) -> dict[str, Any]:
        """What the renderer needs of env `index`: a dict with `state`, `contact_force` (Fx, Fy)
        [N], `target`, `x_start` [m], `l1`, `l2` [m] and `mu`; IndexError when out of range."""
    def hops(self, index: int) -> tuple[list[float], list[float]]:
        """Hop tasks: `(requested, landed)` of env `index`'s episode: the requested hop lengths
        and the lengths of the hops that have rebalanced so far, in order [m] (both empty for
        balance); IndexError when out of range."""
    def episode_params(self, index: int) -> Params:
        """Parameters env `index` runs this episode (after randomisation); IndexError when out of
        range."""
