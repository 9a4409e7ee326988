//! A recovery layer over eq (13): eq (13) with a slower pole set while the paper's
//! poles would lose the balance, chosen by predicting each law on the stance model.
//!
//! Eq (13) places all four poles of the *linearised* stance dynamics; from larger
//! perturbations its first torques (over 130 N m from joint rates of 0.5 rad/s)
//! swing the knee so fast that the robot folds along the family of balanced
//! configurations (X stays near 0 while q2 runs away) until its CoM is too low to
//! recover. A Balance episode with start rates of ±0.5 rad/s falls this way in 46 %
//! of cases whether or not the torque is limited or the friction unlimited
//! (`examples/balance_basin.rs`). Spreading the poles ([`BalanceGains::with_spread`])
//! asks for gentler torques, at the price of a slower settling near the target. So
//! every [`RECOVERY_DECISION_PERIOD`] the layer rolls the paper's law and each
//! spread law out on the stance model for [`RECOVERY_HORIZON`], and uses the paper's
//! law whenever its rollout keeps the robot safe ([`Safety`]), otherwise the law whose
//! rollout stays safe longest (the one nearest balance among those safe throughout).
//! When no law stays safe it searches for a short torque sequence on the full model
//! ([`SearchConfig`], [`cross_entropy`]). Near the target the paper's law is always
//! safe, so the layer hands over to it and the settling is eq (13)'s.

use serde::{Deserialize, Serialize};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::controller::balance::{balance_error, BalanceGains};
use crate::controller::stance::{affine, full_state, rk4_step, stance_part};
use crate::dynamics::com_offset;
use crate::error::{Error, Result};
use crate::math::Real;
use crate::measure::fallen;
use crate::params::Model;
use crate::state::{self, State};
use crate::system::{SimConfig, System};
use crate::task::termination::balance_lost;

/// Pole spreads the layer may choose besides the paper's (spread 1); chosen on
/// `examples/balance_basin.rs` (finer or wider sets did not do better there).
pub const RECOVERY_SPREADS: [Real; 3] = [2.0, 3.0, 4.0];
/// How often the layer re-chooses its law \[s\].
pub const RECOVERY_DECISION_PERIOD: Real = 0.02;
/// How far ahead each law is rolled out \[s\].
pub const RECOVERY_HORIZON: Real = 1.5;
/// Step of the rollouts: the law is held over each step, as a 250 Hz controller does \[s\].
pub const RECOVERY_STEP: Real = 4e-3;

/// Jitter of the observed joint angles ([`AngleJitter`]) above which the layer runs no
/// search \[rad\]: a search plans open-loop torques from one observation, and from a
/// noisy one they do harm. Measured (uncommitted probe, 100 Balance episodes per
/// level, sensor noise on angles / rates as in the comparison): with its search the
/// layer fell in 0, 0, 3 and 65 of them at noise 0, 0.002/0.02, 0.005/0.05 and
/// 0.01/0.1, without it in 0, 1, 1 and 1, eq (13) in 1, 1, 1 and 1; the jitter is
/// about 1.4× the angle noise, below 1e-4 rad without noise.
pub const SEARCH_JITTER_LIMIT: Real = 1e-3;
/// Control period [`SEARCH_JITTER_LIMIT`] is set for \[s\]; at longer periods the limit
/// grows with the period cubed, as the jitter of a smooth motion does (measured,
/// uncommitted probe: at 50 Hz the clean jitter of a recovering robot passes 1 mrad;
/// the layer with the mass estimate fell in 43 of 100 Balance episodes with the limit
/// unscaled, 13 scaled with the square, 2 with the cube, as with no limit at all).
const JITTER_REFERENCE_PERIOD: Real = 4e-3;

/// The jitter limit at control period `period` \[rad\].
pub fn search_jitter_limit(period: Real) -> Real {
    SEARCH_JITTER_LIMIT * (period / JITTER_REFERENCE_PERIOD).powi(3).max(1.0)
}

/// Time constant of the jitter's running mean \[s\].
const JITTER_TIME: Real = 0.5;
/// Periods the jitter is measured over before the layer may search (one: a noisy
/// sensor's first error already reaches the limit, see [`AngleJitter::update`]); so
/// no search runs from the first observation.
const JITTER_SAMPLES: Real = 1.0;

/// The RMS of what the observed joint angles do that their observed rates do not
/// explain: `q(t+Δt) − q(t) − Δt (q̇(t) + q̇(t+Δt)) / 2`, which is `O(Δt³)` for a
/// smooth motion (under 1e-4 rad at 250 Hz where the torque jumps) and `√2` times the
/// angle noise for a noisy sensor. A push (a jump in the rates) makes one period's
/// error up to `Δt Δq̇ / 2`; each period's share is therefore capped.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct AngleJitter {
    /// `(q1, q2, q̇1, q̇2)` at the last observation.
    last: Option<[Real; 4]>,
    /// Running mean square \[rad²\].
    mean_sq: Real,
    /// Samples in the mean so far (it is a plain mean until it reaches `JITTER_TIME`).
    samples: Real,
}

impl AngleJitter {
    /// Adds the observation `obs`, a control period `period` after the last one.
    pub fn update(&mut self, obs: &State, period: Real) {
        let now = [obs[state::Q1], obs[state::Q2], obs[state::W1], obs[state::W2]];
        if let Some(l) = self.last {
            let e = |i: usize| now[i] - l[i] - 0.5 * period * (now[i + 2] + l[i + 2]);
            // One period's error counts at most 4× the mean square so far plus the
            // limit's square: a push (one large error) does not look like a noisy
            // sensor, while a noisy one passes the limit at its first error.
            let limit = search_jitter_limit(period);
            let sq = (0.5 * (e(0).powi(2) + e(1).powi(2))).min(4.0 * self.mean_sq + limit * limit);
            if sq.is_finite() {
                self.samples += 1.0;
                let w = (1.0 / self.samples).max(period / JITTER_TIME);
                self.mean_sq += w * (sq - self.mean_sq);
            }
        }
        self.last = Some(now);
    }

    /// The running RMS \[rad\] (0 before two observations).
    pub fn rms(&self) -> Real {
        self.mean_sq.max(0.0).sqrt()
    }

    /// Whether enough periods were seen to tell a noisy sensor from a clean one.
    pub fn settled(&self) -> bool {
        self.samples >= JITTER_SAMPLES
    }
}

/// What a rollout must keep to count as safe: margins inside the Balance task's fall
/// (CoM height 0.25 m, offset 0.4 m), a foot that stays loaded, and a ground force
/// inside a friction cone narrower than the robot's usual one (the controller does
/// not know µ).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Safety {
    /// Lowest CoM height above the foot \[m\].
    pub min_com_height: Real,
    /// Largest horizontal CoM offset from the foot \[m\].
    pub max_com_offset: Real,
    /// Smallest normal ground force \[N\].
    pub min_normal_force: Real,
    /// Friction coefficient the tangential force must stay inside.
    pub mu: Real,
}

impl Default for Safety {
    fn default() -> Self {
        Safety { min_com_height: 0.3, max_com_offset: 0.35, min_normal_force: 20.0, mu: 0.3 }
    }
}

/// The layer's search for a torque sequence, run when no law's rollout stays safe:
/// piecewise-constant torques over the first segments, then the layer, simulated on the
/// controller's full model (contact included) from the observation, by the
/// cross-entropy method, started from the layer's own torques. `docs/push_recovery.txt`
/// measures what such a search finds offline, with a larger budget.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SearchConfig {
    /// Length of one torque segment \[s\].
    pub segment: Real,
    /// Numbers of segments tried in turn (each at most [`MAX_PLAN`]).
    pub horizons: [usize; 2],
    /// Rounds of the cross-entropy method per horizon.
    pub rounds: usize,
    /// Candidates per round (the first is the mean).
    pub candidates: usize,
    /// Best candidates that refit the Gaussian.
    pub elite: usize,
    /// Simulated time by which a candidate is judged \[s\].
    pub judge: Real,
    /// A candidate that has not fallen and is balanced within this at `judge` is taken
    /// at once.
    pub accept: Real,
    /// After a search that installs no plan (none beats the layer's own torques), how
    /// long the layer waits before it searches again while no law is safe \[s\]: a push
    /// may come in the meantime, and the state the search judged is then gone.
    /// Measured on the basin study's pushes at 0.5/s (uncommitted probe, `robust=True`,
    /// falls in 200 episodes, seeds 1000… / 5000…): never again until some law is safe
    /// (the layer before) 15 / 7; 0.2 s 12 / 7; 0.1 s 9 / 9; 0.06 s 10 / 7; 0.04 s 8 / 5;
    /// at every decision (0.02 s) 9 / 5, the study then taking 76 s against 64 s.
    pub retry: Real,
}

/// Most segments a searched plan has.
pub const MAX_PLAN: usize = 16;

impl Default for SearchConfig {
    fn default() -> Self {
        SearchConfig {
            segment: 0.05,
            horizons: [2, 4],
            rounds: 8,
            candidates: 64,
            elite: 8,
            judge: 3.0,
            accept: 0.05,
            retry: 0.04,
        }
    }
}

/// How a simulated candidate ended: when it fell, if it did, and its balance error.
#[derive(Debug, Clone, Copy)]
struct Outcome {
    fell_at: Option<Real>,
    error: Real,
}

impl Outcome {
    /// A fall costs more the earlier it comes; otherwise the final balance error.
    fn cost(&self, judge: Real) -> Real {
        match self.fell_at {
            Some(t) => 1e3 + 1e2 * (judge - t),
            None => self.error,
        }
    }
}

/// The recovery layer for one balanced configuration: its laws, the current choice,
/// and a searched torque sequence while one runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Recovery {
    /// The paper's law first, then one per [`RECOVERY_SPREADS`].
    laws: [BalanceGains; 1 + RECOVERY_SPREADS.len()],
    /// What a safe rollout keeps.
    pub safety: Safety,
    /// The search run when no law stays safe; `None`: no search.
    pub search: Option<SearchConfig>,
    /// Index into `laws` of the law in use.
    current: usize,
    /// Time until the next choice \[s\].
    until_decision: Real,
    /// The searched torques [N m] (the first `plan_len`), and the time into them \[s\].
    plan: [Real; MAX_PLAN],
    plan_len: usize,
    plan_t: Real,
    /// Searches run so far (each seeds its own random stream).
    searches: u64,
    /// Time until a search may run again after one that installed no plan \[s\]
    /// ([`SearchConfig::retry`]; a law found safe clears it).
    retry_in: Real,
    /// The observations' jitter: no search above [`SEARCH_JITTER_LIMIT`].
    jitter: AngleJitter,
}

impl Recovery {
    /// The layer for the balanced configuration of `gains` (the paper's law), with the
    /// default search.
    pub fn new(m: &Model, gains: BalanceGains) -> Result<Recovery> {
        let mut laws = [gains; 1 + RECOVERY_SPREADS.len()];
        for (law, spread) in laws[1..].iter_mut().zip(RECOVERY_SPREADS) {
            *law = BalanceGains::with_spread(m, gains.q1d, gains.q2d, spread)?;
        }
        Ok(Recovery {
            laws,
            safety: Safety::default(),
            search: Some(SearchConfig::default()),
            current: 0,
            until_decision: 0.0,
            plan: [0.0; MAX_PLAN],
            plan_len: 0,
            plan_t: 0.0,
            searches: 0,
            retry_in: 0.0,
            jitter: AngleJitter::default(),
        })
    }

    /// Checks what a snapshot could have corrupted: the choice and plan indices, and a
    /// search whose budget is bounded ([`SearchConfig`]: segments of at most 1 s, at most
    /// 100 rounds of 1,024 candidates judged over at most 10 s), so that no decoded layer
    /// can index out of bounds or run a search without end.
    pub fn validate(&self) -> Result<()> {
        let bad = |reason: String| Err(Error::InvalidConfig { name: "recovery layer", reason });
        if self.current >= self.laws.len() || self.plan_len > MAX_PLAN {
            return bad(format!(
                "law {} of {}, plan of {} segments",
                self.current,
                self.laws.len(),
                self.plan_len
            ));
        }
        if !(self.plan_t.is_finite() && self.until_decision.is_finite() && self.retry_in.is_finite()) {
            return bad("non-finite plan, decision or retry time".into());
        }
        if !(self.jitter.mean_sq.is_finite() && self.jitter.samples.is_finite()) {
            return bad("non-finite jitter".into());
        }
        if let Some(c) = self.search {
            let ok = c.segment > 0.0
                && c.segment <= 1.0
                && c.judge > 0.0
                && c.judge <= 10.0
                && c.accept.is_finite()
                && (0.0..=1e9).contains(&c.retry)
                && (1..=100).contains(&c.rounds)
                && (1..=1024).contains(&c.candidates)
                && (1..=c.candidates).contains(&c.elite)
                && c.horizons.iter().all(|h| (1..=MAX_PLAN).contains(h));
            if !ok {
                return bad(format!("search settings out of range: {c:?}"));
            }
        }
        Ok(())
    }

    /// Pole spread of the law in use (1: the paper's).
    pub fn spread(&self) -> Real {
        if self.current == 0 {
            1.0
        } else {
            RECOVERY_SPREADS[self.current - 1]
        }
    }

    /// Whether a searched torque sequence is running.
    pub fn searching(&self) -> bool {
        self.plan_t < self.plan_len as Real * self.segment() - 1e-9
    }

    /// The observations' jitter so far \[rad\] ([`AngleJitter::rms`]).
    pub fn jitter(&self) -> Real {
        self.jitter.rms()
    }

    /// Number of searches run so far.
    pub fn searches(&self) -> u64 {
        self.searches
    }

    fn segment(&self) -> Real {
        self.search.map_or(0.1, |c| c.segment)
    }

    /// The torque (on the model) over the control period that starts at observation
    /// `obs`: a searched sequence's while one runs, else the chosen law's, with a new
    /// choice (and, if no law stays safe, a search) when one is due. `limit` is the
    /// torque the model may use (the actuator's, divided by a mass estimate if the
    /// torques are scaled by one).
    pub fn torque(&mut self, m: &Model, obs: &State, period: Real, limit: Real) -> Real {
        self.jitter.update(obs, period);
        self.choose_torque(m, obs, period, limit)
    }

    fn choose_torque(&mut self, m: &Model, obs: &State, period: Real, limit: Real) -> Real {
        if self.searching() {
            // saturating: a decoded plan time below zero makes `searching()` true with no plan.
            let k = ((self.plan_t / self.segment() + 1e-9) as usize).min(self.plan_len.saturating_sub(1));
            self.plan_t += period;
            return self.plan[k].clamp(-limit, limit);
        }
        if self.until_decision <= 1e-12 {
            let (choice, safe) = self.choose(m, obs, limit);
            self.current = choice;
            self.until_decision = RECOVERY_DECISION_PERIOD;
            if safe {
                self.retry_in = 0.0;
            } else if self.search.is_some()
                && self.retry_in <= 1e-12
                && self.jitter.settled()
                && self.jitter.rms() < search_jitter_limit(period)
            {
                if self.search_plan(m, obs, period, limit) {
                    self.plan_t = 0.0;
                    return self.choose_torque(m, obs, period, limit);
                }
                self.retry_in = self.search.map_or(0.0, |c| c.retry);
            }
        }
        self.until_decision -= period;
        self.retry_in = (self.retry_in - period).max(0.0);
        self.laws[self.current].torque(m, obs).clamp(-limit, limit)
    }

    /// The paper's law if its rollout is safe; otherwise the law safe longest, ties
    /// (safe throughout) going to the one ending nearest balance, then to the current
    /// one. Also says whether the choice stays safe throughout.
    fn choose(&self, m: &Model, obs: &State, limit: Real) -> (usize, bool) {
        let home = self.rollout(m, &self.laws[0], obs, limit);
        if home.0 >= RECOVERY_HORIZON {
            return (0, true);
        }
        let mut best = (self.current, self.rollout(m, &self.laws[self.current], obs, limit));
        for (i, g) in self.laws.iter().enumerate().skip(1) {
            if i == self.current {
                continue;
            }
            let r = self.rollout(m, g, obs, limit);
            if r.0 > best.1 .0 || (r.0 == best.1 .0 && r.1 < best.1 .1) {
                best = (i, r);
            }
        }
        (best.0, best.1 .0 >= RECOVERY_HORIZON)
    }

    /// `law` from `obs` on the stance model (the foot pinned where it is): how long the
    /// rollout stays safe (the horizon if throughout) and its final balance error
    /// (infinite if it did not stay safe).
    fn rollout(&self, m: &Model, law: &BalanceGains, obs: &State, limit: Real) -> (Real, Real) {
        let sf = &self.safety;
        let steps = (RECOVERY_HORIZON / RECOVERY_STEP).round() as usize;
        let mut eta = stance_part(obs);
        for k in 0..steps {
            let s = full_state(&eta, 0.0, 0.0);
            let tau = law.torque(m, &s).clamp(-limit, limit);
            let f = affine(m, &eta).force(tau);
            let r = com_offset(m, &s);
            let unsafe_ = !eta.iter().all(|v| v.is_finite())
                || fallen(m, &s)
                || r[1] < sf.min_com_height
                || r[0].abs() > sf.max_com_offset
                || f[1] < sf.min_normal_force
                || f[0].abs() > sf.mu * f[1];
            if unsafe_ {
                return (k as Real * RECOVERY_STEP, Real::INFINITY);
            }
            eta = rk4_step(m, &eta, tau, RECOVERY_STEP);
        }
        (RECOVERY_HORIZON, balance_error(&full_state(&eta, 0.0, 0.0), law.q1d, law.q2d))
    }

    /// `plan` (torques per segment of `cfg`), then the layer without a search, simulated
    /// on the full model `m` from `obs` (the ground deformation, which is not observed,
    /// taken as zero) for `cfg`'s judging time; also returns the layer's own mean torque per
    /// segment (the search's start).
    fn simulate(
        &self,
        m: &Model,
        obs: &State,
        plan: &[Real],
        period: Real,
        limit: Real,
        cfg: &SearchConfig,
    ) -> (Outcome, [Real; MAX_PLAN]) {
        let mut own = [0.0; MAX_PLAN];
        let fell = |t| Outcome { fell_at: Some(t), error: Real::INFINITY };
        let mut s0 = *obs;
        s0[state::U] = 0.0;
        let mut sys = System::new(*m);
        if sys.set_state(&s0, 0).is_err() {
            return (fell(0.0), own);
        }
        let sim = SimConfig::default();
        let substeps = ((period / sim.dt).round() as usize).max(1);
        let mut tail = Recovery { search: None, plan_len: 0, until_decision: 0.0, ..*self };
        let per_segment = (cfg.segment / period).round().max(1.0);
        let steps = (cfg.judge / period).round() as usize;
        for k in 0..steps {
            let s = *sys.state();
            let law = tail.torque(m, &s, period, limit);
            let seg = (k as Real / per_segment) as usize;
            if seg < MAX_PLAN {
                own[seg] += law / per_segment;
            }
            let tau = if seg < plan.len() { plan[seg].clamp(-limit, limit) } else { law };
            sys.advance(&sim, tau, substeps);
            if sys.diverged().is_some() || balance_lost(m, sys.state()) {
                return (fell((k + 1) as Real * period), own);
            }
        }
        let q = self.laws[0];
        (Outcome { fell_at: None, error: balance_error(sys.state(), q.q1d, q.q2d) }, own)
    }

    /// The search ([`SearchConfig`], by [`cross_entropy`]); installs the best plan found
    /// and returns true if one does not fall within the judging time.
    fn search_plan(&mut self, m: &Model, obs: &State, period: Real, limit: Real) -> bool {
        let Some(cfg) = self.search else {
            return false;
        };
        let mut rng = ChaCha8Rng::seed_from_u64(self.searches);
        self.searches += 1;
        let (layer, own) = self.simulate(m, obs, &[], period, limit, &cfg);
        let mut best: Option<(Outcome, Vec<Real>)> = None;
        for h in cfg.horizons.map(|h| h.clamp(1, MAX_PLAN)) {
            let accepted =
                cross_entropy(&mut rng, &own[..h], limit, cfg.rounds, cfg.candidates, cfg.elite, |plan| {
                    let (out, _) = self.simulate(m, obs, plan, period, limit, &cfg);
                    let cost = out.cost(cfg.judge);
                    if best.as_ref().is_none_or(|b| cost < b.0.cost(cfg.judge)) {
                        best = Some((out, plan.to_vec()));
                    }
                    (cost, out.fell_at.is_none() && out.error < cfg.accept)
                });
            if accepted {
                break;
            }
        }
        match best {
            Some((out, plan)) if out.fell_at.is_none() && out.cost(cfg.judge) < layer.cost(cfg.judge) => {
                self.plan[..plan.len()].copy_from_slice(&plan);
                self.plan_len = plan.len();
                true
            }
            _ => false,
        }
    }
}

/// The cross-entropy method over piecewise-constant torque plans within `±limit`,
/// started from the plan `start`: each of `rounds` rounds draws `candidates` plans
/// from a Gaussian (the first is its mean; the spread starts at 0.4 `limit`), scores
/// each with `score` (lower is better), and refits the Gaussian to the `elite` best
/// (its spread kept at 2 N m or more). `score` also says whether a plan is good enough:
/// the search then stops at once and returns true. The caller keeps what it needs of
/// the plans it scored.
pub fn cross_entropy(
    rng: &mut ChaCha8Rng,
    start: &[Real],
    limit: Real,
    rounds: usize,
    candidates: usize,
    elite: usize,
    mut score: impl FnMut(&[Real]) -> (Real, bool),
) -> bool {
    let (candidates, h) = (candidates.max(1), start.len());
    let elite = elite.clamp(1, candidates);
    let (mut mean, mut std) = (start.to_vec(), vec![0.4 * limit; h]);
    for _ in 0..rounds {
        let mut scored: Vec<(Real, Vec<Real>)> = Vec::with_capacity(candidates);
        for c in 0..candidates {
            let plan: Vec<Real> = (0..h)
                .map(|k| {
                    let z: Real = StandardNormal.sample(rng);
                    let dz = if c == 0 { 0.0 } else { std[k] * z };
                    (mean[k] + dz).clamp(-limit, limit)
                })
                .collect();
            let (cost, good) = score(&plan);
            if good {
                return true;
            }
            scored.push((cost, plan));
        }
        scored.sort_by(|a, b| a.0.total_cmp(&b.0));
        for k in 0..h {
            let xs = scored[..elite].iter().map(|(_, p)| p[k]);
            let mu = xs.clone().sum::<Real>() / elite as Real;
            let var = xs.map(|x| (x - mu).powi(2)).sum::<Real>() / elite as Real;
            mean[k] = mu;
            std[k] = var.sqrt().max(2.0);
        }
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::balance::balanced_q1;
    use crate::state;
    use crate::system::{SimConfig, System};

    /// Runs `law` (or the layer over it) for `seconds` at 250 Hz on the nominal robot
    /// (µ 0.4, ±200 N m) from `s0`; returns the lowest CoM height and the final error.
    fn run(s0: &State, gains: BalanceGains, layered: bool, seconds: Real) -> (Real, Real) {
        let m = Model::new(crate::Params { mu: 0.4, ..Default::default() }).unwrap();
        let mut sys = System::new(m);
        sys.set_state(s0, 0).unwrap();
        let mut rec = Recovery::new(&m, gains).unwrap();
        let (period, limit) = (4e-3, 200.0);
        let sim = SimConfig::default();
        let sub = (period / sim.dt).round() as usize;
        let mut lowest = Real::INFINITY;
        for _ in 0..(seconds / period) as usize {
            let s = *sys.state();
            let tau = if layered { rec.torque(&m, &s, period, limit) } else { gains.torque(&m, &s) };
            sys.advance(&sim, tau.clamp(-limit, limit), sub);
            lowest = lowest.min(com_offset(&m, sys.state())[1]);
        }
        (lowest, balance_error(sys.state(), gains.q1d, gains.q2d))
    }

    /// The Balance episode with seed `seed` of `cfg`, reset, and the recovery layer for
    /// its target.
    fn episode_with_layer(
        m: &Model,
        cfg: &crate::task::TaskConfig,
        seed: u64,
    ) -> (crate::task::episode::Env, Recovery) {
        let mut env = crate::task::episode::Env::new(*m, 0);
        env.seed(seed);
        env.reset(cfg, &[]).unwrap();
        let (q1d, q2d) = env.ep.q_target;
        let rec = Recovery::new(m, BalanceGains::new(m, q1d, q2d).unwrap()).unwrap();
        (env, rec)
    }

    /// A Balance start with joint rates of about 0.5 rad/s (episode 0 of the basin
    /// study's ±0.5 rad/s cell): eq (13) folds the knee until the CoM is 0.27 m
    /// high (the task's fall is 0.25 m), the layer recovers.
    #[test]
    fn recovers_where_eq13_folds() {
        let m = Model::default();
        let q2d = 0.571;
        let gains = BalanceGains::new(&m, balanced_q1(&m, q2d), q2d).unwrap();
        let s0 = state::at_rest(0.0, -m.resting_penetration(), 1.373, 0.599);
        let mut s0 = s0;
        s0[state::W1] = -0.03;
        s0[state::W2] = 0.46;
        let (low, _) = run(&s0, gains, false, 0.6);
        assert!(low < 0.3, "eq (13) alone should fold: lowest CoM {low}");
        let (low, err) = run(&s0, gains, true, 8.0);
        // It keeps the CoM above the task's fall height (0.25 m), just above its own margin.
        assert!(low > 0.29, "the layer should keep the CoM up: lowest {low}");
        assert!(err < 1e-2, "and rebalance: error {err}");
    }

    /// A Balance episode with start rates of ±0.5 rad/s (seed 1001) where no pole spread
    /// stays safe and the layer alone falls; its search finds torques that recover, and
    /// the same episode run twice gives the same torques bit for bit.
    #[test]
    fn search_recovers_where_no_spread_does() {
        use crate::task::termination::Termination;
        use crate::task::TaskConfig;
        let m = Model::default();
        let cfg = TaskConfig { velocity_perturbation: 0.5, ..TaskConfig::balance() };
        let run = |search: bool| {
            let (mut env, mut rec) = episode_with_layer(&m, &cfg, 1001);
            if !search {
                rec.search = None;
            }
            let mut torques = vec![];
            for _ in 0..cfg.max_steps() {
                let s = *env.sys.state();
                let tau = rec.torque(&m, &s, cfg.control_period, cfg.torque_limit);
                torques.push(tau);
                let out = env.step(&cfg, tau / cfg.torque_limit);
                if out.termination.is_some() || out.truncated {
                    return (
                        out.termination == Some(Termination::Fell),
                        env.ep.recovered_at.is_some(),
                        rec.searches(),
                        torques,
                    );
                }
            }
            (false, env.ep.recovered_at.is_some(), rec.searches(), torques)
        };
        let (fell, _, searches, _) = run(false);
        assert!(fell && searches == 0, "without its search the layer should fall here");
        let (fell, recovered, searches, torques) = run(true);
        assert!(
            !fell && recovered && searches > 0,
            "fell {fell}, recovered {recovered}, {searches} searches"
        );
        assert_eq!(run(true).3, torques);
    }

    /// A Balance episode under pushes at 0.5/s (the basin study's seed 1013) with
    /// `robust=True`'s controller: a push at 1.28 s leaves no law safe and the search
    /// finds nothing better than the layer; a second push 0.1 s later finds the layer
    /// still without a safe law. Waiting for a safe law before searching again, the
    /// robot falls; searching again after [`SearchConfig::retry`], it does not.
    #[test]
    fn searches_again_after_a_push() {
        use crate::controller::adapt::{AdaptiveBalance, IdentifyConfig};
        use crate::task::termination::Termination;
        use crate::task::TaskConfig;
        let m = Model::default();
        let cfg = TaskConfig { velocity_perturbation: 0.15, push_rate: 0.5, ..TaskConfig::balance() };
        let fell = |retry: Real| {
            let (mut env, mut rec) = episode_with_layer(&m, &cfg, 1013);
            rec.search = rec.search.map(|c| SearchConfig { retry, ..c });
            let mut estimate = AdaptiveBalance::new(IdentifyConfig::default().prior);
            let period = cfg.control_period;
            for _ in 0..cfg.max_steps() {
                let s = *env.sys.state();
                let tau =
                    estimate.act_with(&m, &s, period, cfg.torque_limit, |l| rec.torque(&m, &s, period, l));
                let out = env.step(&cfg, tau / cfg.torque_limit);
                if out.termination.is_some() || out.truncated {
                    return (out.termination == Some(Termination::Fell), rec.searches());
                }
            }
            (false, rec.searches())
        };
        let (never, searches_never) = fell(1e9);
        let (retried, searches_retried) = fell(SearchConfig::default().retry);
        assert!(never, "without retrying the robot should fall ({searches_never} searches)");
        assert!(!retried && searches_retried > searches_never, "fell {retried}, {searches_retried} searches");
    }

    /// The jitter of clean observations of a balancing robot is that of the physics
    /// (below 1e-4 rad), of noisy ones √2 times the angle noise; under noise the layer
    /// runs no search, where from clean observations of the same start it does.
    #[test]
    fn jitter_tells_a_noisy_sensor_and_stops_the_search() {
        use crate::task::TaskConfig;
        use rand_distr::Normal;
        let m = Model::default();
        let cfg = TaskConfig { velocity_perturbation: 0.5, ..TaskConfig::balance() };
        let run = |noise: Real| {
            let (mut env, mut rec) = episode_with_layer(&m, &cfg, 1001);
            let mut rng = ChaCha8Rng::seed_from_u64(3);
            let z = Normal::new(0.0, 1.0).unwrap();
            for _ in 0..250 {
                let mut s = *env.sys.state();
                for i in 0..state::W2 + 1 {
                    s[i] += if i < state::VX { noise } else { 10.0 * noise } * z.sample(&mut rng);
                }
                let tau = rec.torque(&m, &s, cfg.control_period, cfg.torque_limit);
                let out = env.step(&cfg, tau / cfg.torque_limit);
                if out.termination.is_some() || out.truncated {
                    break;
                }
            }
            (rec.jitter(), rec.searches())
        };
        let (clean, searches) = run(0.0);
        assert!(clean < 1e-4 && searches > 0, "clean: jitter {clean}, {searches} searches");
        let (noisy, searches) = run(0.002);
        let expected = 0.002 * std::f64::consts::SQRT_2;
        assert!((noisy - expected).abs() < 0.2 * expected, "noisy: jitter {noisy}");
        assert_eq!(searches, 0);
        // A push: the knee rate jumps by 5 rad/s between two clean observations.
        let mut j = AngleJitter::default();
        let mut s = State::zeros();
        for k in 0..100 {
            if k == 50 {
                s[state::W2] += 5.0;
            }
            s[state::Q2] += 4e-3 * s[state::W2];
            j.update(&s, 4e-3);
        }
        assert!(j.settled() && j.rms() < 0.2 * SEARCH_JITTER_LIMIT, "after a push: jitter {}", j.rms());
    }

    /// A decoded layer is checked: the default one passes, an out-of-range choice or an
    /// unbounded search does not.
    #[test]
    fn validate_rejects_what_a_corrupt_snapshot_could_hold() {
        let m = Model::default();
        let rec = Recovery::new(&m, BalanceGains::for_knee_angle(&m, 0.0).unwrap()).unwrap();
        rec.validate().unwrap();
        let e = Recovery { current: 9, ..rec }.validate().unwrap_err().to_string();
        assert!(e.contains("law 9 of 4"), "{e}");
        let e = Recovery { plan_len: MAX_PLAN + 1, ..rec }.validate().unwrap_err().to_string();
        assert!(e.contains("plan of 17"), "{e}");
        let endless = SearchConfig { rounds: usize::MAX, ..SearchConfig::default() };
        let e = Recovery { search: Some(endless), ..rec }.validate().unwrap_err().to_string();
        assert!(e.contains("search settings out of range"), "{e}");
        let nan = SearchConfig { judge: Real::NAN, ..SearchConfig::default() };
        assert!(Recovery { search: Some(nan), ..rec }.validate().is_err());
        let nan = SearchConfig { retry: Real::NAN, ..SearchConfig::default() };
        assert!(Recovery { search: Some(nan), ..rec }.validate().is_err());
        let e = Recovery { retry_in: Real::INFINITY, ..rec }.validate().unwrap_err().to_string();
        assert!(e.contains("non-finite plan, decision or retry time"), "{e}");
    }

    /// Near the target the layer is eq (13): the same law, so the same torques.
    #[test]
    fn hands_over_to_eq13_near_the_target() {
        let m = Model::default();
        let gains = BalanceGains::for_knee_angle(&m, -0.3).unwrap();
        let mut rec = Recovery::new(&m, gains).unwrap();
        let mut s = state::at_rest(0.0, -m.resting_penetration(), gains.q1d + 0.005, gains.q2d - 0.005);
        s[state::W1] = 0.02;
        for _ in 0..10 {
            assert_eq!(rec.torque(&m, &s, 4e-3, 200.0), gains.torque(&m, &s));
            assert_eq!(rec.spread(), 1.0);
        }
        assert_eq!(rec.searches(), 0);
    }
}
