//! Episode metrics, reported when an episode ends.

use crate::math::Real;

use super::config::{TaskConfig, TaskKind};
use super::episode::Episode;

/// Number of episode metrics.
pub const N_METRICS: usize = 17;
/// Names of the metrics, in [`write()`] order (NaN where a metric does not apply).
pub const NAMES: [&str; N_METRICS] = [
    "recovered",
    "time_to_recovery",
    "max_slip_distance",
    "peak_torque",
    "energy_used",
    "hop_length",
    "hop_error",
    "flight_time",
    "slip_liftoff",
    "slip_landing",
    "time_to_rebalance",
    "hops_done",
    "fell",
    "diverged",
    "success",
    "episode_return",
    "episode_length",
];

/// Writes the metrics of episode `ep` of task `cfg` whose foot ended at `x_end`.
pub fn write(cfg: &TaskConfig, ep: &Episode, x_end: Real, out: &mut [f64]) {
    let kind = cfg.kind;
    let nan = Real::NAN;
    let b = |v: bool| if v { 1.0 } else { 0.0 };
    let hop = kind.is_hop();
    // One hop: foot start to end; a sequence: the whole distance, every hop's in
    // `Episode::hop_lengths`.
    let hop_length = x_end - ep.x_origin;
    // The worst hop: those that rebalanced, and the one under way when the episode ended.
    let hop_error = if ep.hops_done < ep.n_hops {
        ep.worst_error.max((ep.hop_length_so_far(x_end) - ep.target).abs())
    } else {
        ep.worst_error
    };
    // The flight, slips and rebalance are the last hop's (a sequence's tracker restarts per hop).
    let h = &ep.hop;
    let vals = [
        if hop { nan } else { b(ep.recovered_at.is_some()) },
        if hop { nan } else { ep.recovered_at.unwrap_or(nan) },
        if hop { nan } else { ep.max_slip },
        ep.peak_torque,
        ep.energy,
        if hop { hop_length } else { nan },
        if hop { hop_error } else { nan },
        if hop { h.flight_time().unwrap_or(nan) } else { nan },
        if hop { h.slip_launch } else { nan },
        if hop { h.slip_landing } else { nan },
        if hop { h.time_to_rebalance().unwrap_or(nan) } else { nan },
        if kind == TaskKind::HopSequence { ep.hops_done as Real } else { nan },
        b(ep.fell),
        b(ep.diverged),
        b(ep.success(cfg)),
        ep.ret,
        ep.steps as Real,
    ];
    out.copy_from_slice(&vals);
}
