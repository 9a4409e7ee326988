//! Which friction the robot stands on, probed before a hop.
//!
//! A hop planned for the friction coefficient of the model lands only in a band of
//! true friction: a single plan over µ ∈ [0.2, 0.8] does not exist in the planner's
//! family (`examples/robust_study.rs`: the plans robust over {0.3, 0.8} fall at
//! µ = 0.2, and with 0.2 in the robust set they still do). The friction is not known
//! to the controller, but it can test it: while balancing before the launch, a torque
//! pulse whose stance ground force (eqs 1–4 with the foot pinned) has
//! `|Fx| = r Fy` moves the foot for good only if `µ < r`; if the foot sticks its
//! displacement is the contact's elastic one, gone 0.1 s later. A test per ratio of
//! [`PROBE_RATIOS`] sorts the robot into a friction bracket; the hop is planned for
//! the bracket ([`BRACKETS`]), the highest one on the controller's own model.
//!
//! The test needs the foot position to resolve a fraction of a millimetre: a slip is
//! declared only when the displacement exceeds both [`MIN_SLIP`] and six standard
//! errors of the noise seen in the observed foot position, so that under sensor noise
//! the probe reports the highest bracket (the controller's own plan) rather than a
//! guess.

use serde::{Deserialize, Serialize};

use crate::controller::stance::{self, stance_part};
use crate::math::Real;
use crate::params::Model;
use crate::state::{self, State};

/// Ground-force ratios `|Fx| / Fy` tested, in increasing order: a robot that slips
/// under ratio `r` has `µ < r`. The bracket a robot falls in is the number of ratios
/// under which it did not slip.
pub const PROBE_RATIOS: [Real; 2] = [0.25, 0.35];

/// How to plan for one friction bracket below the last ratio that held.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrictionBracket {
    /// Friction coefficient of the model the hop is planned on (the bracket's lowest).
    pub plan_mu: Real,
    /// Friction coefficients the plan must also land under
    /// ([`PlannerConfig::robust_mu`](crate::controller::planner::PlannerConfig::robust_mu)).
    pub robust_mu: &'static [Real],
}

/// The brackets below [`PROBE_RATIOS`]: `BRACKETS[k]` for a robot that held under `k`
/// ratios and slipped under the next; a robot that held under all of them hops on the
/// controller's own plan. Measured on `examples/robust_study.rs`'s cells (µ 0.2 and
/// 0.3 with masses ×0.8, ×1.2): the bracket plans land the 0.3 and 0.4 m hops at
/// µ = 0.2 and the 0.6 m hop at µ = 0.3, which the controller's plan does not.
pub const BRACKETS: [FrictionBracket; 2] = [
    FrictionBracket { plan_mu: 0.2, robust_mu: &[0.225] },
    FrictionBracket { plan_mu: 0.3, robust_mu: &[0.25, 0.35] },
];

/// Smallest lasting foot displacement that counts as a slip \[m\] (the elastic one
/// under a test that holds is below 0.1 mm and returns; a slip at µ = r − 0.01 moves
/// the foot 0.26 mm for good).
pub const MIN_SLIP: Real = 1e-4;

/// Balancing after the identification dither before the first test \[s\].
pub const PROBE_DELAY: Real = 0.3;
/// Foot position averaged before and after each test \[s\].
const WINDOW: Real = 0.04;
/// The test pulse at `+r` \[s\]; it is followed by twice as long at `−r/2`, which
/// takes the momentum back out without sliding the foot back (µ > r/2 for every
/// robot the probe is meant for).
const PULSE: Real = 0.02;
/// From the end of the doublet to the window after it: the elastic return \[s\].
const RETURN: Real = 0.1;
/// One test: window, doublet, return, window \[s\].
pub const PROBE_LENGTH: Real = 2.0 * WINDOW + 3.0 * PULSE + RETURN;

/// Time the probe needs after the dither, before the launch \[s\].
pub fn probe_time() -> Real {
    PROBE_DELAY + PROBE_RATIOS.len() as Real * PROBE_LENGTH
}

/// Count, sum and sum of squares of the observed foot x over a window.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
struct Moments {
    n: Real,
    sum: Real,
    sum_sq: Real,
}

impl Moments {
    fn add(&mut self, x: Real) {
        // Raw positions: within metres of the origin the variance below loses nothing
        // that matters at a tenth of a millimetre; thousands of metres out its rounding
        // grows to a fraction of a millimetre, which only raises the slip threshold
        // (the probe then errs towards the highest bracket, the controller's own plan).
        self.n += 1.0;
        self.sum += x;
        self.sum_sq += x * x;
    }

    fn mean(&self) -> Real {
        self.sum / self.n.max(1.0)
    }

    fn variance(&self) -> Real {
        if self.n < 2.0 {
            return 0.0;
        }
        ((self.sum_sq - self.sum * self.sum / self.n) / (self.n - 1.0)).max(0.0)
    }
}

/// The friction tests of one hop, in progress or done.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct FrictionProbe {
    /// Index of the test under way (`PROBE_RATIOS.len()` when none is left).
    test: usize,
    before: Moments,
    after: Moments,
    /// The bracket, once known: the number of ratios under which the foot held.
    bracket: Option<usize>,
    /// Whether [`take_bracket`](Self::take_bracket) has handed the bracket out.
    reported: bool,
}

impl FrictionProbe {
    /// The model torque for time `t` since the probe began (the end of
    /// [`PROBE_DELAY`]), observing `obs`; `None` outside a doublet (balance there).
    /// Records the foot position for the test under way and decides it at its end.
    pub fn torque(&mut self, m: &Model, obs: &State, t: Real) -> Option<Real> {
        if self.bracket.is_some() || t < 0.0 {
            return None;
        }
        let k = (t / PROBE_LENGTH).floor() as usize;
        if k > self.test {
            self.decide();
            if self.bracket.is_some() {
                return None;
            }
        }
        let &r = PROBE_RATIOS.get(self.test)?;
        let tk = t - self.test as Real * PROBE_LENGTH;
        let x = obs[state::X];
        if tk < WINDOW {
            self.before.add(x);
            None
        } else if tk < WINDOW + 3.0 * PULSE {
            let r = if tk < WINDOW + PULSE { r } else { -0.5 * r };
            // F = f0 + f1 τ on the stance model; |Fx| = r Fy at
            // τ = (r f0y − f0x) / (f1x − r f1y).
            let a = stance::affine(m, &stance_part(obs));
            let den = a.f1[0] - r * a.f1[1];
            let tau = (r * a.f0[1] - a.f0[0]) / den;
            (den.abs() > 1e-9 && tau.is_finite()).then_some(tau)
        } else if tk < 2.0 * WINDOW + 3.0 * PULSE + RETURN {
            if tk >= WINDOW + 3.0 * PULSE + RETURN {
                self.after.add(x);
            }
            None
        } else {
            None
        }
    }

    /// Ends the test under way: a slip fixes the bracket, a hold moves to the next test
    /// (past the last one, the highest bracket).
    fn decide(&mut self) {
        let (b, a) = (self.before, self.after);
        let se = ((b.variance() * (b.n - 1.0).max(0.0) + a.variance() * (a.n - 1.0).max(0.0))
            / (b.n + a.n - 2.0).max(1.0))
        .sqrt()
            * (1.0 / b.n.max(1.0) + 1.0 / a.n.max(1.0)).sqrt();
        let moved = (a.mean() - b.mean()).abs();
        // No samples after the doublet (a control period longer than the window): no
        // evidence of a slip.
        let slipped = a.n > 0.0 && b.n > 0.0 && moved > MIN_SLIP.max(6.0 * se);
        if slipped {
            self.bracket = Some(self.test);
        } else {
            self.test += 1;
            self.before = Moments::default();
            self.after = Moments::default();
            if self.test >= PROBE_RATIOS.len() {
                self.bracket = Some(PROBE_RATIOS.len());
            }
        }
    }

    /// The bracket, the first time it is asked for after it became known.
    pub fn take_bracket(&mut self) -> Option<usize> {
        if self.reported {
            return None;
        }
        let b = self.bracket?;
        self.reported = true;
        Some(b)
    }

    /// The bracket, if known.
    pub fn bracket(&self) -> Option<usize> {
        self.bracket
    }

    /// Checks what a decoded snapshot could hold: a bracket and a test index in range.
    pub fn validate(&self) -> bool {
        self.test <= PROBE_RATIOS.len() && self.bracket.is_none_or(|b| b <= PROBE_RATIOS.len())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::balance::{rest_state, BalanceGains};
    use crate::params::Params;
    use crate::system::{SimConfig, System};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    /// The bracket the probe finds for a robot with friction `mu` and masses ×`mass`,
    /// balancing upright on the nominal model with its torques scaled by the true mass
    /// factor (as an identified controller does), observing positions and angles with
    /// noise of std `noise` (rates ×10).
    fn bracket_of(mu: Real, mass: Real, noise: Real) -> Option<usize> {
        let nominal = Model::default();
        let truth = Model::new(Params { mu, ..Params::default() }.with_mass_factor(mass)).unwrap();
        let gains = BalanceGains::for_knee_angle(&nominal, 0.0).unwrap();
        let mut sys = System::new(truth);
        sys.set_state(&rest_state(&truth, 0.0), 0).unwrap();
        let (period, sim) = (4e-3, SimConfig::default());
        let substeps = (period / sim.dt).round() as usize;
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let z = Normal::new(0.0, 1.0).unwrap();
        let mut probe = FrictionProbe::default();
        let mut t = 0.0;
        while t < probe_time() + 0.05 {
            let mut obs = *sys.state();
            for k in 0..8 {
                obs[k] += if k < 4 { noise } else { 10.0 * noise } * z.sample(&mut rng);
            }
            let tau = mass
                * probe
                    .torque(&nominal, &obs, t - PROBE_DELAY)
                    .unwrap_or_else(|| gains.torque(&nominal, &obs));
            sys.advance(&sim, tau, substeps);
            t += period;
        }
        assert!(sys.diverged().is_none());
        probe.bracket()
    }

    #[test]
    fn sorts_robots_into_friction_brackets() {
        for mass in [0.8, 1.0, 1.2] {
            for (mu, bracket) in
                [(0.2, 0), (0.24, 0), (0.26, 1), (0.3, 1), (0.34, 1), (0.36, 2), (0.4, 2), (0.8, 2)]
            {
                assert_eq!(bracket_of(mu, mass, 0.0), Some(bracket), "µ = {mu}, masses ×{mass}");
            }
        }
    }

    /// Under the comparison's smallest sensor noise a millimetre of slip is not
    /// evidence: the probe reports the highest bracket (the controller's own plan)
    /// whatever the friction, instead of a guess.
    #[test]
    fn under_sensor_noise_reports_the_highest_bracket() {
        for mu in [0.2, 0.3, 0.4] {
            assert_eq!(bracket_of(mu, 1.0, 0.002), Some(PROBE_RATIOS.len()), "µ = {mu}");
        }
    }

    #[test]
    fn hands_the_bracket_out_once() {
        let mut p = FrictionProbe { bracket: Some(1), ..FrictionProbe::default() };
        assert_eq!((p.take_bracket(), p.take_bracket(), p.bracket()), (Some(1), None, Some(1)));
        assert!(p.validate());
        assert!(!FrictionProbe { bracket: Some(3), ..FrictionProbe::default() }.validate());
        assert!(!FrictionProbe { test: 3, ..FrictionProbe::default() }.validate());
    }
}
