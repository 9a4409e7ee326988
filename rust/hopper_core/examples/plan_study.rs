//! The hop planner on 0.3–0.7 m. Run: `cargo run --release -p hopper_core --example plan_study [landing_q2]`
use std::time::Instant;

use hopper_core::controller::planner::{HopPlanner, HopRequest, PlannerConfig};
use hopper_core::{Model, Real};

fn main() {
    let args: Vec<Real> = std::env::args().skip(1).map(|a| a.parse().unwrap()).collect();
    let landing_q2 = args.first().copied().unwrap_or(0.0);
    let planner = HopPlanner::new(Model::default(), PlannerConfig::default());
    for (lh, land) in [(0.5, 0.0), (0.5, -0.5), (0.5, -1.0)] {
        let eta = hopper_core::controller::stance::StanceState::new(2.0, -1.5, -4.4, 7.5);
        let p = planner
            .plan_from_launch_state(HopRequest { length: lh, start_q2: 0.0, landing_q2: land }, eta, true)
            .unwrap();
        let h = &p.predicted;
        println!("paper eta_d, LH {lh}, landing q2 {land}: success {} hop {:.4} flight {:.3} Xtd {:+.3} slip land {:.1} mm rebal {:?}", h.success(), h.hop_length(), h.flight_time, h.touchdown_x, h.slip_landing * 1e3, h.rebalance_time);
    }
    for lh in [0.3, 0.4, 0.5, 0.6, 0.7] {
        let t0 = Instant::now();
        let req = HopRequest { length: lh, start_q2: 0.0, landing_q2 };
        match planner.plan(req) {
            Ok(p) => {
                let h = &p.predicted;
                println!(
                    "LH {lh}: q ({:.2},{:.2}) v ({:.3},{:.3}) eta ({:.3},{:.3},{:.3},{:.3}) LHcmd {:.3} TH {:.3} | hop {:.4} err {:+.4} flight {:.3} Xtd {:+.3} slip launch {:.1} mm land {:.1} mm rebal {:.2} s peak tau L/F/Ld {:.0}/{:.0}/{:.0} [{:.1} s]",
                    p.launch_q.0, p.launch_q.1, p.com_velocity.0, p.com_velocity.1, p.launch_state[0], p.launch_state[1], p.launch_state[2], p.launch_state[3],
                    p.plan.path_length, p.plan.flight_duration, h.hop_length(), h.hop_length() - lh, h.flight_time, h.touchdown_x,
                    h.slip_launch * 1e3, h.slip_landing * 1e3, h.rebalance_time.unwrap_or(-1.0), h.peak_tau_launch, h.peak_tau_flight, h.peak_tau_landing,
                    t0.elapsed().as_secs_f64()
                );
            }
            Err(e) => println!("LH {lh}: {e} [{:.1} s]", t0.elapsed().as_secs_f64()),
        }
    }
}
