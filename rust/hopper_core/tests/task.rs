//! The task layer on its own: reward terms sum to the reward, and every documented
//! termination fires, with its reward and metrics.

use std::sync::Arc;

use hopper_core::controller::balance::{balanced_q1, BalanceGains};
use hopper_core::controller::evaluate::RunConfig;
use hopper_core::controller::planner::{HopPlanner, HopRequest, PlannerConfig};
use hopper_core::controller::policy::{AnalyticPolicy, PolicyConfig, Task};
use hopper_core::state::{self, State};
use hopper_core::task::{metrics, reward, Autoreset, EnvBatch, OwnedStepBuffers, TaskConfig, N_TERMS};
use hopper_core::{Model, Real};

/// Owned step buffers for one env, stepped with next-step autoreset.
struct Bufs(OwnedStepBuffers);

impl std::ops::Deref for Bufs {
    type Target = OwnedStepBuffers;
    fn deref(&self) -> &OwnedStepBuffers {
        &self.0
    }
}

impl Bufs {
    fn new(b: &EnvBatch) -> Bufs {
        Bufs(OwnedStepBuffers::new(1, b.config().obs_dim()).unwrap())
    }

    fn reset(&mut self, b: &mut EnvBatch, seed: u64, target: Option<Real>, start: Option<&State>) {
        b.reset(0, Some(seed), target, start, &mut self.0.obs).unwrap();
    }

    fn step(&mut self, b: &mut EnvBatch, actions: &[Real]) {
        b.step(actions, Autoreset::NextStep, &mut self.0.view()).unwrap();
    }

    fn metric(&self, name: &str) -> f64 {
        self.metrics[metrics::NAMES.iter().position(|m| *m == name).unwrap()]
    }

    fn term(&self, name: &str) -> f64 {
        self.terms[reward::NAMES.iter().position(|m| *m == name).unwrap()]
    }
}

/// Runs env 0 of `b` from `start` with action `policy(state)` until its episode ends;
/// returns the buffers of the last step and the summed reward and terms.
fn run(
    b: &mut EnvBatch,
    start: Option<&State>,
    policy: impl Fn(&State) -> Real,
) -> (Bufs, Real, [Real; N_TERMS]) {
    let mut bufs = Bufs::new(b);
    bufs.reset(b, 7, None, start);
    let (mut ret, mut terms) = (0.0, [0.0; N_TERMS]);
    loop {
        let a = policy(b.state(0));
        bufs.step(b, &[a]);
        let sum: Real = bufs.terms.iter().sum();
        assert!(
            (sum - bufs.reward[0]).abs() <= 1e-12 * (1.0 + sum.abs()),
            "terms {:?} vs {}",
            bufs.terms,
            bufs.reward[0]
        );
        ret += bufs.reward[0];
        for (t, v) in terms.iter_mut().zip(&bufs.terms) {
            *t += v;
        }
        if bufs.ended[0] {
            return (bufs, ret, terms);
        }
    }
}

#[test]
fn balance_recovery_pays_the_bonus_once_and_truncates() {
    let cfg = TaskConfig { episode_length: 3.0, ..TaskConfig::balance() };
    let mut b = EnvBatch::new(1, cfg, 1).unwrap();
    let m = Model::default();
    // The balance law (eq 13) for the episode's target, read from the observation.
    let mut bufs = Bufs::new(&b);
    bufs.reset(&mut b, 7, None, None);
    let q2d = b.target(0);
    let gains = BalanceGains::for_knee_angle(&m, q2d).unwrap();
    let limit = cfg.torque_limit;
    let (last, ret, terms) = run(&mut b, None, |s| gains.torque(&m, s) / limit);
    assert!(last.truncated[0] && !last.terminated[0]);
    assert_eq!(last.metric("recovered"), 1.0);
    assert_eq!(last.metric("success"), 1.0);
    assert_eq!(last.metric("fell"), 0.0);
    assert_eq!(last.metric("episode_length"), cfg.max_steps() as f64);
    assert!((last.metric("episode_return") - ret).abs() < 1e-9);
    // The success bonus once, no fall penalty; alive every step.
    assert_eq!(terms[3], cfg.success_bonus);
    assert_eq!(terms[0], cfg.w_alive * cfg.max_steps() as f64);
    assert!(last.metric("time_to_recovery") > 0.0);
    assert!(last.metric("hop_length").is_nan());
}

#[test]
fn balance_terminates_on_a_fall_with_the_penalty() {
    let cfg = TaskConfig::balance();
    let mut b = EnvBatch::new(1, cfg, 1).unwrap();
    // Full torque one way folds the hopper over.
    let (last, _, terms) = run(&mut b, None, |_| 1.0);
    assert!(last.terminated[0] && !last.truncated[0] && !last.diverged[0]);
    assert_eq!(last.metric("fell"), 1.0);
    assert_eq!(last.metric("success"), 0.0);
    assert_eq!(last.term("reward_terminal"), -cfg.fall_penalty);
    assert_eq!(last.term("reward_alive"), 0.0, "no survival bonus on the falling step");
    assert_eq!(terms[3], -cfg.fall_penalty);
}

#[test]
fn balance_terminates_when_the_com_leaves_the_recoverable_region() {
    // Leaning far over (X well beyond 0.4 m) but with knee and head above ground.
    let cfg = TaskConfig::balance();
    let mut b = EnvBatch::new(1, cfg, 1).unwrap();
    let m = Model::default();
    let z = m.resting_penetration();
    let start = state::at_rest(0.0, -z, 0.45, 0.6);
    let (last, _, _) = run(&mut b, Some(&start), |_| 0.0);
    assert_eq!(last.metric("episode_length"), 1.0);
    assert_eq!(last.metric("fell"), 1.0);
}

#[test]
fn diverged_simulation_terminates_and_is_flagged() {
    let cfg = TaskConfig::balance();
    let mut b = EnvBatch::new(1, cfg, 1).unwrap();
    // Deep in the ground: past the divergence bound at the first physics step.
    let mut start = state::at_rest(0.0, -0.2, balanced_q1(&Model::default(), 0.0), 0.0);
    start[state::VY] = -5.0;
    let (last, _, _) = run(&mut b, Some(&start), |_| 0.0);
    assert!(last.terminated[0] && last.diverged[0]);
    assert_eq!(last.metric("diverged"), 1.0);
    assert_eq!(last.term("reward_terminal"), -cfg.fall_penalty);
}

#[test]
fn hop_standing_still_truncates_with_the_distance_penalty_and_no_bonus() {
    let cfg = TaskConfig { episode_length: 1.0, ..TaskConfig::hop() };
    let mut b = EnvBatch::new(1, cfg, 1).unwrap();
    let m = Model::default();
    let up = BalanceGains::for_knee_angle(&m, 0.0).unwrap();
    let (last, _, terms) = run(&mut b, None, |s| up.torque(&m, s) / cfg.torque_limit);
    assert!(last.truncated[0]);
    assert_eq!(last.metric("success"), 0.0);
    assert!(last.metric("flight_time").is_nan(), "no flight");
    assert_eq!(terms[0], 0.0, "Hop has no survival bonus");
    let lh = b.target(0);
    // −w_error |x − LH| per step, the foot staying where it started.
    assert!((terms[1] + cfg.w_error * lh * cfg.max_steps() as f64).abs() < 1e-3, "{terms:?}");
    assert!(last.metric("recovered").is_nan());
}

#[test]
fn hop_terminates_on_a_fall() {
    let cfg = TaskConfig::hop();
    let mut b = EnvBatch::new(1, cfg, 1).unwrap();
    let (last, _, _) = run(&mut b, None, |_| -1.0);
    assert!(last.terminated[0]);
    assert_eq!(last.metric("fell"), 1.0);
    assert_eq!(last.term("reward_terminal"), -cfg.fall_penalty);
}

#[test]
fn hop_success_after_a_flight_ends_the_episode_with_the_scaled_bonus() {
    // The analytic controller, planned at the task's control rate and torque limit,
    // hops 0.5 m, lands and rebalances: the episode terminates with the bonus scaled
    // by the hop error.
    let cfg = TaskConfig::hop();
    let mut policy = analytic(&cfg);
    policy.set_task(0, Task::Hop(HopRequest::upright(0.5))).unwrap();
    let mut b = EnvBatch::new(1, cfg, 1).unwrap();
    let mut bufs = Bufs::new(&b);
    bufs.reset(&mut b, 3, Some(0.5), None);
    loop {
        let contact = b.contact_force(0).1 > 0.0;
        let a = policy.act_state(0, b.state(0), contact) / cfg.torque_limit;
        bufs.step(&mut b, &[a]);
        if bufs.ended[0] {
            break;
        }
    }
    assert!(bufs.terminated[0], "{:?}", bufs.metrics);
    assert_eq!(bufs.metric("success"), 1.0);
    let flight = bufs.metric("flight_time");
    assert!((0.2..0.4).contains(&flight), "flight {flight}");
    assert!(bufs.metric("time_to_rebalance") > 0.0);
    let err = bufs.metric("hop_error");
    assert!(err < 0.03, "hop error {err}");
    let expected = cfg.success_bonus * (1.0 - (err / 0.1).min(1.0));
    assert!((bufs.term("reward_terminal") - expected).abs() < 1e-9);
    assert_eq!(bufs.term("reward_alive"), 0.0);
}

/// A policy planned at `cfg`'s control rate and torque limit, on the nominal model.
fn analytic(cfg: &TaskConfig) -> AnalyticPolicy {
    let run = RunConfig {
        control_period: cfg.control_period,
        torque_limit: cfg.torque_limit,
        ..RunConfig::default()
    };
    let planner =
        Arc::new(HopPlanner::new(Model::default(), PlannerConfig { run, ..PlannerConfig::default() }));
    let pc =
        PolicyConfig { control_period: cfg.control_period, torque_limit: cfg.torque_limit, identify: None };
    AnalyticPolicy::new(1, planner, pc).unwrap()
}

#[test]
fn hop_sequence_starts_each_hop_where_the_last_one_rebalanced() {
    // The controller's own sequence (`set_hops`) through the HopSequence task: each
    // rebalanced hop pays its bonus without ending the episode, and the observation's
    // x, target, time and next target switch to the next hop at that step.
    use hopper_core::task::observation::{NEXT_TARGET, TARGET, TIME, X};
    let cfg = TaskConfig::hop_sequence();
    let lengths = [0.4, 0.6];
    let mut policy = analytic(&cfg);
    policy.set_hops(0, &lengths, 0.0, 0.0).unwrap();
    let mut b = EnvBatch::new(1, cfg, 1).unwrap();
    let mut bufs = Bufs::new(&b);
    b.reset_with(0, Some(3), &lengths, None, &mut bufs.0.obs).unwrap();
    assert_eq!((bufs.obs[TARGET], bufs.obs[NEXT_TARGET], bufs.obs[TIME]), (0.4, 0.6, 0.0));
    let mut switched_at = None;
    for k in 1..=cfg.max_steps() {
        let contact = b.contact_force(0).1 > 0.0;
        let a = policy.act_state(0, b.state(0), contact) / cfg.torque_limit;
        bufs.step(&mut b, &[a]);
        if bufs.ended[0] {
            break;
        }
        if switched_at.is_none() && bufs.obs[TARGET] == 0.6 {
            switched_at = Some(k);
            let first = b.hops(0).1[0];
            assert!((first - 0.4).abs() < 0.03, "first hop {first}");
            let bonus = cfg.success_bonus * (1.0 - ((first - 0.4).abs() / 0.1).min(1.0));
            assert!((bufs.term("reward_terminal") - bonus).abs() < 1e-9);
            assert_eq!((bufs.obs[X], bufs.obs[TIME], bufs.obs[NEXT_TARGET]), (0.0, 0.0, 0.0));
            assert!(!bufs.terminated[0]);
        } else if let Some(k0) = switched_at {
            let t = (k - k0) as Real * cfg.control_period;
            assert!((bufs.obs[TIME] as Real - t).abs() < 1e-5, "time {} at step {k}", bufs.obs[TIME]);
        }
    }
    assert!(switched_at.is_some() && bufs.terminated[0], "{:?}", bufs.metrics);
    let (requested, landed) = b.hops(0);
    assert_eq!(requested, lengths);
    assert_eq!(landed.len(), 2);
    assert_eq!(bufs.metric("success"), 1.0);
    assert_eq!(bufs.metric("hops_done"), 2.0);
    // The whole distance is the hops' sum; the error is the worst hop's.
    assert!((bufs.metric("hop_length") - (landed[0] + landed[1])).abs() < 1e-12);
    let worst = (landed[0] - 0.4).abs().max((landed[1] - 0.6).abs());
    assert_eq!(bufs.metric("hop_error"), worst);
    assert!(worst < 0.03, "{landed:?}");
}

#[test]
fn hop_sequence_options_and_targets_are_checked() {
    use hopper_core::task::{OptionValue, MAX_HOPS};
    let mut c = TaskConfig::hop_sequence();
    c.set("hops", OptionValue::Number(2.5)).unwrap();
    assert!(c.validate().is_err(), "a fraction of a hop");
    let mut h = TaskConfig::hop();
    h.set("hops", OptionValue::Number(2.0)).unwrap();
    assert!(h.validate().is_err(), "Hop hops once");
    let mut b = EnvBatch::new(1, TaskConfig::hop_sequence(), 1).unwrap();
    let mut obs = vec![0.0f32; b.config().obs_dim()];
    assert!(b.reset_with(0, Some(1), &[0.5; MAX_HOPS + 1], None, &mut obs).is_err());
    assert!(b.reset_with(0, Some(1), &[0.5, -0.1], None, &mut obs).is_err());
    let mut hop = EnvBatch::new(1, TaskConfig::hop(), 1).unwrap();
    let mut obs = vec![0.0f32; hop.config().obs_dim()];
    assert!(hop.reset_with(0, Some(1), &[0.5, 0.5], None, &mut obs).is_err(), "Hop has one target");
    // Without targets, `hops` lengths are drawn from `hop_range`.
    let mut b = EnvBatch::new(1, TaskConfig { hops: 5.0, ..TaskConfig::hop_sequence() }, 1).unwrap();
    let mut obs = vec![0.0f32; b.config().obs_dim()];
    b.reset_with(0, Some(1), &[], None, &mut obs).unwrap();
    let (requested, landed) = b.hops(0);
    assert!(requested.len() == 5 && landed.is_empty());
    assert!(requested.iter().all(|l| (0.3..0.7).contains(l)), "{requested:?}");
}

#[test]
fn versions_set_the_observation_size_and_reset_checks_it() {
    use hopper_core::task::{observation, TaskKind};
    assert!(TaskConfig::for_version(TaskKind::Hop, 2).is_err());
    assert_eq!(TaskConfig::for_version(TaskKind::Hop, 1).unwrap().obs_dim(), observation::DIM_HOP_V1);
    assert!(TaskConfig::for_version(TaskKind::HopSequence, 1).is_err());
    assert_eq!(TaskConfig::for_version(TaskKind::HopSequence, 0).unwrap().obs_dim(), observation::DIM);
    let cfg = TaskConfig::for_version(TaskKind::Balance, 1).unwrap();
    assert_eq!(cfg.obs_dim(), observation::DIM_V1);
    let mut b = EnvBatch::new(1, cfg, 1).unwrap();
    let mut short = vec![0.0f32; observation::DIM_V0];
    assert!(b.reset(0, Some(1), None, None, &mut short).is_err(), "a v0-sized row for a v1 batch");
    let mut bufs = Bufs::new(&b);
    bufs.reset(&mut b, 1, None, None);
    // The goal-relative components of the start state: q1 − q1d, q2 − q2d, q1d.
    let s = *b.state(0);
    let q2d = b.target(0);
    let q1d = balanced_q1(&Model::default(), q2d);
    assert_eq!(bufs.obs[observation::Q1_TARGET], q1d as f32);
    assert_eq!(bufs.obs[observation::Q1_ERROR], (s[state::Q1] - q1d) as f32);
    assert_eq!(bufs.obs[observation::Q2_ERROR], (s[state::Q2] - q2d) as f32);
}

/// Every output of `steps` steps of `n` envs with lanes at most `width` wide, as bits.
fn task_bits(cfg: TaskConfig, mode: Autoreset, width: usize, threads: usize) -> Vec<u64> {
    hopper_core::lanes::limit_width(width);
    // 205 envs × 80 substeps: enough work per call for the threads to split it.
    let n = 205;
    let cfg = TaskConfig { control_period: 0.02, ..cfg };
    let mut b = EnvBatch::new(n, cfg, threads).unwrap();
    let d = b.config().obs_dim();
    let mut bufs = OwnedStepBuffers::new(n, d).unwrap();
    for i in 0..n {
        b.reset(i, Some(100 + i as u64), None, None, &mut bufs.obs[i * d..(i + 1) * d]).unwrap();
    }
    let mut bits = Vec::new();
    for k in 0..150 {
        let a: Vec<Real> = (0..n).map(|i| (0.37 * (k * n + i) as Real).sin() * 0.4).collect();
        b.step(&a, mode, &mut bufs.view()).unwrap();
        bits.extend(bufs.obs.iter().map(|x| x.to_bits() as u64));
        bits.extend(bufs.reward.iter().chain(bufs.metrics.iter()).map(|x| x.to_bits()));
        bits.extend(bufs.ended.iter().chain(bufs.diverged.iter()).map(|&x| x as u64));
    }
    hopper_core::lanes::limit_width(hopper_core::lanes::MAX_LANES);
    bits
}

#[test]
fn every_lane_width_gives_the_same_episodes() {
    let balance = TaskConfig {
        mu_range: (0.2, 0.8),
        mass_factor: (0.8, 1.2),
        noise_pos: 0.002,
        push_rate: 1.0,
        episode_length: 1.0,
        ..TaskConfig::balance()
    };
    let hop = TaskConfig { mu_range: (0.3, 0.8), episode_length: 2.0, ..TaskConfig::hop() };
    for (cfg, mode) in [(balance, Autoreset::NextStep), (hop, Autoreset::SameStep)] {
        let one = task_bits(cfg, mode, 1, 1);
        for (width, threads) in [(4, 1), (8, 1), (8, 2)] {
            assert!(
                one == task_bits(cfg, mode, width, threads),
                "{:?} differs at {width} lanes, {threads} threads",
                cfg.kind
            );
        }
    }
}

#[test]
fn an_env_snapshot_continues_in_another_batch_as_the_original() {
    // Noise, pushes and randomised models: the random stream travels with the env.
    let cfg = TaskConfig {
        noise_pos: 0.002,
        noise_vel: 0.02,
        push_rate: 2.0,
        mu_range: (0.2, 0.8),
        mass_factor: (0.8, 1.2),
        ..TaskConfig::balance()
    };
    let mut a = EnvBatch::new(2, cfg, 1).unwrap();
    let d = a.config().obs_dim();
    let mut ba = OwnedStepBuffers::new(2, d).unwrap();
    for i in 0..2 {
        a.reset(i, Some(40 + i as u64), None, None, &mut ba.obs[i * d..(i + 1) * d]).unwrap();
    }
    let actions =
        |k: usize| -> Vec<Real> { (0..2).map(|i| (0.3 * (k + 7 * i) as Real).sin() * 0.3).collect() };
    for k in 0..60 {
        a.step(&actions(k), Autoreset::NextStep, &mut ba.view()).unwrap();
    }
    let snap = a.env_snapshot(1, &ba.obs[d..2 * d]).unwrap();

    // Into env 0 of a batch of three: its observation is the snapshot's, and it then
    // steps bit for bit as env 1 of the first batch does.
    let mut b = EnvBatch::new(3, cfg, 1).unwrap();
    let mut bb = OwnedStepBuffers::new(3, d).unwrap();
    for i in 0..3 {
        b.reset(i, Some(i as u64), None, None, &mut bb.obs[i * d..(i + 1) * d]).unwrap();
    }
    b.restore_env(0, &snap, &mut bb.obs[..d]).unwrap();
    assert_eq!(bb.obs[..d], ba.obs[d..2 * d]);
    for k in 60..400 {
        let act = actions(k);
        a.step(&act, Autoreset::NextStep, &mut ba.view()).unwrap();
        b.step(&[act[1], 0.0, 0.0], Autoreset::NextStep, &mut bb.view()).unwrap();
        assert_eq!(bb.obs[..d], ba.obs[d..2 * d], "step {k}");
        assert_eq!(bb.reward[0].to_bits(), ba.reward[1].to_bits());
        assert_eq!(bb.ended[0], ba.ended[1]);
    }

    // Refused, with the env unchanged: another configuration, bytes of another kind, an
    // index out of range, an observation of the wrong size.
    let before = *b.state(1);
    let other = EnvBatch::new(1, TaskConfig { noise_pos: 0.0, ..cfg }, 1).unwrap();
    let foreign = other.env_snapshot(0, &vec![0.0; d]).unwrap();
    let mut obs = vec![0.0; d];
    assert!(b.restore_env(1, &foreign, &mut obs).is_err());
    assert!(b.restore_env(1, &a.snapshot().unwrap(), &mut obs).is_err());
    assert!(b.restore_env(3, &snap, &mut obs).is_err());
    assert!(b.restore_env(1, &snap, &mut obs[..d - 1]).is_err());
    assert!(a.env_snapshot(2, &obs).is_err());
    assert_eq!(*b.state(1), before);
    assert!(obs.iter().all(|&v| v == 0.0));
}
