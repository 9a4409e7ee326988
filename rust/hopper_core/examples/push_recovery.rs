//! Which perturbations could any torque-limited controller recover from? Two sets of
//! Balance episodes (µ 0.4, 250 Hz, ±200 N m, the true state observed):
//!
//! * pushes: a hopper balanced at rest in a Balance target configuration gets one push
//!   of the Balance task's kind (a horizontal impulse on the upper link, 2–6 N s,
//!   either sign);
//! * start rates: the Balance task's episodes with start rates of ±0.5 rad/s (seeds
//!   1000…), the basin study's hardest start cell, where the recovery layer still falls;
//! * Poisson pushes: the basin study's pushes at 0.5/s (seeds 1000… and 5000…), where
//!   the robust controller (`robust=True`: mass estimate, layer and online search)
//!   falls, resumed one control period after the last push before the fall, with the
//!   rest of the episode's pushes as they came.
//!
//! Each is run for 5 s with the paper's balance law (eq 13), with the recovery layer
//! over it (`controller::recovery`) choosing pole spreads only, with the layer and its
//! online search (the robust controller's), and, where the spreads-only layer falls,
//! with an offline search over torque sequences for the first 0.8 s, 1.6 s or 3 s (8, 16 or 30
//! piecewise-constant torques of 0.1 s within the limit; the cross-entropy method: 20
//! rounds of 256 candidates, the best 26 refitting a Gaussian, started from the layer's
//! own torques; the best of the searches counts), and the spreads-only layer the rest
//! of 5 s.
//!
//! Recovered: not fallen (the task's fall: knee or head on the ground, CoM below 0.25 m
//! or over 0.4 m from the foot) and balanced within 0.01 at 5 s; for the Poisson pushes,
//! whose last push can come late, standing at 5 s (the basin's measure) is reported too. A recovery the search
//! finds is an existence proof (a controller could do it); the search failing proves
//! nothing, but bounds what a torque-only recovery that hands back to the layer does.
//!
//! Run: `cargo run --release -p hopper_core --example push_recovery > docs/push_recovery.txt`
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use hopper_core::controller::adapt::{AdaptiveBalance, IdentifyConfig};
use hopper_core::controller::balance::{balance_error, BalanceGains};
use hopper_core::controller::recovery::{cross_entropy, Recovery};
use hopper_core::task::episode::Env;
use hopper_core::task::termination::Termination;
use hopper_core::task::TaskConfig;
use hopper_core::{Model, Real};

const TARGETS: [Real; 3] = [-1.0, -0.3, 0.4];
const PUSHES: [Real; 10] = [-6.0, -5.0, -4.0, -3.0, -2.0, 2.0, 3.0, 4.0, 5.0, 6.0];
/// Start-rate episodes (Balance seeds 1000…) and their rates \[rad/s\].
const START_EPISODES: usize = 200;
const START_RATES: Real = 0.5;
/// The basin study's Poisson pushes: episodes per seed set, first seeds, rate \[1/s\].
const POISSON_EPISODES: usize = 200;
const POISSON_SEEDS: [u64; 2] = [1000, 5000];
const POISSON_RATE: Real = 0.5;
/// A resumed episode runs at least this long after its push \[s\].
const RESUMED_JUDGE: Real = 3.0;
/// The searches' horizons, in segments.
const HORIZONS: [usize; 3] = [8, 16, 30];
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

    fn standing(&self) -> bool {
        self.fell_at.is_none()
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

/// Where an episode starts.
#[derive(Debug, Clone)]
enum Start {
    /// At rest in target `q2d`, pushed by `push` \[N s\].
    Pushed { q2d: Real, push: Real },
    /// The Balance task's episode with seed `1000 + k` (its own target and start).
    Seeded { k: usize },
    /// An episode part-way, as it was (its pushes to come included).
    Resumed(Box<Env>),
}

/// Which controller runs an episode (after a plan, if any).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Law {
    /// Eq (13).
    Paper,
    /// The recovery layer, its pole spreads only.
    Layer,
    /// The recovery layer with its own (online) search (the robust controller's, less the
    /// mass estimate).
    LayerSearch,
}

/// The episode from `start`: torque `plan[k]` over segment k, then `law_kind`. Also
/// returns the law's mean torque per segment.
fn episode(
    m: &Model,
    cfg: &TaskConfig,
    start: &Start,
    plan: Option<&[Real]>,
    law_kind: Law,
) -> (Outcome, Vec<Real>) {
    let mut env = Env::new(*m, 0);
    match start {
        Start::Pushed { q2d, push } => {
            env.reset(cfg, &[*q2d]).expect("a valid target");
            env.sys.apply_push(*push);
        }
        Start::Seeded { k } => {
            env.seed(1000 + *k as u64);
            env.reset(cfg, &[]).expect("a valid episode");
        }
        Start::Resumed(resumed) => env = (**resumed).clone(),
    }
    let first = env.ep.steps;
    let (q1d, q2d) = env.ep.q_target;
    let gains = BalanceGains::new(m, q1d, q2d).expect("balanced target");
    let mut recovery = (law_kind != Law::Paper).then(|| {
        let mut r = Recovery::new(m, gains).expect("balanced target");
        r.search = r.search.filter(|_| law_kind == Law::LayerSearch);
        r
    });
    let per_segment = (SEGMENT / cfg.control_period).round() as usize;
    let left = ((cfg.max_steps() - first) / per_segment).max(1);
    let segments = plan.map_or((*HORIZONS.iter().max().expect("horizons")).min(left), |p| p.len());
    let mut law = vec![0.0; segments];
    for k in 0..cfg.max_steps() - first {
        let s = *env.sys.state();
        let seg = k / per_segment;
        // The layer chooses every period, also under a plan, so that it hands over warm.
        let own = match &mut recovery {
            Some(r) => r.torque(m, &s, cfg.control_period, cfg.torque_limit),
            None => gains.torque(m, &s),
        }
        .clamp(-cfg.torque_limit, cfg.torque_limit);
        if seg < segments {
            law[seg] += own / per_segment as Real;
        }
        let tau = match plan {
            Some(p) if seg < segments => p[seg],
            _ => own,
        };
        let out = env.step(cfg, tau / cfg.torque_limit);
        if let Some(t) = out.termination {
            let fell_at = (t != Termination::Rebalanced).then_some(env.ep.steps as Real * cfg.control_period);
            return (Outcome { fell_at, error: Real::INFINITY }, law);
        }
    }
    let error = balance_error(env.sys.state(), q1d, q2d);
    (Outcome { fell_at: None, error }, law)
}

/// The cross-entropy search over `start_plan.len()` segments; returns the best outcome
/// found (the search stops once one recovers).
fn search(m: &Model, cfg: &TaskConfig, start: &Start, start_plan: &[Real], seed: u64) -> Outcome {
    let mut rng = ChaCha8Rng::seed_from_u64(seed * 64 + start_plan.len() as u64);
    let mut best: Option<Outcome> = None;
    cross_entropy(&mut rng, start_plan, cfg.torque_limit, ROUNDS, CANDIDATES, ELITE, |plan| {
        let out = episode(m, cfg, start, Some(plan), Law::Layer).0;
        if best.is_none_or(|b| out.cost() < b.cost()) {
            best = Some(out);
        }
        (out.cost(), out.recovered(cfg.balanced_tol))
    });
    best.expect("at least one candidate")
}

/// Eq (13), the layer (spreads only), the layer with its online search, and (where the
/// spreads-only layer does not recover) the best offline search, then that layer.
fn study(m: &Model, cfg: &TaskConfig, start: &Start, seed: u64) -> [Outcome; 4] {
    let paper = episode(m, cfg, start, None, Law::Paper).0;
    let online = episode(m, cfg, start, None, Law::LayerSearch).0;
    let (layer, law) = episode(m, cfg, start, None, Law::Layer);
    let found = if layer.recovered(cfg.balanced_tol) {
        layer
    } else {
        let mut best = layer;
        // A resumed episode has less time left than the longest horizon.
        for h in HORIZONS.map(|h| h.min(law.len())) {
            let o = search(m, cfg, start, &law[..h], seed);
            if o.cost() < best.cost() {
                best = o;
            }
            if best.recovered(cfg.balanced_tol) {
                break;
            }
        }
        best
    };
    [paper, layer, online, found]
}

/// A Balance episode under Poisson pushes (seed `seed`) with the robust controller
/// (mass estimate, recovery layer and its online search); if it falls: the episode just
/// after the last push before the fall, that push's time and the fall's \[s\].
fn robust_fall(m: &Model, cfg: &TaskConfig, seed: u64) -> Option<(Box<Env>, Real, Real)> {
    let mut env = Env::new(*m, 0);
    env.seed(seed);
    env.reset(cfg, &[]).expect("a valid episode");
    let (q1d, q2d) = env.ep.q_target;
    let gains = BalanceGains::new(m, q1d, q2d).expect("balanced target");
    let mut estimate = AdaptiveBalance::new(IdentifyConfig::default().prior);
    let mut recovery = Recovery::new(m, gains).expect("balanced target");
    let period = cfg.control_period;
    let mut after_push = None;
    for _ in 0..cfg.max_steps() {
        let s = *env.sys.state();
        let tau = estimate.act_with(m, &s, period, cfg.torque_limit, |l| recovery.torque(m, &s, period, l));
        let next_push = env.ep.next_push;
        let pushed_at = env.ep.steps as Real * period;
        let out = env.step(cfg, tau / cfg.torque_limit);
        if env.ep.next_push != next_push {
            after_push = Some((Box::new(env.clone()), pushed_at));
        }
        match out.termination {
            Some(Termination::Fell) => {
                let fell_at = env.ep.steps as Real * period;
                return after_push.map(|(e, t)| (e, t, fell_at));
            }
            Some(_) => return None,
            None if out.truncated => return None,
            None => {}
        }
    }
    None
}

fn main() {
    let m = Model::default();
    let cfg = TaskConfig { angle_perturbation: 0.0, velocity_perturbation: 0.0, ..TaskConfig::balance() };
    let tol = cfg.balanced_tol;
    let t0 = std::time::Instant::now();
    let cases: Vec<(Real, Real)> = TARGETS.iter().flat_map(|&q| PUSHES.map(|p| (q, p))).collect();
    let pushed: Vec<[Outcome; 4]> = cases
        .par_iter()
        .map(|&(q2d, push)| {
            let seed = ((q2d * 10.0) as i64 * 100 + push as i64) as u64;
            study(&m, &cfg, &Start::Pushed { q2d, push }, seed)
        })
        .collect();
    let rates = TaskConfig { velocity_perturbation: START_RATES, ..TaskConfig::balance() };
    let seeded: Vec<[Outcome; 4]> = (0..START_EPISODES)
        .into_par_iter()
        .map(|k| study(&m, &rates, &Start::Seeded { k }, k as u64))
        .collect();
    println!("# Push recovery: eq (13), the recovery layer, and a search over torque-limited sequences\n");
    println!(
        "µ {}, {} Hz, ±{} N m; recovered = not fallen and within {tol} of balance at 5 s (`ok`); `fell t` = fell at t s; `off e` = standing, error e at 5 s. Search: {HORIZONS:?} torques of {SEGMENT} s, then the spreads-only recovery layer (cross-entropy, {ROUNDS} × {CANDIDATES} candidates each, the best one shown; run only where that layer fails).\n",
        cfg.params.mu,
        1.0 / cfg.control_period,
        cfg.torque_limit
    );
    let show = |o: &Outcome| match o.fell_at {
        Some(t) => format!("fell {t:.2}"),
        None if o.error < tol => "ok".into(),
        None => format!("off {:.3}", o.error),
    };
    println!("## One push at rest in the target configuration\n");
    print!("| q2d [rad] | controller |");
    for p in PUSHES {
        print!(" {p:+} N s |");
    }
    println!("\n|---|---|{}", "---|".repeat(PUSHES.len()));
    let names = [
        "eq (13)",
        "recovery layer, spreads only",
        "recovery layer with its search",
        "offline search, then the layer (spreads only)",
    ];
    for (i, q2d) in TARGETS.iter().enumerate() {
        let row = &pushed[i * PUSHES.len()..(i + 1) * PUSHES.len()];
        for (j, name) in names.iter().enumerate() {
            print!("| {q2d} | {name} |");
            for r in row {
                print!(" {} |", show(&r[j]));
            }
            println!();
        }
    }
    let summary = |rs: &[[Outcome; 4]]| {
        names
            .iter()
            .enumerate()
            .map(|(j, name)| {
                let ok = rs.iter().filter(|r| r[j].recovered(tol)).count();
                let fell = rs.iter().filter(|r| r[j].fell_at.is_some()).count();
                format!("{name}: {ok} of {} recovered, {fell} fell", rs.len())
            })
            .collect::<Vec<_>>()
            .join("; ")
    };
    println!("\n{}.\n", summary(&pushed));
    println!("## The Balance task's episodes with start rates ±{START_RATES} rad/s\n");
    println!(
        "{START_EPISODES} episodes (seeds 1000…, the task's targets and start angles): {}.\n",
        summary(&seeded)
    );
    let kept: Vec<usize> = (0..START_EPISODES).filter(|&k| seeded[k][1].fell_at.is_some()).collect();
    println!(
        "The falls of the spreads-only layer, episode by episode (with its online search / offline search): {}.",
        kept.iter()
            .map(|&k| format!("{k} {} / {}", show(&seeded[k][2]), show(&seeded[k][3])))
            .collect::<Vec<_>>()
            .join(", ")
    );
    poisson(&m);
    println!("\n[{:.0} s]", t0.elapsed().as_secs_f64());
}

/// The basin study's pushes at 0.5/s: where the robust controller falls, what the
/// layer and an offline search do from just after the last push before the fall.
fn poisson(m: &Model) {
    let cfg = TaskConfig { velocity_perturbation: 0.15, push_rate: POISSON_RATE, ..TaskConfig::balance() };
    let tol = cfg.balanced_tol;
    println!("\n## Pushes at {POISSON_RATE}/s (the basin study's, start rates ±0.15 rad/s)\n");
    println!("{POISSON_EPISODES} episodes per seed set with the robust controller (`robust=True`: mass estimate, recovery layer with its online search); for each fall, resumed one control period after the last push before it (the first state the controller saw it in), with the episode's later pushes as they came, and run to 5 s or {RESUMED_JUDGE} s after that push if later (no push after 5 s): the spreads-only layer, and the offline search then that layer (horizons capped at the time left). `ok` = not fallen and within {tol} of balance at the end; `stand` = not fallen but off balance by more.\n");
    println!("| seeds | falls | resumed with the layer: recovered / standing | offline search: recovered / standing | episode: last push → fall [s]; resumed: layer / search |\n|---|---|---|---|---|");
    for seed0 in POISSON_SEEDS {
        let falls: Vec<(usize, Real, Real, [Outcome; 4])> = (0..POISSON_EPISODES)
            .into_par_iter()
            .filter_map(|k| {
                let (mut env, pushed, fell) = robust_fall(m, &cfg, seed0 + k as u64)?;
                // Judged RESUMED_JUDGE after the push, beyond the episode's end if need
                // be, with no push after that end.
                let judged =
                    TaskConfig { episode_length: (pushed + RESUMED_JUDGE).max(cfg.episode_length), ..cfg };
                if env.ep.next_push >= cfg.episode_length {
                    env.ep.next_push = Real::INFINITY;
                }
                let out = study(m, &judged, &Start::Resumed(env), seed0 + k as u64);
                Some((k, pushed, fell, out))
            })
            .collect();
        let show = |o: &Outcome| match o.fell_at {
            Some(t) => format!("fell {t:.2}"),
            None if o.error < tol => "ok".into(),
            None => "stand".into(),
        };
        let count =
            |j: usize, f: fn(&Outcome, Real) -> bool| falls.iter().filter(|r| f(&r.3[j], tol)).count();
        let each = falls
            .iter()
            .map(|(k, p, f, o)| format!("{k}: {p:.2} → {f:.2}; {} / {}", show(&o[1]), show(&o[3])))
            .collect::<Vec<_>>()
            .join(", ");
        println!(
            "| {seed0}… | {} | {} / {} | {} / {} | {each} |",
            falls.len(),
            count(1, |o, t| o.recovered(t)),
            count(1, |o, _| o.standing()),
            count(3, |o, t| o.recovered(t)),
            count(3, |o, _| o.standing()),
        );
    }
}
