//! The reward terms of a step; their sum is the reward.

use crate::math::Real;

use super::config::{TaskConfig, TaskKind};

/// Number of reward terms.
pub const N_TERMS: usize = 4;
/// Names of the reward terms (keys of the step `info`), in [`RewardTerms::to_array`] order.
pub const NAMES: [&str; N_TERMS] = ["reward_alive", "reward_error", "reward_torque", "reward_terminal"];

/// The terms of one step's reward.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RewardTerms {
    /// Survival bonus (zero on the step that ends in a fall or divergence).
    pub alive: Real,
    /// Balance: bonus for closeness to the target; Hop: penalty for the distance to go.
    pub error: Real,
    /// Torque penalty.
    pub torque: Real,
    /// Success bonus and fall penalty.
    pub terminal: Real,
}

impl RewardTerms {
    /// The terms of a step. `balance_error` is the balance error after the step,
    /// `to_go` the hop distance still to go (the current hop's), `action` the clipped action,
    /// `failed` whether the step ended the episode by a fall or divergence, and
    /// `terminal` the success bonus less the fall penalty.
    pub fn new(
        cfg: &TaskConfig,
        balance_error: Real,
        to_go: Real,
        action: Real,
        failed: bool,
        terminal: Real,
    ) -> Self {
        RewardTerms {
            alive: if failed { 0.0 } else { cfg.w_alive },
            error: match cfg.kind {
                TaskKind::Balance => cfg.w_error * (-balance_error / cfg.error_scale).exp(),
                TaskKind::Hop | TaskKind::HopSequence => -cfg.w_error * to_go.abs(),
            },
            torque: -cfg.w_torque * action * action,
            terminal,
        }
    }

    /// The reward: the sum of the terms.
    pub fn total(&self) -> Real {
        self.alive + self.error + self.torque + self.terminal
    }

    /// The terms in [`NAMES`] order.
    pub fn to_array(&self) -> [Real; N_TERMS] {
        [self.alive, self.error, self.torque, self.terminal]
    }
}

/// Hop's success bonus: the full bonus for a landing on target, nothing at 10 cm off.
pub fn hop_success_bonus(cfg: &TaskConfig, hop_error: Real) -> Real {
    cfg.success_bonus * (1.0 - (hop_error / 0.1).min(1.0))
}
