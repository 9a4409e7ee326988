//! The paper's controller on the full contact model, run as a policy at the default
//! control rate (1 kHz, zero-order hold) and physics step: docs/model.md §7's numbers.

use std::f64::consts::FRAC_PI_2;
use std::sync::{Arc, OnceLock};

use hopper_core::controller::balance::{balance_error, balanced_q1, rest_state, BalanceGains};
use hopper_core::controller::evaluate::RunConfig;
use hopper_core::controller::planner::{HopPlanner, HopRequest, PlannerConfig};
use hopper_core::controller::policy::{AnalyticPolicy, PolicyConfig, Task, OBS_DIM};
use hopper_core::controller::stance::{self, StanceState};
use hopper_core::math::{Mat4, Real, Vec4};
use hopper_core::measure::fallen;
use hopper_core::state::{self, State};
use hopper_core::{Model, SimConfig, System};

/// One planner shared by the tests, so each hop length is searched once.
fn planner() -> Arc<HopPlanner> {
    static P: OnceLock<Arc<HopPlanner>> = OnceLock::new();
    P.get_or_init(|| Arc::new(HopPlanner::new(Model::default(), PlannerConfig::default()))).clone()
}

/// Closed loop of the stance model under the balance law, linearised numerically.
fn closed_loop_jacobian(m: &Model, g: &BalanceGains) -> Mat4 {
    let f = |eta: &StanceState| {
        let tau = g.torque(m, &stance::full_state(eta, 0.0, 0.0));
        stance::derivative(m, eta, tau)
    };
    let eta0 = StanceState::new(g.q1d, g.q2d, 0.0, 0.0);
    let mut a = Mat4::zeros();
    for c in 0..4 {
        let h = 1e-6;
        let mut e = Vec4::zeros();
        e[c] = h;
        a.set_column(c, &((f(&(eta0 + e)) - f(&(eta0 - e))) / (2.0 * h)));
    }
    a
}

/// Coefficients of det(λI − A) = λ⁴ + c1 λ³ + c2 λ² + c3 λ + c4 (Faddeev–LeVerrier).
fn char_poly(a: &Mat4) -> [Real; 4] {
    let mut m = Mat4::identity();
    let mut c = [0.0; 4];
    for k in 1..=4 {
        let am = a * m;
        c[k - 1] = -am.trace() / k as Real;
        m = am + Mat4::identity() * c[k - 1];
    }
    c
}

#[test]
fn all_four_closed_loop_poles_sit_at_minus_p() {
    let m = Model::default();
    for q2 in [0.0, -FRAC_PI_2, -0.7, 0.9] {
        let g = BalanceGains::for_knee_angle(&m, q2).unwrap();
        let c = char_poly(&closed_loop_jacobian(&m, &g));
        let p = g.p;
        let want = [4.0 * p, 6.0 * p * p, 4.0 * p.powi(3), p.powi(4)];
        for k in 0..4 {
            assert!(
                (c[k] - want[k]).abs() < 1e-5 * want[k],
                "q2 = {q2}: coefficient {k}: {} vs {}",
                c[k],
                want[k]
            );
        }
    }
}

/// Runs a policy on one system; returns the states every control period, the peak
/// torque, the slip distance, and whether it fell.
fn run_policy(policy: &mut AnalyticPolicy, s0: State, secs: Real) -> (Vec<State>, Real, Real, bool) {
    let m = *policy.planner().model();
    let mut sys = System::new(m);
    sys.set_state(&s0, 0).unwrap();
    let cfg = SimConfig::default();
    let sub = (policy.config().control_period / cfg.dt).round() as usize;
    let (mut states, mut peak, mut slip) = (vec![s0], 0.0_f64, 0.0);
    for _ in 0..(secs / policy.config().control_period).round() as usize {
        let s = *sys.state();
        let obs: [Real; OBS_DIM] = s.as_slice()[..OBS_DIM].try_into().unwrap();
        let tau = policy.act_one(0, &obs, sys.contact().in_contact);
        peak = peak.max(tau.abs());
        for _ in 0..sub {
            let x = sys.state()[state::X];
            sys.advance(&cfg, tau, 1);
            if sys.contact().slipping {
                slip += (sys.state()[state::X] - x).abs();
            }
        }
        if fallen(&m, sys.state()) || sys.diverged().is_some() {
            return (states, peak, slip, true);
        }
        states.push(*sys.state());
    }
    (states, peak, slip, false)
}

fn error_to(s: &State, q2: Real) -> Real {
    let m = Model::default();
    balance_error(s, balanced_q1(&m, q2), q2)
}

#[test]
fn balance_crouched_to_upright_and_back() {
    for (from, to, max_secs) in [(-FRAC_PI_2, 0.0, 4.0), (0.0, -FRAC_PI_2, 6.0)] {
        let mut policy = AnalyticPolicy::new(1, planner(), PolicyConfig::default()).unwrap();
        policy.set_task(0, Task::Balance { q2: to }).unwrap();
        let (states, peak, slip, fell) = run_policy(&mut policy, rest_state(&Model::default(), from), 7.0);
        assert!(!fell);
        let reached =
            states.iter().position(|s| error_to(s, to) < 1e-3).expect("never balanced") as Real * 1e-3;
        eprintln!(
            "{from} -> {to}: ‖err‖ < 1e-3 after {reached:.3} s, peak tau {peak:.1}, slip {:.3} mm",
            slip * 1e3
        );
        assert!(reached < max_secs, "took {reached} s");
        assert!(
            states[states.len() - 1000..].iter().all(|s| error_to(s, to) < 1e-3),
            "did not stay balanced"
        );
    }
}

#[test]
fn sine_tracking_holds_inside_the_documented_range() {
    // README "Sine tracking": rho = 0.01 m holds for omega in [0.5, 12] rad/s and
    // 0.02 m for omega in [1, 3]; 0.04 m does not hold at any omega.
    for (rho, omega, holds) in [(0.01, 0.5, true), (0.01, 12.0, true), (0.02, 2.0, true), (0.04, 2.0, false)]
    {
        let mut policy = AnalyticPolicy::new(1, planner(), PolicyConfig::default()).unwrap();
        policy.set_task(0, Task::Sine { q2: 0.0, rho, omega }).unwrap();
        let (states, _, slip, fell) = run_policy(&mut policy, rest_state(&Model::default(), 0.0), 10.0);
        let m = Model::default();
        let rms = (states
            .iter()
            .enumerate()
            .map(|(k, s)| {
                let t = k as Real * 1e-3;
                let r = hopper_core::controller::tracking::sine_point(
                    &m,
                    &BalanceGains::new(&m, FRAC_PI_2, 0.0).unwrap(),
                    rho,
                    omega,
                    t,
                );
                (hopper_core::dynamics::com_offset(&m, s)[0] - r.x).powi(2)
            })
            .sum::<Real>()
            / states.len() as Real)
            .sqrt();
        let ok = !fell && slip < 1e-3 && rms < rho;
        assert_eq!(ok, holds, "rho {rho}, omega {omega}: fell {fell}, slip {slip}, rms {rms}");
    }
}

use hopper_core::controller::evaluate::{run_hop_with, run_launch, HopMetrics, PolicySystem};
use hopper_core::controller::hop::HopPlan;
use hopper_core::controller::launch::{corrected_reference, launch_reference, LaunchSpec};

/// A hop of `request` through the batched policy, measured like the planner measures.
fn policy_hop(request: HopRequest) -> (HopMetrics, HopMetrics) {
    let p = planner();
    let mut policy = AnalyticPolicy::new(1, p.clone(), PolicyConfig::default()).unwrap();
    policy.set_task(0, Task::Hop(request)).unwrap();
    let planned = policy.plan(0).unwrap().clone();
    let m = Model::default();
    let landing = StanceState::new(planned.plan.landing.q1d, planned.plan.landing.q2d, 0.0, 0.0);
    let give_up = planned.plan.launch.duration() + 2.0;
    let measured = run_hop_with(
        &m,
        &rest_state(&m, request.start_q2),
        &p.config().run,
        &landing,
        give_up,
        &mut PolicySystem(&mut policy, 0),
    );
    (measured, planned.predicted)
}

#[test]
fn launch_reaches_the_papers_launch_state() {
    let m = Model::default();
    let up = BalanceGains::new(&m, FRAC_PI_2, 0.0).unwrap();
    let cfg = RunConfig::default();
    let start = rest_state(&m, 0.0);
    let launch = |r: &hopper_core::controller::tracking::Reference| {
        let plan = HopPlan::launch_only(up, r.clone());
        run_launch(&m, &m, &plan, &start, &cfg)
    };
    let spec = LaunchSpec::paper();
    let tol = [0.05, 0.15, 0.5, 1.0];
    let within = |e: &StanceState, t: &[Real; 4]| (0..4).all(|i| e[i].abs() <= t[i]);
    // The gentle time-reversed reference alone.
    let gentle = launch(&launch_reference(&m, &up, &spec).unwrap());
    let e = gentle.end - spec.eta_d;
    assert!(within(&e, &tol), "gentle reference ends at {:?}", gentle.end);
    // Negative normal force asked by the plain reference is gone: the foot barely slides forward.
    assert!(gentle.slip_forward < 1e-3, "forward slip {} m", gentle.slip_forward);
    // With the target corrected by shooting: better than the paper's (0.06, 0.01, 0.04, 0.001).
    let (r, end) = corrected_reference(&m, &up, &spec, 8, |r| launch(r).end).unwrap();
    let e = end - spec.eta_d;
    assert!(within(&e, &[0.01, 0.005, 0.01, 0.001]), "corrected launch ends at {end:?}");
    let again = launch(&r);
    assert_eq!(again.end, end, "the launch is deterministic");
    assert!(!again.fell);
}

#[test]
fn hops_of_half_and_six_tenths_metre() {
    for lh in [0.5, 0.6] {
        let (h, predicted) = policy_hop(HopRequest::upright(lh));
        assert_eq!(h, predicted, "the policy must run exactly the planner's simulation");
        assert!(h.success(), "{lh} m: {h:?}");
        assert!((h.flight_time - 0.28).abs() <= 0.15 * 0.28, "{lh} m: flight {} s", h.flight_time);
        assert!((h.hop_length() - lh).abs() <= 0.03, "{lh} m: hop {} m", h.hop_length());
        eprintln!(
            "LH {lh}: hop {:.4} m, flight {:.3} s, slip launch {:.1} mm, slip landing {:.1} mm, rebalanced {:.2} s after touchdown",
            h.hop_length(),
            h.flight_time,
            h.slip_launch * 1e3,
            h.slip_landing * 1e3,
            h.rebalance_time.unwrap()
        );
    }
}

#[test]
fn planner_covers_three_to_seven_tenths_and_caches() {
    let p = planner();
    for lh in [0.3, 0.4, 0.5, 0.6, 0.7] {
        let planned = p.plan(HopRequest::upright(lh)).unwrap();
        let h = &planned.predicted;
        assert!(h.success(), "{lh} m did not land and rebalance");
        assert!((h.hop_length() - lh).abs() <= 0.03, "{lh} m: hop {} m", h.hop_length());
        let t = std::time::Instant::now();
        let again = p.plan(HopRequest::upright(lh)).unwrap();
        assert!(Arc::ptr_eq(&planned, &again));
        assert!(t.elapsed().as_millis() < 50, "a cached request must be cheap");
    }
}

/// At the Hop task's rate and torque limit, the 0.51 m hop's search used to be won by a
/// launch that bounced (touched down before the flight phase began) and landed 8 cm short.
#[test]
fn planner_does_not_choose_a_bounce() {
    let run = RunConfig::for_task(&hopper_core::task::TaskConfig::hop());
    let p = HopPlanner::new(Model::default(), PlannerConfig { run, ..PlannerConfig::default() });
    let h = p.plan(HopRequest::upright(0.51)).unwrap().predicted;
    assert!(h.success() && h.flight_phase_time > 0.0, "{h:?}");
    assert!((h.hop_length() - 0.51).abs() <= 0.03, "hop {} m", h.hop_length());
}

#[test]
fn lands_and_rebalances_in_a_different_configuration() {
    let req = HopRequest { length: 0.5, start_q2: 0.0, landing_q2: -0.8 };
    let (h, _) = policy_hop(req);
    assert!(h.success(), "{h:?}");
    assert!((h.hop_length() - 0.5).abs() <= 0.03);
}

#[test]
fn policy_rejects_bad_configuration_and_input() {
    let p = planner();
    let bad = PolicyConfig { control_period: 2e-3, ..PolicyConfig::default() };
    let e = AnalyticPolicy::new(1, p.clone(), bad).err().unwrap().to_string();
    assert!(e.contains("control period"), "{e}");
    for cfg in [
        PolicyConfig { control_period: 0.0, ..PolicyConfig::default() },
        PolicyConfig { torque_limit: Real::NAN, ..PolicyConfig::default() },
    ] {
        assert!(cfg.validate().is_err());
    }
    let mut policy = AnalyticPolicy::new(2, p, PolicyConfig::default()).unwrap();
    assert!(policy.set_task(0, Task::Balance { q2: 3.5 }).is_err(), "eq (16) violated");
    assert!(policy.set_task(5, Task::Balance { q2: 0.0 }).is_err());
    assert!(policy.set_task(0, Task::Sine { q2: 0.0, rho: 0.01, omega: 0.0 }).is_err());
    let mut out = [0.0; 2];
    assert!(policy.act(&[0.0; 15], &[true, true], &mut out).is_err());
}

/// The Hop task's 0.5 m hop on a robot 20 % heavier than the controller's model (µ as
/// planned): the paper's controller falls, the robust one (friction-robust plan, mass
/// identified before the launch) lands within 3 cm. Figures for the whole grid:
/// `examples/robust_study.rs`, docs/robust_study.txt.
#[test]
fn robust_hop_lands_on_a_heavier_robot() {
    use hopper_core::controller::adapt::IdentifyConfig;
    use hopper_core::measure::HOP_TOLERANCE;
    let task = hopper_core::task::TaskConfig::hop();
    let run = RunConfig::for_task(&task);
    let nominal = Model::default();
    let truth = Model::new(hopper_core::Params::default().with_mass_factor(1.2)).unwrap();
    let hop = |robust: bool| {
        let config = if robust {
            PlannerConfig::robust(run)
        } else {
            PlannerConfig { run, ..PlannerConfig::default() }
        };
        let identify = robust.then(IdentifyConfig::robust);
        let pc =
            PolicyConfig { control_period: run.control_period, torque_limit: run.torque_limit, identify };
        let mut policy = AnalyticPolicy::new(1, HopPlanner::shared(nominal, config), pc).unwrap();
        policy.set_task(0, Task::Hop(HopRequest::upright(0.5))).unwrap();
        let give_up = policy.plan(0).unwrap().plan.launch.duration() + 3.3;
        let landing = StanceState::new(FRAC_PI_2, 0.0, 0.0, 0.0);
        run_hop_with(
            &truth,
            &rest_state(&truth, 0.0),
            &run,
            &landing,
            give_up,
            &mut PolicySystem(&mut policy, 0),
        )
    };
    let paper = hop(false);
    assert!(paper.fell, "the paper's controller was expected to fall here: {paper:?}");
    let robust = hop(true);
    assert!(robust.success(), "{robust:?}");
    assert!((robust.hop_length() - 0.5).abs() <= HOP_TOLERANCE, "hop {}", robust.hop_length());
}

/// The robust hop on low friction: at µ = 0.2 with masses ×1.2 the 0.3 m hop planned
/// on the controller's model (robust over µ 0.3 and 0.8) falls after landing; with the
/// friction probe the controller finds the lowest bracket before the launch, re-plans
/// for it and lands within 3 cm. At µ as planned the probe keeps the controller's plan.
#[test]
fn friction_probe_lands_the_short_hop_on_low_friction() {
    use hopper_core::controller::adapt::IdentifyConfig;
    use hopper_core::measure::HOP_TOLERANCE;
    let run = RunConfig::for_task(&hopper_core::task::TaskConfig::hop());
    let nominal = Model::default();
    let planner = HopPlanner::shared(nominal, PlannerConfig::robust(run));
    let hop = |identify: IdentifyConfig, mu: Real| {
        let truth =
            Model::new(hopper_core::Params { mu, ..hopper_core::Params::default() }.with_mass_factor(1.2))
                .unwrap();
        let pc = PolicyConfig {
            control_period: run.control_period,
            torque_limit: run.torque_limit,
            identify: Some(identify),
        };
        let mut policy = AnalyticPolicy::new(1, planner.clone(), pc).unwrap();
        policy.set_task(0, Task::Hop(HopRequest::upright(0.3))).unwrap();
        let own = policy.plan(0).unwrap().clone();
        let landing = StanceState::new(FRAC_PI_2, 0.0, 0.0, 0.0);
        let h = run_hop_with(
            &truth,
            &rest_state(&truth, 0.0),
            &run,
            &landing,
            own.plan.launch.duration() + 6.0,
            &mut PolicySystem(&mut policy, 0),
        );
        let replanned = !Arc::ptr_eq(&own, policy.plan(0).unwrap());
        (h, replanned)
    };
    let (without, replanned) = hop(IdentifyConfig::default(), 0.2);
    assert!(without.fell && !replanned, "without the probe: {without:?}");
    let (with, replanned) = hop(IdentifyConfig::robust(), 0.2);
    assert!(replanned, "the probe did not re-plan at µ = 0.2");
    assert!(with.success() && (with.hop_length() - 0.3).abs() <= HOP_TOLERANCE, "with the probe: {with:?}");
    let (nominal_hop, replanned) = hop(IdentifyConfig::robust(), 0.4);
    assert!(!replanned, "the probe re-planned at µ = 0.4");
    assert!(
        nominal_hop.success() && (nominal_hop.hop_length() - 0.3).abs() <= HOP_TOLERANCE,
        "{nominal_hop:?}"
    );
}

/// Three hops back to back at the Hop task's control rate and torque limit: each
/// lands and rebalances before the next launches, and each settles within 3 cm of
/// its length (so the total is within 3 cm per hop of the sum).
#[test]
fn hop_sequence_lands_each_hop() {
    use hopper_core::controller::hop::Phase;
    use hopper_core::measure::HOP_TOLERANCE;
    let task = hopper_core::task::TaskConfig::hop();
    let run = RunConfig::for_task(&task);
    let m = Model::default();
    let pc =
        PolicyConfig { control_period: run.control_period, torque_limit: run.torque_limit, identify: None };
    let planner = HopPlanner::shared(m, PlannerConfig { run, ..PlannerConfig::default() });
    let mut policy = AnalyticPolicy::new(1, planner, pc).unwrap();
    let lengths = [0.5, 0.3, 0.7];
    assert!(policy.set_hops(0, &[], 0.0, 0.0).is_err());
    policy.set_hops(0, &lengths, 0.0, 0.0).unwrap();
    assert_eq!(policy.hops_queued(0), 2);
    let mut sys = System::new(m);
    sys.set_state(&rest_state(&m, 0.0), 0).unwrap();
    let substeps = (run.control_period / run.sim.dt).round() as usize;
    let mut starts = vec![0.0];
    let mut queued = 2;
    let q1d = balanced_q1(&m, 0.0);
    for _ in 0..(40.0 / run.control_period) as usize {
        let s = *sys.state();
        let tau = policy.act_state(0, &s, sys.contact().in_contact);
        if policy.hops_queued(0) < queued {
            queued = policy.hops_queued(0);
            starts.push(s[state::X]);
        }
        sys.advance(&run.sim, tau, substeps);
        assert!(!fallen(&m, sys.state()) && sys.diverged().is_none(), "fell after {} hops", starts.len());
        if queued == 0
            && policy.phase(0) == Phase::Landing
            && sys.contact().in_contact
            && balance_error(sys.state(), q1d, 0.0) < task.balanced_tol
        {
            starts.push(sys.state()[state::X]);
            break;
        }
    }
    assert_eq!(starts.len(), 4, "the sequence did not finish: {starts:?}");
    for (k, l) in lengths.iter().enumerate() {
        let hop = starts[k + 1] - starts[k];
        assert!((hop - l).abs() <= HOP_TOLERANCE, "hop {k}: {hop:.4} m for {l} m ({starts:?})");
    }
}

/// Balance-task episodes on a robot 20 % heavier than the model: the paper's law
/// settles off its target (the gravity torque it feeds forward is the model's), the
/// mass-adaptive one recovers as on the nominal robot.
#[test]
fn adaptive_balance_recovers_on_a_heavier_robot() {
    use hopper_core::controller::adapt::IdentifyConfig;
    use hopper_core::task::episode::Env;
    let cfg =
        hopper_core::task::TaskConfig { mass_factor: (1.2, 1.2), ..hopper_core::task::TaskConfig::balance() };
    let m = Model::default();
    let recovered = |identify: Option<IdentifyConfig>| {
        let run = RunConfig {
            control_period: cfg.control_period,
            torque_limit: cfg.torque_limit,
            ..RunConfig::default()
        };
        let planner = HopPlanner::shared(m, PlannerConfig { run, ..PlannerConfig::default() });
        let pc =
            PolicyConfig { control_period: cfg.control_period, torque_limit: cfg.torque_limit, identify };
        let mut policy = AnalyticPolicy::new(1, planner, pc).unwrap();
        let mut n = 0;
        for k in 0..40 {
            let mut env = Env::new(m, k);
            env.seed(1000 + k as u64);
            env.reset(&cfg, &[]).unwrap();
            policy.set_task(0, Task::Balance { q2: env.ep.q_target.1 }).unwrap();
            for _ in 0..cfg.max_steps() {
                let s = *env.sys.state();
                let tau = policy.act_state(0, &s, env.sys.contact().in_contact);
                let out = env.step(&cfg, tau / cfg.torque_limit);
                if out.termination.is_some() || out.truncated {
                    break;
                }
            }
            n += env.ep.recovered_at.is_some() as usize;
        }
        n
    };
    let paper = recovered(None);
    let adaptive = recovered(Some(IdentifyConfig::default()));
    assert!(paper <= 8, "the paper's law recovered {paper}/40");
    assert!(adaptive >= 36, "the adaptive law recovered {adaptive}/40");
}
