//! What defines a task: [`TaskConfig`], and [`OPTIONS`], the one table of its options
//! (name, unit, meaning, check, and how to read and write it). Validation, the Python
//! keyword arguments, `TaskBatch.config()` and the env docstrings' Arguments tables all
//! come from the table.

use crate::error::{Error, Result};
use crate::math::Real;
use crate::params::Params;
use crate::system::SimConfig;

use super::episode::{MAX_HOP_LENGTH, MAX_TARGET_Q2};
use serde::{Deserialize, Serialize};

/// Which task.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum TaskKind {
    /// Recover a balanced configuration from a perturbation.
    Balance,
    /// Hop a requested length, land and rebalance.
    Hop,
    /// Hops of requested lengths back to back, each landing rebalanced before the next.
    HopSequence,
}

impl TaskKind {
    /// Every task, in the order the docs list them.
    pub const ALL: [TaskKind; 3] = [TaskKind::Balance, TaskKind::Hop, TaskKind::HopSequence];

    /// The task's name in the bindings: `"balance"`, `"hop"` or `"hop_sequence"`.
    pub fn name(self) -> &'static str {
        match self {
            TaskKind::Balance => "balance",
            TaskKind::Hop => "hop",
            TaskKind::HopSequence => "hop_sequence",
        }
    }

    /// The task named `name`, if there is one.
    pub fn from_name(name: &str) -> Option<TaskKind> {
        TaskKind::ALL.into_iter().find(|k| k.name() == name)
    }

    /// Whether its episodes are hops (one, or a sequence): a hop length as the target,
    /// landing upright, the hop options.
    pub fn is_hop(self) -> bool {
        matches!(self, TaskKind::Hop | TaskKind::HopSequence)
    }

    /// The newest env version of the task.
    pub fn latest_version(self) -> u32 {
        match self {
            TaskKind::Balance | TaskKind::Hop => 1,
            TaskKind::HopSequence => 0,
        }
    }
}

/// Most hops one HopSequence episode may ask for.
pub const MAX_HOPS: usize = 16;

/// Everything that defines a task. Each option's meaning, unit and check are in
/// [`OPTIONS`]; the defaults are [`TaskConfig::balance`] and [`TaskConfig::hop`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TaskConfig {
    /// Which task.
    pub kind: TaskKind,
    /// The env version (`-v0`, `-v1`): what the observation contains
    /// ([`observation::dim`](super::observation::dim)) and, for Hop, what counts as
    /// success ([`Episode::success`](super::episode::Episode::success)). Set from the
    /// env id, not an option.
    pub version: u32,
    /// Nominal model parameters (what observations and controllers use).
    pub params: Params,
    /// Physics step \[s\].
    pub dt: Real,
    /// Control period \[s\]: a whole number of physics steps.
    pub control_period: Real,
    /// Knee torque at action ±1 [N m].
    pub torque_limit: Real,
    /// Truncation after this long \[s\].
    pub episode_length: Real,
    /// Friction coefficient drawn per episode from this range.
    pub mu_range: (Real, Real),
    /// Masses m1, m2 (and I2 with m2) scaled per episode by a factor from 1 ± this.
    pub mass_scale: Real,
    /// Factor on the true masses (m1, m2, I2), drawn per episode from this range (one
    /// factor for all links): the robot is heavier or lighter than the nominal model
    /// that observations and controllers use, its mass ratio unchanged (per-link draws,
    /// `mass_scale`, change that too).
    pub mass_factor: (Real, Real),
    /// Gaussian sensor noise std on positions and angles [m, rad].
    pub noise_pos: Real,
    /// Gaussian sensor noise std on rates [m/s, rad/s].
    pub noise_vel: Real,
    /// Balance: knee angle of the target balanced configuration drawn from this range \[rad\].
    pub q2_range: (Real, Real),
    /// Balance: start angle offsets from the target, uniform in ±this \[rad\].
    pub angle_perturbation: Real,
    /// Balance: start joint rates, uniform in ±this [rad/s].
    pub velocity_perturbation: Real,
    /// Balance: pushes per second (Poisson).
    pub push_rate: Real,
    /// Balance: push impulse magnitude range [N s].
    pub push_impulse: (Real, Real),
    /// Hop: target length drawn from this range \[m\] (HopSequence: each hop's).
    pub hop_range: (Real, Real),
    /// HopSequence: hops per episode (a whole number, 1 to [`MAX_HOPS`]; 1 for the
    /// other tasks). A real so that it goes through the option table like the others.
    pub hops: Real,
    /// Balance error ([`balance_error`](crate::controller::balance::balance_error)) that
    /// counts as balanced.
    pub balanced_tol: Real,
    /// Survival bonus per step. Hop has none: success ends its episodes, and a bonus per
    /// step would make standing still worth more than landing (a first residual agent
    /// learned exactly that).
    pub w_alive: Real,
    /// Weight of the error term. Balance: the term is a bonus w_error exp(−‖err‖ /
    /// error_scale), not a quadratic penalty: recovering from a perturbation takes joint
    /// rates of several rad/s (‖err‖ ≈ 3), and −‖err‖² made the analytic controller's own
    /// recoveries score below a slow fall (PPO learned to fall slowly). The exponential of
    /// the norm (not of its square) keeps a slope both far away (a wrong posture, ‖err‖ ≈
    /// 0.4) and inside the 0.01 recovery tolerance; a Gaussian of width 0.1 was flat at
    /// 0.4, and PPO balanced in one posture whatever the target.
    pub w_error: Real,
    /// Balance: scale of the error bonus.
    pub error_scale: Real,
    /// Weight of the torque penalty −w_torque a².
    pub w_torque: Real,
    /// Terminal penalty on a fall or a diverged simulation.
    pub fall_penalty: Real,
    /// Terminal bonus on success (Balance: first recovery; Hop: scaled by the hop error).
    pub success_bonus: Real,
}

impl TaskConfig {
    /// The Balance task's defaults.
    pub fn balance() -> TaskConfig {
        TaskConfig {
            kind: TaskKind::Balance,
            version: 0,
            params: Params::default(),
            dt: SimConfig::DEFAULT_DT,
            control_period: 4e-3,
            torque_limit: 200.0,
            episode_length: 5.0,
            mu_range: (0.4, 0.4),
            mass_scale: 0.0,
            mass_factor: (1.0, 1.0),
            noise_pos: 0.0,
            noise_vel: 0.0,
            q2_range: (-1.2, 0.6),
            angle_perturbation: 0.05,
            velocity_perturbation: 0.15,
            push_rate: 0.0,
            push_impulse: (2.0, 6.0),
            hop_range: (0.3, 0.7),
            hops: 1.0,
            balanced_tol: 1e-2,
            w_alive: 1.0,
            w_error: 1.0,
            error_scale: 0.2,
            w_torque: 1e-2,
            fall_penalty: 100.0,
            success_bonus: 100.0,
        }
    }

    /// The Hop task's defaults.
    pub fn hop() -> TaskConfig {
        // Standing still for a whole episode costs about 15 (w_error |x − LH| per step),
        // less than a fall (100); a landing earns up to 100.
        TaskConfig {
            kind: TaskKind::Hop,
            episode_length: 12.0,
            w_alive: 0.0,
            w_error: 0.01,
            ..TaskConfig::balance()
        }
    }

    /// The HopSequence task's defaults: Hop's, three hops, 12 s each.
    pub fn hop_sequence() -> TaskConfig {
        TaskConfig { kind: TaskKind::HopSequence, hops: 3.0, episode_length: 36.0, ..TaskConfig::hop() }
    }

    /// The defaults of `kind`.
    pub fn defaults(kind: TaskKind) -> TaskConfig {
        match kind {
            TaskKind::Balance => TaskConfig::balance(),
            TaskKind::Hop => TaskConfig::hop(),
            TaskKind::HopSequence => TaskConfig::hop_sequence(),
        }
    }

    /// Hops per episode ([`TaskConfig::hops`]; validated to be a whole number).
    pub fn n_hops(&self) -> usize {
        self.hops as usize
    }

    /// The defaults of `kind` at env version `version` (up to [`TaskKind::latest_version`]).
    pub fn for_version(kind: TaskKind, version: u32) -> Result<TaskConfig> {
        let latest = kind.latest_version();
        if version > latest {
            return Err(Error::InvalidConfig {
                name: "version",
                reason: format!("{} has versions 0 to {latest}, got {version}", kind.name()),
            });
        }
        Ok(TaskConfig { version, ..TaskConfig::defaults(kind) })
    }

    /// Length of this task's observation vector.
    pub fn obs_dim(&self) -> usize {
        super::observation::dim(self.kind, self.version)
    }

    /// The physics settings of this task's simulation (its step, the default divergence bound).
    pub fn sim(&self) -> crate::system::SimConfig {
        crate::system::SimConfig { dt: self.dt, ..crate::system::SimConfig::default() }
    }

    /// Physics steps per control period.
    pub fn substeps(&self) -> usize {
        (self.control_period / self.dt).round() as usize
    }

    /// Control steps before truncation: the episode length in seconds, so that it
    /// survives a change of control rate.
    pub fn max_steps(&self) -> usize {
        ((self.episode_length / self.control_period).round() as usize).max(1)
    }

    /// Sets option `name` (a row of [`OPTIONS`]) without validating it.
    pub fn set(&mut self, name: &str, value: OptionValue) -> Result<()> {
        let opt = option(name)
            .ok_or(Error::InvalidConfig { name: "option", reason: format!("unknown option `{name}`") })?;
        (opt.set)(self, value);
        Ok(())
    }

    /// Checks every option against its row of [`OPTIONS`]; the error names the first
    /// one that is wrong.
    pub fn validate(&self) -> Result<()> {
        self.params.validate()?;
        SimConfig { dt: self.dt, ..SimConfig::default() }.validate()?;
        for opt in OPTIONS {
            opt.check.apply(opt.name, (opt.get)(self))?;
        }
        if self.kind != TaskKind::HopSequence && self.hops != 1.0 {
            return Err(Error::InvalidConfig {
                name: "hops",
                reason: format!(
                    "only HopSequence hops more than once, got {} for {}",
                    self.hops,
                    self.kind.name()
                ),
            });
        }
        let sub = self.control_period / self.dt;
        if sub > MAX_SUBSTEPS as Real {
            return Err(Error::InvalidConfig {
                name: "control_rate",
                reason: format!(
                    "the control period {} s spans {sub:.0} physics steps of {} s; at most {MAX_SUBSTEPS}",
                    self.control_period, self.dt
                ),
            });
        }
        if !((sub - sub.round()).abs() < 1e-9 && sub >= 1.0) {
            return Err(Error::InvalidConfig {
                name: "control_rate",
                reason: format!(
                    "the control period {} s must be a positive multiple of the physics step {} s",
                    self.control_period, self.dt
                ),
            });
        }
        Ok(())
    }
}

/// Most physics steps in one control period: one env step may take at most this
/// much work (a second of simulated time at 0.1 ms steps), so that no step hangs.
pub const MAX_SUBSTEPS: usize = 10_000;

/// A value of an option: a number, a `(low, high)` range, or the parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OptionValue {
    /// A number.
    Number(Real),
    /// A range `(low, high)` that a per-episode value is drawn from.
    Range(Real, Real),
    /// Model parameters.
    Params(Params),
}

impl OptionValue {
    fn number(self) -> Real {
        match self {
            OptionValue::Number(v) => v,
            OptionValue::Range(a, _) => a,
            OptionValue::Params(_) => Real::NAN,
        }
    }

    fn range(self) -> (Real, Real) {
        match self {
            OptionValue::Range(a, b) => (a, b),
            OptionValue::Number(v) => (v, v),
            OptionValue::Params(_) => (Real::NAN, Real::NAN),
        }
    }
}

/// What kind of value an option takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OptionKind {
    /// A number.
    Number,
    /// A number (a fixed value) or a `(low, high)` range.
    Range,
    /// A `Params`.
    Params,
}

/// The check an option's value must pass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Check {
    /// Checked elsewhere (the parameters, the physics step, the control rate's multiple).
    Other,
    /// Finite and above zero.
    Positive,
    /// Finite and zero or more.
    NonNegative,
    /// Finite, zero or more, and below one.
    Fraction,
    /// A range `low <= high` within `[lo, hi]`.
    Within(Real, Real),
    /// A number in `(lo, hi]`: above `lo`, at most `hi`.
    Above(Real, Real),
    /// A number in `[lo, hi]`.
    Between(Real, Real),
    /// A whole number in `[lo, hi]`.
    Count(Real, Real),
}

impl Check {
    fn apply(self, name: &'static str, v: OptionValue) -> Result<()> {
        let bad = |reason: String| Err(Error::InvalidConfig { name, reason });
        match self {
            Check::Other => Ok(()),
            Check::Positive => {
                let x = v.number();
                if x.is_finite() && x > 0.0 {
                    Ok(())
                } else {
                    bad(format!("must be positive, got {x:?}"))
                }
            }
            Check::NonNegative | Check::Fraction => {
                let x = v.number();
                if !(x.is_finite() && x >= 0.0) {
                    bad(format!("must be finite and non-negative, got {x:?}"))
                } else if self == Check::Fraction && x >= 1.0 {
                    bad(format!("must be below 1, got {x:?}"))
                } else {
                    Ok(())
                }
            }
            Check::Above(lo, hi) => {
                let x = v.number();
                if x.is_finite() && x > lo && x <= hi {
                    Ok(())
                } else {
                    bad(format!("must be in ({lo:?}, {hi:?}], got {x:?}"))
                }
            }
            Check::Between(lo, hi) => {
                let x = v.number();
                if x.is_finite() && x >= lo && x <= hi {
                    Ok(())
                } else {
                    bad(format!("must be in [{lo:?}, {hi:?}], got {x:?}"))
                }
            }
            Check::Count(lo, hi) => {
                let x = v.number();
                if x.is_finite() && x >= lo && x <= hi && x.fract() == 0.0 {
                    Ok(())
                } else {
                    bad(format!("must be a whole number in [{lo}, {hi}], got {x:?}"))
                }
            }
            Check::Within(lo, hi) => {
                let (a, b) = v.range();
                if a.is_finite() && b.is_finite() && a <= b && a >= lo && b <= hi {
                    Ok(())
                } else {
                    bad(format!("must be a range (low <= high) within [{lo}, {hi}], got ({a:?}, {b:?})"))
                }
            }
        }
    }
}

/// One option of the tasks: a row of the Arguments table.
#[derive(Debug, Clone, Copy)]
pub struct TaskOption {
    /// Keyword in the bindings (and the key of `config()`).
    pub name: &'static str,
    /// What kind of value it takes.
    pub kind: OptionKind,
    /// Unit, as printed in the docs (`-` where dimensionless).
    pub unit: &'static str,
    /// The task it applies to (`Hop`: both hop tasks); `None` for all.
    pub task: Option<TaskKind>,
    /// One-line meaning, as printed in the docs.
    pub doc: &'static str,
    /// The check its value must pass.
    pub check: Check,
    /// Reads the option from a configuration.
    pub get: fn(&TaskConfig) -> OptionValue,
    /// Writes the option into a configuration.
    pub set: fn(&mut TaskConfig, OptionValue),
}

/// The option named `name`.
pub fn option(name: &str) -> Option<&'static TaskOption> {
    OPTIONS.iter().find(|o| o.name == name)
}

macro_rules! task_options {
    ($($name:literal: $kind:ident, $unit:literal, $task:expr, $check:expr, $doc:literal,
       |$c:ident| $get:expr, |$cs:ident, $v:ident| $set:expr;)*) => {
        /// The options of the tasks, in the order the docs list them.
        pub const OPTIONS: &[TaskOption] = &[$(TaskOption {
            name: $name,
            kind: OptionKind::$kind,
            unit: $unit,
            task: $task,
            doc: $doc,
            check: $check,
            get: |$c| $get,
            set: |$cs, $v| $set,
        },)*];
    };
}

use OptionValue::{Number as N, Range as R};
const BALANCE: Option<TaskKind> = Some(TaskKind::Balance);
const HOP: Option<TaskKind> = Some(TaskKind::Hop);
const HOP_SEQUENCE: Option<TaskKind> = Some(TaskKind::HopSequence);

task_options! {
    "control_rate": Number, "Hz", None, Check::Between(1.0, 1e5),
        "control steps per second; 1/control_rate must be a multiple of `dt`",
        |c| N(1.0 / c.control_period),
        |c, v| {
            c.control_period = 1.0 / v.number();
            // Snap to a multiple of the physics step when it is one up to rounding.
            let sub = (c.control_period / c.dt).round();
            if ((c.control_period / c.dt) - sub).abs() < 1e-6 {
                c.control_period = sub * c.dt;
            }
        };
    "torque_limit": Number, "N m", None, Check::Above(0.0, 1e5), "knee torque at action ±1",
        |c| N(c.torque_limit), |c, v| c.torque_limit = v.number();
    "episode_length": Number, "s", None, Check::Above(0.0, 86400.0),
        "truncation after this long (`max_episode_steps` = episode_length · control_rate)",
        |c| N(c.episode_length), |c, v| c.episode_length = v.number();
    "params": Params, "-", None, Check::Other, "nominal physics parameters (`hopper_env.Params`; default: the paper's)",
        |c| OptionValue::Params(c.params),
        |c, v| if let OptionValue::Params(p) = v { c.params = p };
    "mu": Range, "-", None, Check::Within(0.0, 10.0), "friction coefficient, drawn per episode from the range",
        |c| R(c.mu_range.0, c.mu_range.1), |c, v| c.mu_range = v.range();
    "mass_scale": Number, "-", None, Check::Fraction, "m1 and m2 (and I2) scaled per episode by U(1 − s, 1 + s)",
        |c| N(c.mass_scale), |c, v| c.mass_scale = v.number();
    "mass_factor": Range, "-", None, Check::Within(0.0, 10.0),
        "factor on all true masses, drawn per episode from the range (model mismatch: X, L in the observation use the nominal masses)",
        |c| R(c.mass_factor.0, c.mass_factor.1), |c, v| c.mass_factor = v.range();
    "noise_pos": Number, "m, rad", None, Check::Between(0.0, 1.0), "sensor noise std on x, y, q1, q2",
        |c| N(c.noise_pos), |c, v| c.noise_pos = v.number();
    "noise_vel": Number, "m/s, rad/s", None, Check::Between(0.0, 10.0), "sensor noise std on the rates",
        |c| N(c.noise_vel), |c, v| c.noise_vel = v.number();
    "q2_range": Range, "rad", BALANCE, Check::Within(-MAX_TARGET_Q2, MAX_TARGET_Q2), "target knee angle range",
        |c| R(c.q2_range.0, c.q2_range.1), |c, v| c.q2_range = v.range();
    "angle_perturbation": Number, "rad", BALANCE, Check::Between(0.0, 1.0), "start angles offset by U(±this)",
        |c| N(c.angle_perturbation), |c, v| c.angle_perturbation = v.number();
    "velocity_perturbation": Number, "rad/s", BALANCE, Check::Between(0.0, 10.0), "start joint rates U(±this)",
        |c| N(c.velocity_perturbation), |c, v| c.velocity_perturbation = v.number();
    "push_rate": Number, "1/s", BALANCE, Check::Between(0.0, 100.0), "pushes per second (Poisson)",
        |c| N(c.push_rate), |c, v| c.push_rate = v.number();
    "push_impulse": Range, "N s", BALANCE, Check::Within(0.0, 1e3), "push impulse magnitude range, random sign",
        |c| R(c.push_impulse.0, c.push_impulse.1), |c, v| c.push_impulse = v.range();
    "hop_range": Range, "m", HOP, Check::Within(0.0, MAX_HOP_LENGTH), "target hop length range",
        |c| R(c.hop_range.0, c.hop_range.1), |c, v| c.hop_range = v.range();
    "hops": Number, "-", HOP_SEQUENCE, Check::Count(1.0, MAX_HOPS as Real),
        "hops per episode, back to back, each length drawn from `hop_range` (`reset(options={\"targets\": [...]})` fixes them)",
        |c| N(c.hops), |c, v| c.hops = v.number();
    "balanced_tol": Number, "-", None, Check::Above(0.0, 10.0), "‖(q1 − q1d, q2 − q2d, q̇1, q̇2)‖ that counts as balanced",
        |c| N(c.balanced_tol), |c, v| c.balanced_tol = v.number();
    "w_alive": Number, "-", None, Check::Between(0.0, 1e6), "reward per step alive",
        |c| N(c.w_alive), |c, v| c.w_alive = v.number();
    "w_error": Number, "-", None, Check::Between(0.0, 1e6), "weight of the error term",
        |c| N(c.w_error), |c, v| c.w_error = v.number();
    "error_scale": Number, "-", BALANCE, Check::Above(0.0, 1e3), "scale of the error bonus exp(−‖err‖ / error_scale)",
        |c| N(c.error_scale), |c, v| c.error_scale = v.number();
    "w_torque": Number, "-", None, Check::Between(0.0, 1e6), "weight of the torque penalty −w_torque a²",
        |c| N(c.w_torque), |c, v| c.w_torque = v.number();
    "fall_penalty": Number, "-", None, Check::Between(0.0, 1e6), "terminal penalty on a fall or a diverged simulation",
        |c| N(c.fall_penalty), |c, v| c.fall_penalty = v.number();
    "success_bonus": Number, "-", None, Check::Between(0.0, 1e6), "terminal bonus on success",
        |c| N(c.success_bonus), |c, v| c.success_bonus = v.number();
    "dt": Number, "s", None, Check::Other, "physics step",
        |c| N(c.dt), |c, v| c.dt = v.number();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_option_round_trips_and_is_checked_by_name() {
        for kind in TaskKind::ALL {
            let d = TaskConfig::defaults(kind);
            d.validate().unwrap();
            for opt in OPTIONS {
                let mut c = d;
                (opt.set)(&mut c, (opt.get)(&d));
                assert_eq!(c, d, "{}", opt.name);
                if opt.check == Check::Other {
                    continue;
                }
                let bad = match opt.kind {
                    OptionKind::Range => OptionValue::Range(1.0, 0.0),
                    _ => OptionValue::Number(Real::NAN),
                };
                (opt.set)(&mut c, bad);
                match c.validate() {
                    Err(Error::InvalidConfig { name, .. }) => assert_eq!(name, opt.name),
                    other => panic!("{}: {other:?}", opt.name),
                }
            }
        }
    }

    #[test]
    fn control_rate_snaps_to_the_physics_step_and_episode_length_is_in_seconds() {
        let mut c = TaskConfig::balance();
        c.set("control_rate", OptionValue::Number(125.0)).unwrap();
        assert_eq!(c.substeps(), 32);
        assert_eq!(c.max_steps(), 625);
        c.set("control_rate", OptionValue::Number(300.0)).unwrap();
        assert!(matches!(c.validate(), Err(Error::InvalidConfig { name: "control_rate", .. })));
        assert!(c.set("frobnicate", OptionValue::Number(1.0)).is_err());
    }
}
