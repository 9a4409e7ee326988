//! The paper's analytic controller: balance (eqs 8–17), trajectory tracking (eq 18),
//! launch by time reversal (§III-B), flight foot placement (eqs 19–20), landing and
//! rebalancing, plus a hop planner and a batched policy wrapper.

pub mod adapt;
pub mod balance;
pub mod evaluate;
pub mod flight;
pub mod hop;
pub mod launch;
pub mod planner;
pub mod policy;
pub mod stance;
pub mod tracking;
