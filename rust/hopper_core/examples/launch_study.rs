//! Launch to the paper's η_d on the full contact model: plain reference vs a
//! reference whose target is corrected by shooting on the full model.
//! Run: `cargo run --release -p hopper_core --example launch_study`

use std::f64::consts::FRAC_PI_2;

use hopper_core::controller::balance::BalanceGains;
use hopper_core::controller::launch::{launch_reference, LaunchSpec};
use hopper_core::controller::stance::StanceState;
use hopper_core::controller::tracking::{tracking_torque, Reference};
use hopper_core::math::Mat4;
use hopper_core::state::{self, at_rest};
use hopper_core::{Model, Real, SimConfig, System};

fn forward(m: &Model, up: &BalanceGains, r: &Reference) -> (StanceState, Real, Real) {
    let z = (m.c * m.params.g / m.params.kn).powf(2.0 / 3.0);
    let mut sys = System::new(*m);
    sys.set_state(&at_rest(0.0, -z, FRAC_PI_2, 0.0), 0).unwrap();
    let cfg = SimConfig::default();
    let control = 1e-3;
    let n = (r.duration() / control).round() as usize;
    let (mut slip_fwd, mut slip_back) = (0.0, 0.0);
    for k in 0..n {
        let rp = r.at(k as Real * control);
        let tau = tracking_torque(m, up, sys.state(), &rp);
        let x0 = sys.state()[state::X];
        sys.advance(&cfg, tau, 4);
        let dx = sys.state()[state::X] - x0;
        if sys.contact().slipping {
            if dx > 0.0 {
                slip_fwd += dx
            } else {
                slip_back -= dx
            }
        }
    }
    let s = sys.state();
    (StanceState::new(s[2], s[3], s[6], s[7]), slip_fwd, slip_back)
}

fn main() {
    let m = Model::default();
    let up = BalanceGains::new(&m, FRAC_PI_2, 0.0).unwrap();
    let want = StanceState::new(2.0, -1.5, -4.4, 7.5);
    let scale = StanceState::new(0.05, 0.15, 0.5, 1.0);
    let spread: Real = std::env::args().nth(1).map(|a| a.parse().unwrap()).unwrap_or(2.0);
    let settle: Real = std::env::args().nth(2).map(|a| a.parse().unwrap()).unwrap_or(1e-4);
    let run = |target: StanceState| {
        let spec = LaunchSpec { eta_d: target, spread, settle, ..LaunchSpec::paper() };
        let r = launch_reference(&m, &up, &spec).unwrap();
        let (end, f, b) = forward(&m, &up, &r);
        (end, f, b, r.duration())
    };
    let mut target = want;
    for it in 0..5 {
        let (end, f, b, t) = run(target);
        let err = end - want;
        println!(
            "it {it}: target ({:.3},{:.3},{:.3},{:.3}) T {t:.3} end ({:.4},{:.4},{:.4},{:.4}) err/tol {:.3} slip fwd {:.1} back {:.1} mm",
            target[0], target[1], target[2], target[3], end[0], end[1], end[2], end[3],
            err.component_div(&scale).amax(), f * 1e3, b * 1e3
        );
        // Finite-difference Jacobian of end state w.r.t. target.
        let mut j = Mat4::zeros();
        for c in 0..4 {
            let mut tp = target;
            let h = 1e-3 * scale[c];
            tp[c] += h;
            let (e2, _, _, _) = run(tp);
            j.set_column(c, &((e2 - end) / h));
        }
        let step = j.lu().solve(&(-err)).unwrap();
        target += step;
    }
}
