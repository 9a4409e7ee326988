//! The analytic hop on a robot that is not its model: friction µ × mass factor ×
//! hop length, for the paper's controller and the robust variants, at the Hop task's
//! control rate and torque limit. A cell succeeds when the hop lands, rebalances and
//! settles within 3 cm of the request. The controller plans on the nominal model and
//! never reads the true parameters.
//!
//! Run: `cargo run --release -p hopper_core --example robust_study > docs/robust_study.txt`
use std::time::Instant;

use hopper_core::controller::adapt::IdentifyConfig;
use hopper_core::controller::balance::{balanced_q1, rest_state};
use hopper_core::controller::evaluate::{run_hop_with, HopMetrics, PolicySystem, RunConfig};
use hopper_core::controller::planner::{HopPlanner, HopRequest, PlannerConfig};
use hopper_core::controller::policy::{AnalyticPolicy, PolicyConfig, Task};
use hopper_core::controller::stance::StanceState;
use hopper_core::measure::HOP_TOLERANCE;
use hopper_core::task::TaskConfig;
use hopper_core::{Model, Params, Real};

const LENGTHS: [Real; 5] = [0.3, 0.4, 0.5, 0.6, 0.7];
const MUS: [Real; 5] = [0.4, 0.2, 0.3, 0.6, 0.8];
const MASSES: [Real; 3] = [1.0, 0.8, 1.2];
/// Frictions between the grid's, for the robust controller only.
const BETWEEN_MUS: [Real; 6] = [0.225, 0.275, 0.325, 0.375, 0.5, 0.7];

fn truth(mu: Real, mass: Real) -> Model {
    Model::new(Params { mu, ..Params::default() }.with_mass_factor(mass)).expect("a valid model")
}

/// A grid cell as a hashable key (lengths and factors are exact decimals here).
fn cell(lh: Real, mu: Real, mass: Real) -> [u64; 3] {
    [lh.to_bits(), mu.to_bits(), mass.to_bits()]
}

fn main() {
    let run = RunConfig::for_task(&TaskConfig::hop());
    let paper = PlannerConfig { run, ..PlannerConfig::default() };
    let robust = PlannerConfig::robust(run);
    let fixed_path = PlannerConfig { replan_flight: false, ..robust.clone() };
    let id = Some(IdentifyConfig::default());
    let probe = Some(IdentifyConfig::robust());
    let variants: [(&str, PlannerConfig, Option<IdentifyConfig>); 6] = [
        ("paper (nominal planner, no identification)", paper.clone(), None),
        ("identification only", paper, id),
        (
            "friction-robust plan + identification + friction probe, fixed flight path",
            fixed_path.clone(),
            probe,
        ),
        ("friction-robust plan + flight re-plan, no identification", robust.clone(), None),
        ("friction-robust plan + flight re-plan + identification, no friction probe", robust.clone(), id),
        ("robust: friction-robust plan + flight re-plan + identification + friction probe", robust, probe),
    ];
    println!("# Analytic hop: friction µ × mass factor × hop length");
    println!("Control period {} s, torque limit {} N m, balanced within {}; success: rebalanced and |hop error| <= {} m.\n",
        run.control_period, run.torque_limit, run.balanced_tol, HOP_TOLERANCE);
    // Which grid cells any hop of the planner's family can succeed in: the search
    // (launch configurations × lift-off CoM velocities, each simulated on the full
    // contact model within the torque limit) run on the true model, as if the
    // controller knew it.
    println!("## Feasibility: the planner's search on the true model\n");
    let mut feasible = std::collections::HashSet::new();
    let t0 = Instant::now();
    print!("| LH [m] |");
    for mu in MUS {
        for mass in MASSES {
            print!(" µ {mu} m×{mass} |");
        }
    }
    println!("\n|---|{}", "---|".repeat(MUS.len() * MASSES.len()));
    let skip = std::env::var("SKIP_FEASIBILITY").is_ok();
    for lh in LENGTHS.iter().copied().filter(|_| !skip) {
        print!("| {lh} |");
        for mu in MUS {
            for mass in MASSES {
                let planner =
                    HopPlanner::new(truth(mu, mass), PlannerConfig { run, ..PlannerConfig::default() });
                let ok = planner.plan(HopRequest::upright(lh)).is_ok_and(|p| {
                    p.predicted.success() && (p.predicted.hop_length() - lh).abs() <= HOP_TOLERANCE
                });
                if ok {
                    feasible.insert(cell(lh, mu, mass));
                }
                print!(" {} |", if ok { "feasible" } else { "none found" });
            }
        }
        println!();
    }
    println!("\n[{:.0} s]\n", t0.elapsed().as_secs_f64());
    let mut succeeded: Vec<(String, std::collections::HashSet<[u64; 3]>)> = Vec::new();
    for (name, config, identify) in variants.iter().cloned() {
        println!("## {name}\n");
        let t0 = Instant::now();
        let (wins, grid_ok, grid_n, nominal_ok) = table(&run, config, identify, &MUS);
        println!(
            "\nGrid {{µ 0.2, 0.3, 0.6, 0.8}} × {{m×0.8, m×1.2}} × 5 lengths: {grid_ok}/{grid_n} ({:.0} %); nominal: {nominal_ok}/5 [{:.0} s]\n",
            100.0 * grid_ok as Real / grid_n as Real,
            t0.elapsed().as_secs_f64()
        );
        succeeded.push((name.to_string(), wins));
    }
    // A hop that succeeded is itself a proof that the cell is feasible: the search
    // above is a grid over one family of launches, not exhaustive.
    let mut proven = feasible.clone();
    for (_, wins) in &succeeded {
        proven.extend(wins.iter().copied());
    }
    let grid: Vec<[u64; 3]> = LENGTHS
        .iter()
        .flat_map(|&lh| MUS[1..].iter().flat_map(move |&mu| [0.8, 1.2].map(|mass| cell(lh, mu, mass))))
        .collect();
    let n_feasible = grid.iter().filter(|c| proven.contains(*c)).count();
    println!("## Summary\n");
    println!("Grid cells shown feasible (the search on the true model found a hop, or a controller below landed one): {n_feasible}/{}\n", grid.len());
    println!("| controller | grid | feasible grid cells |\n|---|---|---|");
    for (name, wins) in &succeeded {
        let ok = grid.iter().filter(|c| wins.contains(*c)).count();
        println!(
            "| {name} | {ok}/{} ({:.0} %) | {ok}/{n_feasible} ({:.0} %) |",
            grid.len(),
            100.0 * ok as Real / grid.len() as Real,
            100.0 * ok as Real / n_feasible.max(1) as Real
        );
    }
    // The grid's frictions sit inside the friction probe's brackets (docs/model.md
    // §5.6); these sit on either side of its ratios 0.25 and 0.35 and between the rest.
    let (name, config, identify) = variants.last().cloned().expect("variants");
    println!("\n## Between the grid's frictions: {name}\n");
    let t0 = Instant::now();
    let (wins, ..) = table(&run, config, identify, &BETWEEN_MUS);
    let n = BETWEEN_MUS.len() * MASSES.len() * LENGTHS.len();
    println!(
        "\nAll cells: {}/{n} ({:.0} %) [{:.0} s]",
        wins.len(),
        100.0 * wins.len() as Real / n as Real,
        t0.elapsed().as_secs_f64()
    );
}

/// One controller over `mus` × [`MASSES`] × [`LENGTHS`], printed as a table: the cells it
/// succeeded in, its successes over the grid (µ ≠ 0.4, masses ≠ ×1) and their number,
/// and its successes at µ 0.4 with the nominal masses.
fn table(
    run: &RunConfig,
    config: PlannerConfig,
    identify: Option<IdentifyConfig>,
    mus: &[Real],
) -> (std::collections::HashSet<[u64; 3]>, usize, usize, usize) {
    let run = *run;
    let nominal = Model::default();
    let mut wins = std::collections::HashSet::new();
    let planner = HopPlanner::shared(nominal, config);
    let pc = PolicyConfig { control_period: run.control_period, torque_limit: run.torque_limit, identify };
    let mut policy = AnalyticPolicy::new(1, planner, pc).expect("policy");
    print!("| LH [m] |");
    for &mu in mus {
        for mass in MASSES {
            print!(" µ {mu} m×{mass} |");
        }
    }
    println!("\n|---|{}", "---|".repeat(mus.len() * MASSES.len()));
    let (mut grid_ok, mut grid_n, mut nominal_ok) = (0, 0, 0);
    for lh in LENGTHS {
        print!("| {lh} |");
        for &mu in mus {
            for mass in MASSES {
                let truth = truth(mu, mass);
                let h: HopMetrics = match policy.set_task(0, Task::Hop(HopRequest::upright(lh))) {
                    Ok(()) => {
                        let landing = StanceState::new(balanced_q1(&nominal, 0.0), 0.0, 0.0, 0.0);
                        // As `run_hop`: give up 2 s after the launch should have ended,
                        // plus 3 s, as a friction bracket's plan (chosen before the
                        // launch) may have a longer launch than the one planned here.
                        let pre = identify.map_or(0.0, |c| c.duration + c.settle);
                        let give_up = policy.plan(0).map_or(0.0, |p| p.plan.launch.duration()) + pre + 5.0;
                        run_hop_with(
                            &truth,
                            &rest_state(&truth, 0.0),
                            &run,
                            &landing,
                            give_up,
                            &mut PolicySystem(&mut policy, 0),
                        )
                    }
                    Err(_) => HopMetrics { fell: true, ..HopMetrics::default() },
                };
                let err = h.hop_length() - lh;
                let ok = h.success() && err.abs() <= HOP_TOLERANCE;
                if ok {
                    wins.insert(cell(lh, mu, mass));
                }
                if mu != 0.4 && mass != 1.0 {
                    grid_n += 1;
                    grid_ok += ok as usize;
                }
                if mu == 0.4 && mass == 1.0 {
                    nominal_ok += ok as usize;
                }
                let why = if ok {
                    format!("ok {:+.1}", err * 100.0)
                } else if h.fell {
                    "fell".into()
                } else if h.success() {
                    format!("{:+.1} cm", err * 100.0)
                } else {
                    "no rebalance".into()
                };
                print!(" {why} |");
            }
        }
        println!();
    }
    (wins, grid_ok, grid_n, nominal_ok)
}
