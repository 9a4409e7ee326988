//! Which pushes could any torque-limited controller recover from? A hopper balanced at
//! rest in a Balance target configuration (µ 0.4, 250 Hz, ±200 N m, the true state
//! observed) gets one push of the Balance task's kind (a horizontal impulse on the
//! upper link, 2–6 N s, either sign), then:
//!
//! * the paper's balance law (eq 13) acts for 5 s;
//! * a search over torque sequences acts for the first 1.6 s or 3 s (16 or 30
//!   piecewise-constant torques of 0.1 s within the limit; the cross-entropy method: 20
//!   rounds of 256 candidates, the best 26 refitting a Gaussian, started from eq (13)'s
//!   own torques; the better of the two searches counts), and eq (13) the rest of 5 s.
//!
//! Recovered: not fallen (the task's fall: knee or head on the ground, CoM below 0.25 m
//! or over 0.4 m from the foot) and balanced within 0.01 at 5 s. A recovery the search
//! finds is an existence proof (a controller could do it); the search failing proves
//! nothing, but bounds what a torque-only recovery that hands back to eq (13) does.
//!
//! Run: `cargo run --release -p hopper_core --example push_recovery > docs/push_recovery.txt`
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

use hopper_core::controller::balance::{balance_error, BalanceGains};
use hopper_core::task::episode::Env;
use hopper_core::task::termination::Termination;
use hopper_core::task::TaskConfig;
use hopper_core::{Model, Real};

const TARGETS: [Real; 3] = [-1.0, -0.3, 0.4];
const PUSHES: [Real; 10] = [-6.0, -5.0, -4.0, -3.0, -2.0, 2.0, 3.0, 4.0, 5.0, 6.0];
/// The searches' horizons, in segments.
const HORIZONS: [usize; 2] = [16, 30];
const SEGMENT: Real = 0.1;
const ROUNDS: usize = 20;
const CANDIDATES: usize = 256;
const ELITE: usize = 26;

/// How one 5 s episode ended.
#[derive(Debug, Clone, Copy)]
struct Outcome {
    /// Time of the fall, if it fell \[s\].
    fell_at: Option<Real>,
    /// Balance error at the end.
    error: Real,
}

impl Outcome {
    fn recovered(&self, tol: Real) -> bool {
        self.fell_at.is_none() && self.error < tol
    }

    /// What the search minimises: a fall costs more the earlier it comes; otherwise the
    /// final balance error.
    fn cost(&self) -> Real {
        match self.fell_at {
            Some(t) => 1e3 + 1e2 * (5.0 - t),
            None => self.error,
        }
    }
}

/// The episode: pushed by `push` at rest in target `q2d`, torque `plan[k]` over segment k
/// (none: eq 13 throughout), then eq (13). Also returns eq (13)'s mean torque per segment.
fn episode(
    m: &Model,
    cfg: &TaskConfig,
    q2d: Real,
    push: Real,
    plan: Option<&[Real]>,
) -> (Outcome, Vec<Real>) {
    let mut env = Env::new(*m, 0);
    env.reset(cfg, &[q2d]).expect("a valid target");
    env.sys.apply_push(push);
    let (q1d, _) = env.ep.q_target;
    let gains = BalanceGains::new(m, q1d, q2d).expect("balanced target");
    let per_segment = (SEGMENT / cfg.control_period).round() as usize;
    let segments = plan.map_or(*HORIZONS.iter().max().expect("horizons"), |p| p.len());
    let mut law = vec![0.0; segments];
    for k in 0..cfg.max_steps() {
        let s = *env.sys.state();
        let seg = k / per_segment;
        let own = gains.torque(m, &s).clamp(-cfg.torque_limit, cfg.torque_limit);
        if seg < segments {
            law[seg] += own / per_segment as Real;
        }
        let tau = match plan {
            Some(p) if seg < segments => p[seg],
            _ => own,
        };
        let out = env.step(cfg, tau / cfg.torque_limit);
        if let Some(t) = out.termination {
            let fell_at = (t != Termination::Rebalanced).then(|| (k + 1) as Real * cfg.control_period);
            return (Outcome { fell_at, error: Real::INFINITY }, law);
        }
    }
    let error = balance_error(env.sys.state(), q1d, q2d);
    (Outcome { fell_at: None, error }, law)
}

/// The cross-entropy search over `start.len()` segments; returns the best outcome found.
fn search(m: &Model, cfg: &TaskConfig, q2d: Real, push: Real, start: &[Real]) -> Outcome {
    let limit = cfg.torque_limit;
    let segments = start.len();
    let seed = ((q2d * 10.0) as i64 * 100 + push as i64) as u64 * 64 + segments as u64;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut mean, mut std) = (start.to_vec(), vec![0.4 * limit; segments]);
    let mut best: Option<Outcome> = None;
    for _ in 0..ROUNDS {
        let mut scored: Vec<(Real, Vec<Real>)> = (0..CANDIDATES)
            .map(|c| {
                let plan: Vec<Real> = (0..segments)
                    .map(|k| {
                        let z: Real = StandardNormal.sample(&mut rng);
                        // The first candidate is the mean itself.
                        let dz = if c == 0 { 0.0 } else { std[k] * z };
                        (mean[k] + dz).clamp(-limit, limit)
                    })
                    .collect();
                let out = episode(m, cfg, q2d, push, Some(&plan)).0;
                if best.is_none_or(|b| out.cost() < b.cost()) {
                    best = Some(out);
                }
                (out.cost(), plan)
            })
            .collect();
        scored.sort_by(|a, b| a.0.total_cmp(&b.0));
        for k in 0..segments {
            let xs: Vec<Real> = scored[..ELITE].iter().map(|(_, p)| p[k]).collect();
            let mu = xs.iter().sum::<Real>() / ELITE as Real;
            let var = xs.iter().map(|x| (x - mu).powi(2)).sum::<Real>() / ELITE as Real;
            mean[k] = mu;
            std[k] = var.sqrt().max(2.0);
        }
    }
    best.expect("at least one candidate")
}

fn main() {
    let m = Model::default();
    let cfg = TaskConfig { angle_perturbation: 0.0, velocity_perturbation: 0.0, ..TaskConfig::balance() };
    let tol = cfg.balanced_tol;
    let cases: Vec<(Real, Real)> = TARGETS.iter().flat_map(|&q| PUSHES.map(|p| (q, p))).collect();
    let t0 = std::time::Instant::now();
    let results: Vec<(Outcome, Outcome)> = cases
        .par_iter()
        .map(|&(q2d, push)| {
            let (paper, law) = episode(&m, &cfg, q2d, push, None);
            let found = if paper.recovered(tol) {
                paper
            } else {
                let tries = HORIZONS.map(|h| search(&m, &cfg, q2d, push, &law[..h]));
                *tries.iter().min_by(|a, b| a.cost().total_cmp(&b.cost())).expect("a search")
            };
            (paper, found)
        })
        .collect();
    println!("# Push recovery: eq (13) against a search over torque-limited sequences\n");
    println!(
        "One push at rest in the target configuration, µ {}, {} Hz, ±{} N m; recovered = not fallen and within {tol} of balance at 5 s (`ok`); `fell t` = fell at t s; `off e` = standing, error e at 5 s. Search: {HORIZONS:?} torques of {SEGMENT} s, then eq (13) (cross-entropy, {ROUNDS} × {CANDIDATES} candidates each, the better one shown; run only where eq (13) fails).\n",
        cfg.params.mu,
        1.0 / cfg.control_period,
        cfg.torque_limit
    );
    let show = |o: &Outcome| match o.fell_at {
        Some(t) => format!("fell {t:.2}"),
        None if o.error < tol => "ok".into(),
        None => format!("off {:.3}", o.error),
    };
    print!("| q2d [rad] | controller |");
    for p in PUSHES {
        print!(" {p:+} N s |");
    }
    println!("\n|---|---|{}", "---|".repeat(PUSHES.len()));
    for (i, q2d) in TARGETS.iter().enumerate() {
        let row = &results[i * PUSHES.len()..(i + 1) * PUSHES.len()];
        print!("| {q2d} | eq (13) |");
        for (paper, _) in row {
            print!(" {} |", show(paper));
        }
        print!("\n| {q2d} | search, then eq (13) |");
        for (_, found) in row {
            print!(" {} |", show(found));
        }
        println!();
    }
    let count = |f: &dyn Fn(&(Outcome, Outcome)) -> bool| results.iter().filter(|r| f(r)).count();
    let n = results.len();
    println!(
        "\neq (13): {} of {n} pushes recovered, {} fell; with the search: {} recovered, {} fell. [{:.0} s]",
        count(&|r| r.0.recovered(tol)),
        count(&|r| r.0.fell_at.is_some()),
        count(&|r| r.1.recovered(tol)),
        count(&|r| r.1.fell_at.is_some()),
        t0.elapsed().as_secs_f64()
    );
}
