//! What is measured of a motion, defined once: a fall, and a hop's lift-off, flight,
//! touchdown, slip and rebalance. The planner's simulations
//! ([`controller::evaluate`](crate::controller::evaluate)), the RL tasks
//! ([`task`](crate::task)) and the figures all read these definitions.

use crate::contact::Contact;
use crate::dynamics::{com_offset, head, knee};
use crate::math::Real;
use crate::params::Model;
use crate::state::{self, State};
use serde::{Deserialize, Serialize};

/// Shortest airborne interval that counts as a flight \[s\]. The foot unloads briefly
/// in a crouch or at a landing bounce; a hop's flight lasts 0.2–0.4 s.
pub const MIN_FLIGHT: Real = 0.05;

/// A hop succeeds when it lands, rebalances and settles within this of the requested
/// length \[m\]: Hop-v1's success, the robust controller's study and planner (Hop-v0's
/// success is landing and rebalancing, its error reported beside it).
pub const HOP_TOLERANCE: Real = 0.03;

/// Any point other than the foot is below the ground: the knee or the head.
pub fn fallen(m: &Model, s: &State) -> bool {
    knee(m, s)[1] < 0.0 || head(m, s)[1] < 0.0
}

/// One hop, measured from the physics steps of a simulation: the first flight (an
/// airborne interval of at least [`MIN_FLIGHT`]), its touchdown, the slip before and
/// after it, and the rebalance after it.
///
/// Times are on the caller's clock (the planner stamps a whole control period with
/// its start, the tasks stamp each physics step with its end).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct HopTracker {
    airborne_since: Option<Real>,
    /// Start of the flight \[s\].
    pub liftoff: Option<Real>,
    /// End of the flight: the foot is back on the ground \[s\].
    pub touchdown: Option<Real>,
    /// Foot x just after touchdown \[m\].
    pub x_touchdown: Real,
    /// CoM offset X just after touchdown, on the model that was simulated \[m\].
    pub touchdown_x: Real,
    /// Foot velocity `(ẋ, ẏ)` just before touchdown [m/s].
    pub touchdown_velocity: (Real, Real),
    /// Distance the foot slid on the ground before the flight (the launch) \[m\].
    pub slip_launch: Real,
    /// Distance the foot slid on the ground after touchdown \[m\].
    pub slip_landing: Real,
    /// When the hopper first counted as balanced after touchdown \[s\].
    pub rebalanced: Option<Real>,
}

/// What [`HopTracker::record`] reads of the states before and after one physics step.
#[derive(Debug, Clone, Copy)]
pub struct StepEnds {
    /// Foot x before the step \[m\].
    pub before_x: Real,
    /// Foot velocity `(ẋ, ẏ)` before the step [m/s].
    pub before_v: (Real, Real),
    /// Foot x after the step \[m\].
    pub after_x: Real,
}

impl HopTracker {
    /// Records one physics step at time `t`, from `before` (in contact: `was_contact`)
    /// to `after` with contact `c`, on model `m`.
    pub fn substep(
        &mut self,
        m: &Model,
        t: Real,
        before: &State,
        was_contact: bool,
        after: &State,
        c: &Contact,
    ) {
        let ends = StepEnds {
            before_x: before[state::X],
            before_v: (before[state::VX], before[state::VY]),
            after_x: after[state::X],
        };
        self.record(t, &ends, was_contact, c, || com_offset(m, after)[0]);
    }

    /// Whether a step with these contacts can change the tracker: it slipped, or the
    /// contact began or ended (the other steps are no-ops of [`HopTracker::substep`]).
    #[inline]
    pub fn step_matters(was_contact: bool, c: &Contact) -> bool {
        c.slipping || was_contact != c.in_contact
    }

    /// [`HopTracker::substep`] from what it reads of the two states; `touchdown_x` is
    /// the CoM offset X after the step, asked for at a touchdown only.
    pub fn record(
        &mut self,
        t: Real,
        ends: &StepEnds,
        was_contact: bool,
        c: &Contact,
        touchdown_x: impl FnOnce() -> Real,
    ) {
        if c.slipping {
            let dx = (ends.after_x - ends.before_x).abs();
            if self.touchdown.is_some() {
                self.slip_landing += dx;
            } else {
                self.slip_launch += dx;
            }
        }
        if self.touchdown.is_some() {
            return;
        }
        if was_contact && !c.in_contact {
            self.airborne_since = Some(t);
        }
        if !was_contact && c.in_contact {
            if let Some(a) = self.airborne_since.take() {
                if t - a >= MIN_FLIGHT {
                    self.liftoff = Some(a);
                    self.touchdown = Some(t);
                    self.x_touchdown = ends.after_x;
                    self.touchdown_x = touchdown_x();
                    self.touchdown_velocity = ends.before_v;
                }
            }
        }
    }

    /// Checks the rebalance at time `t` (once per control period): after touchdown, on
    /// the ground and with balance error `error` below `tol`. True the first time.
    pub fn check_rebalanced(&mut self, t: Real, error: Real, in_contact: bool, tol: Real) -> bool {
        if self.touchdown.is_some() && self.rebalanced.is_none() && in_contact && error < tol {
            self.rebalanced = Some(t);
            return true;
        }
        false
    }

    /// Lift-off to touchdown \[s\].
    pub fn flight_time(&self) -> Option<Real> {
        Some(self.touchdown? - self.liftoff?)
    }

    /// Touchdown to rebalanced \[s\].
    pub fn time_to_rebalance(&self) -> Option<Real> {
        Some(self.rebalanced? - self.touchdown?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(in_contact: bool, slipping: bool) -> Contact {
        Contact { in_contact, slipping, ..Contact::default() }
    }

    #[test]
    fn short_unloading_is_not_a_flight_and_slip_is_split_at_touchdown() {
        let m = Model::default();
        let mut h = HopTracker::default();
        let s = |x: Real| state::at_rest(x, 0.0, 1.5, 0.0);
        // Slides 1 mm, unloads for 10 ms (no flight), flies 0.3 s, slides 2 mm. The
        // step that touches down still counts as the launch's (its slip came before).
        h.substep(&m, 0.0, &s(0.0), true, &s(0.001), &c(true, true));
        h.substep(&m, 0.01, &s(0.001), true, &s(0.001), &c(false, false));
        h.substep(&m, 0.02, &s(0.001), false, &s(0.001), &c(true, false));
        assert_eq!(h.touchdown, None);
        h.substep(&m, 0.1, &s(0.001), true, &s(0.001), &c(false, false));
        h.substep(&m, 0.4, &s(0.499), false, &s(0.5), &c(true, true));
        h.substep(&m, 0.41, &s(0.5), true, &s(0.502), &c(true, true));
        assert_eq!((h.liftoff, h.touchdown), (Some(0.1), Some(0.4)));
        assert!((h.flight_time().unwrap() - 0.3).abs() < 1e-12);
        assert!((h.slip_launch - 0.002).abs() < 1e-12, "{}", h.slip_launch);
        assert!((h.slip_landing - 0.002).abs() < 1e-12, "{}", h.slip_landing);
        assert_eq!(h.x_touchdown, 0.5);
        // A second flight does not replace the first.
        h.substep(&m, 1.0, &s(0.5), true, &s(0.5), &c(false, false));
        h.substep(&m, 1.5, &s(0.5), false, &s(0.9), &c(true, false));
        assert_eq!(h.touchdown, Some(0.4));
        // Rebalanced only on the ground, below the tolerance, once.
        assert!(!h.check_rebalanced(2.0, 0.5, true, 1e-2));
        assert!(!h.check_rebalanced(2.1, 1e-3, false, 1e-2));
        assert!(h.check_rebalanced(2.2, 1e-3, true, 1e-2));
        assert!(!h.check_rebalanced(2.3, 1e-4, true, 1e-2));
        assert!((h.time_to_rebalance().unwrap() - 1.8).abs() < 1e-12);
    }
}
