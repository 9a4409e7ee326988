//! How close the batched physics is to this core's limit, roofline-style: the lane
//! operations one physics substep of one group performs, counted by running the kernel
//! itself on a counting lane type, against this core's throughput of each kind of
//! operation on the widest lanes it has, measured in the same run; then the measured
//! cost of a substep against that floor.
//!
//! Run: `cargo run --release --example roofline` (part of `make bench`; output in
//! `benchmarks/results/roofline.txt`).

use std::cell::Cell;
use std::hint::black_box;
use std::ops::{Add, Div, Mul, Neg, Sub};
use std::time::Instant;

use hopper_core::lanes::{self, Lane, WithLanes, MAX_LANES, V};
use hopper_core::state;
use hopper_core::system::Group;
use hopper_core::{Batch, Model, Real, SimConfig, System};

/// Operation kinds: add/sub/mul, div, sqrt, and the rest (compare, select, mask, sign
/// and bit operations).
const KINDS: [&str; 4] = ["add/sub/mul", "div", "sqrt", "compare/select/bits"];

thread_local! {
    static COUNTS: [Cell<u64>; 4] = const { [const { Cell::new(0) }; 4] };
    static SINCOS: Cell<u64> = const { Cell::new(0) };
}

fn count(kind: usize) {
    COUNTS.with(|c| c[kind].set(c[kind].get() + 1));
}

fn take_counts() -> [u64; 4] {
    COUNTS.with(|c| [c[0].take(), c[1].take(), c[2].take(), c[3].take()])
}

/// One lane that counts every operation done on it.
#[derive(Clone, Copy)]
struct Counted(Real);

macro_rules! counted_op {
    ($tr:ident, $f:ident, $kind:expr) => {
        impl $tr for Counted {
            type Output = Counted;
            fn $f(self, o: Counted) -> Counted {
                count($kind);
                Counted(self.0.$f(o.0))
            }
        }
        impl $tr<Real> for Counted {
            type Output = Counted;
            fn $f(self, o: Real) -> Counted {
                count($kind);
                Counted(self.0.$f(o))
            }
        }
    };
}
counted_op!(Add, add, 0);
counted_op!(Sub, sub, 0);
counted_op!(Mul, mul, 0);
counted_op!(Div, div, 1);

impl Neg for Counted {
    type Output = Counted;
    fn neg(self) -> Counted {
        count(3);
        Counted(-self.0)
    }
}

impl Lane for Counted {
    type Mask = bool;
    const LANES: usize = 1;
    fn with_lanes_of(self, values: &[Real; MAX_LANES]) -> Counted {
        Counted(values[0])
    }
    fn to_array(self) -> [Real; MAX_LANES] {
        self.0.to_array()
    }
    fn mask_to_array(mask: bool) -> [bool; MAX_LANES] {
        Real::mask_to_array(mask)
    }
    fn splat(self, x: Real) -> Counted {
        Counted(x)
    }
    fn sqrt(self) -> Counted {
        count(2);
        Counted(self.0.sqrt())
    }
    fn abs(self) -> Counted {
        count(3);
        Counted(self.0.abs())
    }
    fn lt(self, o: Counted) -> bool {
        count(3);
        self.0 < o.0
    }
    fn le(self, o: Counted) -> bool {
        count(3);
        self.0 <= o.0
    }
    fn select(mask: bool, yes: Counted, no: Counted) -> Counted {
        count(3);
        if mask {
            yes
        } else {
            no
        }
    }
    fn and(a: bool, b: bool) -> bool {
        count(3);
        a && b
    }
    fn or(a: bool, b: bool) -> bool {
        count(3);
        a || b
    }
    fn not(a: bool) -> bool {
        count(3);
        !a
    }
    fn any(a: bool) -> bool {
        a
    }
    fn copysign(self, sign: Counted) -> Counted {
        count(3);
        Counted(self.0.copysign(sign.0))
    }
    fn sincos(self) -> (Counted, Counted) {
        // What the SIMD lanes run (libm's algorithm, branch-free), counted.
        SINCOS.with(|c| c.set(c.get() + 1));
        lanes::sincos_lanes(self)
    }
    fn exponent_floor(self) -> Counted {
        count(3);
        Counted(self.0.exponent_floor())
    }
}

/// The stiff case of `make bench`: crouched, balanced, on the compliant ground.
fn crouched() -> System {
    let m = Model::default();
    let q2 = -std::f64::consts::FRAC_PI_2;
    let q1 = hopper_core::controller::balance::balanced_q1(&m, q2);
    let mut sys = System::new(m);
    sys.set_state(&state::at_rest(0.0, -6.9e-4, q1, q2), 0).expect("a physical state");
    sys
}

/// Operations per lane group for one call of `substeps` substeps, per substep, and
/// the sin-cos pairs among them.
fn ops_per_substep(substeps: usize) -> ([f64; 4], f64) {
    let sys = crouched();
    let mut g = Group::load(Counted(0.0), 1, |_| &sys);
    take_counts();
    SINCOS.with(|c| c.set(0));
    g.advance(&SimConfig::default(), &[20.0], substeps);
    let sincos = SINCOS.with(|c| c.take()) as f64 / substeps as f64;
    (take_counts().map(|c| c as f64 / substeps as f64), sincos)
}

/// Seconds per lane-group operation of each kind on the widest lanes, and the width.
struct Peak;

impl WithLanes for Peak {
    type Output = ([f64; 4], usize);
    // Inlined into pulp's dispatch, so that it compiles with the lanes' instruction set.
    #[inline(always)]
    fn with_lanes<S: pulp::Simd>(self, simd: S) -> ([f64; 4], usize) {
        const CHAINS: usize = 12;
        let iters = 2_000_000;
        let one = V::splat_with(simd, 1.0);
        let mut acc = [one; CHAINS];
        for (k, a) in acc.iter_mut().enumerate() {
            *a = a.splat(1.0 + k as Real * 1e-3);
        }
        let (m, c) = (one.splat(0.999_999), one.splat(1e-7));
        let t = Instant::now();
        for _ in 0..iters {
            for a in acc.iter_mut() {
                *a = *a * m + c;
            }
        }
        let arith = t.elapsed().as_secs_f64() / (iters * CHAINS * 2) as f64;
        black_box(acc[0].to_array());
        let t = Instant::now();
        for _ in 0..iters / 4 {
            for a in acc.iter_mut() {
                *a = m / *a;
            }
        }
        let div = t.elapsed().as_secs_f64() / (iters / 4 * CHAINS) as f64;
        black_box(acc[0].to_array());
        let t = Instant::now();
        for _ in 0..iters / 4 {
            for a in acc.iter_mut() {
                *a = (*a + c).sqrt();
            }
        }
        // Each round is one sqrt and one add.
        let sqrt = t.elapsed().as_secs_f64() / (iters / 4 * CHAINS) as f64 - arith;
        black_box(acc[0].to_array());
        // Compares, blends and sign/bit operations issue to the same vector ports as
        // adds and multiplies on x86 (a chain of them alone is folded away by the
        // compiler, so they are not timed apart): they are counted at the same cost.
        let logic = arith;
        ([arith, div, sqrt, logic], S::F64_LANES)
    }
}

/// Measured seconds per system-substep of a 1-thread batch of `n` crouched systems.
fn measured(n: usize) -> f64 {
    let sys = crouched();
    let mut b = Batch::new(vec![sys.model; n], SimConfig::default(), 1).expect("a valid batch");
    let s = *sys.state();
    let tau = vec![20.0; n];
    let (calls, substeps) = (200, 16);
    for i in 0..n {
        b.set_state(i, &s).expect("a physical state");
    }
    b.step(&tau, substeps).expect("finite torques");
    let t = Instant::now();
    for _ in 0..calls {
        b.step(&tau, substeps).expect("finite torques");
    }
    t.elapsed().as_secs_f64() / (calls * substeps * n) as f64
}

fn main() {
    let (peak, width) = lanes::dispatch(Peak);
    let (task, task_sincos) = ops_per_substep(1);
    let (batch, batch_sincos) = ops_per_substep(16);
    println!("Lane operations per physics substep of one group of {width} systems (counted on the kernel):");
    println!("{:<22} {:>12} {:>14} {:>18}", "kind", "batch (16/call)", "task (1/call)", "core: ns per op");
    for k in 0..4 {
        println!("{:<22} {:>15.0} {:>14.0} {:>18.3}", KINDS[k], batch[k], task[k], peak[k] * 1e9);
    }
    let floor_sum: f64 = (0..4).map(|k| batch[k] * peak[k]).sum();
    let floor_max = (0..4).map(|k| batch[k] * peak[k]).fold(0.0, f64::max);
    let per_system = measured(1024) * 1e9;
    let per_group = per_system * width as f64;
    println!("(compare/select/bits counted at the cost of add/sub/mul: the same ports)");
    println!(
        "sin-cos pairs per substep: {batch_sincos:.2} (batch), {task_sincos:.2} (task), each libm's \
         algorithm branch-free, included in the counts above"
    );
    println!();
    println!(
        "Floor of one group-substep (batch path): {:.0} ns if the kinds of operation queue behind each other,",
        floor_sum * 1e9
    );
    println!("{:.0} ns if they overlap perfectly (the largest kind alone).", floor_max * 1e9);
    println!(
        "Measured (N = 1024, 1 thread, 16 substeps per call): {per_system:.1} ns per system-substep = \
         {per_group:.0} ns per group-substep: {:.2}x the serial floor, {:.2}x the overlapped one.",
        per_group / (floor_sum * 1e9),
        per_group / (floor_max * 1e9)
    );
}
