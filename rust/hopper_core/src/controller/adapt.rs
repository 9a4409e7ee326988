//! Online estimate of how much heavier the robot is than the controller's model.
//!
//! Scaling every mass and inertia by `f` (`m1, m2, I2`) scales `M(q)` and `h(q, q̇)` of
//! eqs (1)–(4) by `f`, and the ground force does no work on the knee coordinate (the
//! foot point does not move with `q2`). The knee row of the equations of motion is
//! therefore, on the true robot,
//!
//! `τ = f (ṗ2 + w)`, with `p2 = M[3,:] q̇` and `w = ∂V/∂q2 − ∂T/∂q2`
//!
//! evaluated on the nominal model. Integrated over a control period of constant torque
//! this needs no differentiation: `τ Δt = f (Δp2 + w Δt)`, so `Y = Δp2 + w Δt` is
//! `U / f` with the known `U = τ Δt`. In closed loop the torque is computed from the
//! same noisy observations that `Y` is, so least squares of `Y` on `U` is biased by
//! sensor noise; the estimate is an instrumental-variable one, `1/f = Σ z Y / Σ z U`,
//! with an instrument `z` that is correlated with `U` but not with the noise in `Y`:
//! the identification dither before a hop, the torque of the period before while
//! balancing (computed from an earlier, independent observation). A controller that
//! multiplies its torques by the estimate behaves on the true robot as it would on
//! its model, up to the torque limit: [`AdaptiveHop`] identifies before it launches,
//! [`AdaptiveBalance`] while it balances.

use serde::{Deserialize, Serialize};

use crate::controller::balance::BalanceGains;
use crate::controller::friction::{self, FrictionProbe};
use crate::controller::hop::{HopPlan, HopState, Phase};
use crate::controller::limit_torque;
use crate::dynamics::Trig;
use crate::math::Real;
use crate::params::Model;
use crate::state::{self, State};

/// How many times its chance level `Σ z U` must reach before the estimate moves
/// ([`MassEstimate::factor`]).
pub const MIN_EVIDENCE: Real = 2.0;

/// Recursive least-squares estimate of the mass factor `f` (true / model).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MassEstimate {
    /// Prior weight on `f = 1` [(N m s)²]: the estimate moves once the torque impulses
    /// seen outweigh it.
    pub prior: Real,
    /// Estimates are kept inside `[1/limit, limit]`.
    pub limit: Real,
    /// `Σ z Y` [(N m s)²].
    suy: Real,
    /// `Σ z U` [(N m s)²].
    suu: Real,
    /// `Σ (z U)²` [(N m s)⁴]: how far `Σ z U` could have got by chance.
    szu2: Real,
    /// `(p2, w)` at the previous observation.
    last: Option<(Real, Real)>,
}

impl MassEstimate {
    /// No data yet: the estimate is 1.
    pub fn new(prior: Real) -> MassEstimate {
        MassEstimate { prior, limit: 2.0, suy: 0.0, suu: 0.0, szu2: 0.0, last: None }
    }

    /// The current estimate of `f`: 1 while `Σ z U` is not [`MIN_EVIDENCE`] times what
    /// uncorrelated instrument and torque would give (`√Σ (z U)²`). Under sensor noise
    /// a balancing robot's torques are mostly noise, the instrument is weak, and the
    /// ratio of two sums near zero swings the estimate to its limits (measured,
    /// uncommitted probe: eq (13) × the estimate without this test fell in 8, 14 and 63
    /// of 100 Balance episodes at the comparison's noise levels, eq (13) in 1 of each).
    pub fn factor(&self) -> Real {
        // Written so that a NaN (a corrupt snapshot) is no evidence either.
        let evidence = self.suu > MIN_EVIDENCE * self.szu2.sqrt();
        if !evidence {
            return 1.0;
        }
        let inv = (self.prior + self.suy) / (self.prior + self.suu);
        // `max` also turns a NaN limit (a corrupt snapshot) into 1: clamp needs lo <= hi.
        let limit = self.limit.max(1.0);
        (1.0 / inv).clamp(1.0 / limit, limit)
    }

    /// Forgets the data (the estimate is 1 again) and records `obs` as the first
    /// observation of what comes next: a new episode's start.
    pub fn restart(&mut self, m: &Model, obs: &State) {
        let fresh = MassEstimate { limit: self.limit, ..MassEstimate::new(self.prior) };
        *self = MassEstimate { last: Some(knee_terms(m, obs)), ..fresh };
    }

    /// Adds the period that ends at observation `obs`, over which torque `tau` was held
    /// for `period` seconds (the torque actually applied, after the limit), with the
    /// instrument `z` [N m] (see the module docs; `z = tau` is plain least squares, for
    /// noise-free data). Call once per control period; the first call only records `obs`.
    pub fn update(&mut self, m: &Model, obs: &State, tau: Real, z: Real, period: Real) {
        let now = knee_terms(m, obs);
        if let Some((p_prev, w_prev)) = self.last {
            // Trapezoidal rule for ∫ w dt over the period.
            let y = now.0 - p_prev + 0.5 * (w_prev + now.1) * period;
            let (u, z) = (tau * period, z * period);
            if y.is_finite() && u.is_finite() && z.is_finite() {
                self.suy += z * y;
                self.suu += z * u;
                self.szu2 += (z * u).powi(2);
            }
        }
        self.last = Some(now);
    }
}

/// `(p2, w)` of the knee row on model `m` at the observed state (see the module docs).
fn knee_terms(m: &Model, s: &State) -> (Real, Real) {
    let t = Trig::new(s[state::Q1], s[state::Q2]);
    let (vx, vy, w1, w2) = (s[state::VX], s[state::VY], s[state::W1], s[state::W2]);
    let p2 = m.c5 * (t.k12 * vy - t.s12 * vx) + (m.c2 + m.c3 * t.k2) * w1 + m.c2 * w2;
    let w = m.c5 * (w1 + w2) * (vx * t.k12 + vy * t.s12)
        + m.c3 * t.s2 * w1 * (w1 + w2)
        + m.c5 * m.params.g * t.k12;
    (p2, w)
}

/// How a mass-adaptive hop identifies the mass factor before it launches: a torque
/// dither on top of the balance law, then balancing with the estimate until the
/// launch, which starts from rest as the plan assumes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IdentifyConfig {
    /// Length of the dither \[s\].
    pub duration: Real,
    /// Dither amplitude [N m].
    pub amplitude: Real,
    /// Dither period \[s\].
    pub dither_period: Real,
    /// Balancing after the dither, before the launch \[s\].
    pub settle: Real,
    /// [`MassEstimate::prior`] [(N m s)²].
    pub prior: Real,
    /// Test the friction in the balancing after the dither ([`FrictionProbe`]), so that
    /// the policy can plan the hop for the friction bracket found (the robust
    /// controller); needs a `settle` longer than [`friction::probe_time`].
    #[serde(default)]
    pub probe_friction: bool,
}

impl IdentifyConfig {
    /// The robust controller's identification: [`Default`]'s, and the friction probe.
    pub fn robust() -> IdentifyConfig {
        IdentifyConfig { probe_friction: true, ..IdentifyConfig::default() }
    }

    /// Whether the friction probe runs: asked for, and it fits in the settle with a
    /// tenth of a second to spare before the launch.
    fn probes(&self) -> bool {
        self.probe_friction && self.settle >= friction::probe_time() + 0.1
    }
}

impl Default for IdentifyConfig {
    /// Chosen on `examples/robust_study.rs`: with 0.3 s of ±30 N m at 10 Hz and 1 s
    /// of balancing, identification alone lands 16 of its 40 cells (the paper's
    /// controller 4); the unit test below identifies ×0.8 and ×1.2 within 1 % from a
    /// 0.4 s, 30 N m sine.
    fn default() -> Self {
        IdentifyConfig {
            duration: 0.3,
            amplitude: 30.0,
            dither_period: 0.1,
            settle: 1.0,
            prior: 0.01,
            probe_friction: false,
        }
    }
}

/// A hop whose torques are scaled by the estimated mass factor, after an
/// identification dither ([`IdentifyConfig`]). Its phase stays `Balance` until the
/// launch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AdaptiveHop {
    /// The identification settings.
    pub config: IdentifyConfig,
    /// The estimate.
    pub estimate: MassEstimate,
    /// Time since the hop was started \[s\].
    t: Real,
    /// Torque applied over the last control period [N m].
    last_tau: Real,
    /// The dither in it [N m]: the instrument.
    last_dither: Real,
    /// The friction tests, if the identification runs them.
    friction: Option<FrictionProbe>,
}

impl AdaptiveHop {
    /// Nothing identified yet.
    pub fn new(config: IdentifyConfig) -> AdaptiveHop {
        AdaptiveHop {
            config,
            estimate: MassEstimate::new(config.prior),
            t: 0.0,
            last_tau: 0.0,
            last_dither: 0.0,
            friction: config.probes().then(FrictionProbe::default),
        }
    }

    /// The friction bracket found ([`FrictionProbe`]), the first time it is asked for
    /// once the tests are done; `None` before, after, and without the probe.
    pub fn take_friction_bracket(&mut self) -> Option<usize> {
        self.friction.as_mut().and_then(FrictionProbe::take_bracket)
    }

    /// Checks what a decoded snapshot could hold.
    pub fn validate(&self) -> bool {
        self.friction.is_none_or(|p| p.validate())
    }

    /// The next hop of a sequence: the same estimate, no new identification.
    pub fn identified(&self) -> AdaptiveHop {
        AdaptiveHop { t: self.config.duration + self.config.settle, ..*self }
    }

    /// [`HopState::act`] with the torque scaled by the estimate, preceded by the
    /// identification; the torque is limited to `±limit` (a non-finite one becomes 0).
    #[allow(clippy::too_many_arguments)]
    pub fn act(
        &mut self,
        m: &Model,
        plan: &HopPlan,
        hs: &mut HopState,
        obs: &State,
        contact: bool,
        period: Real,
        limit: Real,
    ) -> Real {
        let c = self.config;
        let identifying = self.t < c.duration;
        if identifying {
            self.estimate.update(m, obs, self.last_tau, self.last_dither, period);
        }
        let f = self.estimate.factor();
        // The dither at the middle of the hold interval.
        let phase = 2.0 * std::f64::consts::PI * (self.t + 0.5 * period) / c.dither_period;
        self.last_dither = if identifying { c.amplitude * phase.sin() } else { 0.0 };
        let tau = if identifying {
            f * plan.start.torque(m, obs) + self.last_dither
        } else if self.t < c.duration + c.settle {
            let t_probe = self.t - c.duration - friction::PROBE_DELAY;
            let probe = self.friction.as_mut().and_then(|p| p.torque(m, obs, t_probe));
            f * probe.unwrap_or_else(|| plan.start.torque(m, obs))
        } else {
            if hs.phase == Phase::Balance {
                hs.begin(obs);
            }
            f * hs.torque(m, plan, obs, contact, period)
        };
        self.t += period;
        let tau = limit_torque(tau, limit);
        self.last_tau = tau;
        tau
    }
}

/// Balancing (eq 13) with the torque scaled by a mass estimate that the recovery's own
/// torques identify as it goes (no dither: a perturbed start or a push excites enough).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AdaptiveBalance {
    /// The estimate.
    pub estimate: MassEstimate,
    /// Torques applied over the last two control periods, the latest first [N m].
    last_tau: [Real; 2],
}

impl AdaptiveBalance {
    /// Nothing identified yet; `prior` as in [`MassEstimate::new`].
    pub fn new(prior: Real) -> AdaptiveBalance {
        AdaptiveBalance { estimate: MassEstimate::new(prior), last_tau: [0.0; 2] }
    }

    /// Eq (13) for `gains`, scaled by the estimate and limited to `±limit` (a non-finite
    /// torque becomes 0).
    pub fn act(&mut self, m: &Model, gains: &BalanceGains, obs: &State, period: Real, limit: Real) -> Real {
        self.act_with(m, obs, period, limit, |_| gains.torque(m, obs))
    }

    /// [`act`](Self::act) with the torque on the model from `law`, which is given the
    /// torque limit on the model (`limit` over the estimate: the scaled torques act on the
    /// robot as the unscaled ones on the model).
    pub fn act_with(
        &mut self,
        m: &Model,
        obs: &State,
        period: Real,
        limit: Real,
        law: impl FnOnce(Real) -> Real,
    ) -> Real {
        // The instrument: the torque of the period before, computed from an earlier
        // observation than the two that the period's Y is measured from.
        self.estimate.update(m, obs, self.last_tau[0], self.last_tau[1], period);
        let f = self.estimate.factor();
        let tau = f * law(limit / f);
        let tau = limit_torque(tau, limit);
        self.last_tau = [tau, self.last_tau[0]];
        tau
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Params;
    use crate::system::{SimConfig, System};

    /// Torques that are noise (uncorrelated with their instrument) are rarely taken as
    /// evidence: over 2,000 periods the estimate is 1 in all but a few percent of them
    /// (without the test it would move from the first period on); the same data with the
    /// instrument equal to the torque (a real excitation) moves it at once.
    #[test]
    fn noise_alone_seldom_moves_the_estimate() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let m = Model::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let z = Normal::new(0.0, 1.0).unwrap();
        let s = crate::controller::balance::rest_state(&m, 0.0);
        let (mut noise, mut signal) = (MassEstimate::new(0.01), MassEstimate::new(0.01));
        let (mut moved, mut signal_moved_at) = (0, None);
        for k in 0..2000 {
            let mut obs = s;
            obs[state::W2] += 0.1 * z.sample(&mut rng);
            let (tau, instrument) = (30.0 * z.sample(&mut rng), 30.0 * z.sample(&mut rng));
            noise.update(&m, &obs, tau, instrument, 4e-3);
            moved += (noise.factor() != 1.0) as usize;
            signal.update(&m, &obs, tau, tau, 4e-3);
            if signal.factor() != 1.0 {
                signal_moved_at.get_or_insert(k);
            }
        }
        assert!(moved < 100, "the noise moved the estimate in {moved} of 2000 periods");
        assert!(signal_moved_at.is_some_and(|k| k < 10), "{signal_moved_at:?}");
    }

    /// On a robot 1.2× heavier than the model, a torque history identifies 1.2.
    #[test]
    fn identifies_the_mass_factor() {
        let nominal = Model::default();
        for f in [0.8, 1.2] {
            let truth = Model::new(Params::default().with_mass_factor(f)).unwrap();
            let mut sys = System::new(truth);
            let s0 = crate::controller::balance::rest_state(&truth, 0.0);
            sys.set_state(&s0, 0).unwrap();
            let mut est = MassEstimate::new(0.01);
            let period = 4e-3;
            let sim = SimConfig::default();
            let substeps = (period / sim.dt).round() as usize;
            est.update(&nominal, sys.state(), 0.0, 0.0, period);
            for k in 0..100 {
                let tau = 30.0 * (k as Real * 0.2).sin();
                sys.advance(&sim, tau, substeps);
                est.update(&nominal, sys.state(), tau, tau, period);
            }
            assert!((est.factor() - f).abs() < 0.01 * f, "f = {f}: estimated {}", est.factor());
            // A restart forgets the data but keeps the settings, and its observation is
            // the next period's start: the same history identifies the same factor.
            let limit = est.limit;
            est.restart(&nominal, sys.state());
            assert_eq!((est.factor(), est.limit, est.prior), (1.0, limit, 0.01));
            for k in 0..100 {
                let tau = 30.0 * (k as Real * 0.2).sin();
                sys.advance(&sim, tau, substeps);
                est.update(&nominal, sys.state(), tau, tau, period);
            }
            assert!(
                (est.factor() - f).abs() < 0.01 * f,
                "after restart, f = {f}: estimated {}",
                est.factor()
            );
        }
    }
}
