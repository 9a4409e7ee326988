//! The paper's analytic controller: balance (eqs 8–17), trajectory tracking (eq 18),
//! launch by time reversal (§III-B), flight foot placement (eqs 19–20), landing and
//! rebalancing, plus a hop planner and a batched policy wrapper.

pub mod adapt;
pub mod balance;
pub mod evaluate;
pub mod flight;
pub mod friction;
pub mod hop;
pub mod launch;
pub mod planner;
pub mod policy;
pub mod recovery;
pub mod stance;
pub mod tracking;

use crate::math::Real;

/// What an actuator with limit `±limit` applies for a commanded torque: the torque
/// clamped, or 0 for a non-finite one (a controller never passes NaN to the physics).
pub fn limit_torque(tau: Real, limit: Real) -> Real {
    if tau.is_finite() {
        tau.clamp(-limit, limit)
    } else {
        0.0
    }
}
