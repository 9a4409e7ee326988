//! The analytic hop on the nominal robot over the whole range of hop lengths the Hop
//! task requests (0.30–0.70 m every cm) and at each control rate the comparison sweeps:
//! for the paper's and the robust planner, whether the planned hop lands, rebalances
//! and settles within 3 cm, and the planner's own prediction of it.
//!
//! Run: `cargo run --release -p hopper_core --example nominal_hops > docs/nominal_hops.txt`
//! (about 9 min on 2 cores). `RATES=100,50` and `LENGTHS=0.3,0.7` keep only those;
//! `VERBOSE=1` lists the hops that succeeded too.
use std::time::Instant;

use hopper_core::controller::adapt::IdentifyConfig;
use hopper_core::controller::balance::{balanced_q1, rest_state};
use hopper_core::controller::evaluate::{run_hop_with, PolicySystem, RunConfig};
use hopper_core::controller::planner::{HopPlanner, HopRequest, PlannerConfig};
use hopper_core::controller::policy::{AnalyticPolicy, PolicyConfig, Task};
use hopper_core::controller::stance::StanceState;
use hopper_core::measure::HOP_TOLERANCE;
use hopper_core::task::TaskConfig;
use hopper_core::{Model, Real};

fn main() {
    let model = Model::default();
    let base = RunConfig::for_task(&TaskConfig::hop());
    let fine: Vec<Real> = (30..=70).map(|c| c as Real / 100.0).collect();
    let coarse: Vec<Real> = vec![0.3, 0.4, 0.5, 0.6, 0.7];
    let rates: [(Real, &Vec<Real>); 4] =
        [(250.0, &fine), (125.0, &coarse), (100.0, &coarse), (50.0, &coarse)];
    println!("# Analytic hop on the nominal robot: every cm of 0.30-0.70 m at the Hop task's rate, 5 lengths at the comparison's lower rates");
    println!("Torque limit {} N m; success: rebalanced and |hop error| <= {} m. Failures listed with the run's flight clock, the plan's TH and the planner's predicted hop.\n", base.torque_limit, HOP_TOLERANCE);
    let only: Option<Vec<Real>> =
        std::env::var("RATES").ok().map(|v| v.split(',').filter_map(|r| r.parse().ok()).collect());
    for (rate, lengths) in rates.into_iter().filter(|(r, _)| only.as_ref().is_none_or(|o| o.contains(r))) {
        let run = RunConfig { control_period: 1.0 / rate, ..base };
        for (name, config, identify) in [
            ("paper", PlannerConfig { run, ..PlannerConfig::default() }, None),
            ("robust", PlannerConfig::robust(run), Some(IdentifyConfig::robust())),
        ] {
            let planner = HopPlanner::shared(model, config);
            let pc =
                PolicyConfig { control_period: run.control_period, torque_limit: run.torque_limit, identify };
            let mut policy = AnalyticPolicy::new(1, planner, pc).expect("policy");
            let t0 = Instant::now();
            let mut ok_n = 0;
            let mut fails = Vec::new();
            let pick: Option<Vec<Real>> =
                std::env::var("LENGTHS").ok().map(|v| v.split(',').filter_map(|r| r.parse().ok()).collect());
            let lengths: Vec<Real> =
                lengths.iter().copied().filter(|l| pick.as_ref().is_none_or(|p| p.contains(l))).collect();
            for &lh in &lengths {
                let req = HopRequest::upright(lh);
                let line = match policy.set_task(0, Task::Hop(req)) {
                    Ok(()) => {
                        let p = policy.plan(0).expect("a planned hop").clone();
                        let landing = StanceState::new(balanced_q1(&model, 0.0), 0.0, 0.0, 0.0);
                        let pre = identify.map_or(0.0, |c| c.duration + c.settle);
                        let give_up = p.plan.launch.duration() + pre + 2.0;
                        let start = rest_state(&model, 0.0);
                        let h = run_hop_with(
                            &model,
                            &start,
                            &run,
                            &landing,
                            give_up,
                            &mut PolicySystem(&mut policy, 0),
                        );
                        let err = h.hop_length() - lh;
                        let ok = h.success() && err.abs() <= HOP_TOLERANCE;
                        ok_n += ok as usize;
                        if ok && std::env::var("VERBOSE").is_err() {
                            None
                        } else {
                            Some(format!(
                                "{lh:.2} m: {} {} err {:+.1} cm, flight clock {:.3} s, TH {:.3} s, predicted {:.3} m",
                                if ok { "ok" } else { "" },
                                if h.success() { "rebalanced" } else if h.fell { "fell" } else { "no rebalance" },
                                err * 100.0,
                                h.flight_phase_time,
                                p.plan.flight_duration,
                                p.predicted.hop_length()
                            ))
                        }
                    }
                    Err(e) => Some(format!("{lh:.2} m: no plan ({e})")),
                };
                fails.extend(line);
            }
            println!(
                "{rate:>5} Hz {name:>6}: {ok_n}/{} lengths succeed [{:.0} s]",
                lengths.len(),
                t0.elapsed().as_secs_f64()
            );
            for f in fails {
                println!("    {f}");
            }
        }
    }
}
