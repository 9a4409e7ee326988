//! One hopper: its model, state, last contact evaluation and health.

use crate::contact::{contact, contact_lanes, elastic_energy_lanes, Contact, ContactLanes};
use crate::dynamics::{kinetic_energy_lanes, potential_energy_lanes, Trig};
use crate::error::{Error, Result};
use crate::integrator::{self, StateLanes};
use crate::lanes::{self, each, Lane, MAX_LANES};
use crate::math::Real;
use crate::params::{Model, ModelLanes};
use crate::state::{self, State};
use serde::{Deserialize, Serialize};

/// Fixed-step integration settings shared by a batch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SimConfig {
    /// Physics step \[s\].
    pub dt: Real,
    /// Ground penetration beyond which a system is declared diverged \[m\]. Standing
    /// compresses the ground 0.7 mm and a 3.3 m/s hop landing about 5 mm; 5 cm is
    /// far past anything physical for this contact, so a state there is garbage.
    pub max_penetration: Real,
}

impl SimConfig {
    /// Default physics step \[s\]: RK4 at 2.5e-4 s tracks RK4 at 1e-5 s to 2e-5 rad
    /// through a 2 m/s landing (README "Integrator"); four steps per 1 kHz control period.
    pub const DEFAULT_DT: Real = 2.5e-4;
    /// Default divergence bound on penetration \[m\].
    pub const DEFAULT_MAX_PENETRATION: Real = 0.05;

    /// Checks the settings.
    pub fn validate(&self) -> Result<()> {
        if !(self.dt.is_finite() && self.dt > 0.0 && self.dt <= 0.01) {
            return Err(Error::InvalidConfig {
                name: "dt",
                reason: format!("must be in (0, 0.01] s, got {}", self.dt),
            });
        }
        if !(self.max_penetration.is_finite() && self.max_penetration > 0.0) {
            return Err(Error::InvalidConfig {
                name: "max_penetration",
                reason: format!("must be positive and finite, got {}", self.max_penetration),
            });
        }
        Ok(())
    }
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig { dt: Self::DEFAULT_DT, max_penetration: Self::DEFAULT_MAX_PENETRATION }
    }
}

/// Why a system stopped being stepped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Divergence {
    /// A state component became NaN or infinite.
    NonFinite,
    /// The foot went deeper into the ground than [`SimConfig::max_penetration`].
    Penetration,
    /// A state component left its physical range ([`state::BOUNDS`]).
    OutOfBounds,
    /// The integration went unstable: a step needed more splits than the guard allows
    /// (the ground is too stiff or too damped for `dt`), or the energy rose above what
    /// the start state and the knee's work can supply.
    Unstable,
}

impl Divergence {
    /// A short name, as the bindings report it.
    pub fn name(self) -> &'static str {
        match self {
            Divergence::NonFinite => "non-finite",
            Divergence::Penetration => "penetration",
            Divergence::OutOfBounds => "out-of-bounds",
            Divergence::Unstable => "unstable",
        }
    }
}

/// Energy a step may gain beyond the budget before it counts as unstable [J]: room
/// for round-off and for the tangential spring, whose `Kt √z u²/2` is not an exact
/// potential (its stiffness changes with the depth). An unstable contact gains
/// hundreds of joules per step.
const ENERGY_SLACK: Real = 1.0;
/// Relative part of that slack.
const ENERGY_SLACK_REL: Real = 1e-3;

/// One simulated hopper.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct System {
    /// Parameters and derived constants the system is simulated with. Prefer
    /// [`System::set_model`], which also re-evaluates the contact at the current state.
    pub model: Model,
    state: State,
    contact: Contact,
    diverged: Option<Divergence>,
    /// Most mechanical energy (kinetic, potential and in the ground's springs) the
    /// system can have: its energy when the state was set, plus every push's and the
    /// knee's work since (the contact only dissipates). More is an unstable step.
    energy_budget: Real,
}

impl System {
    /// A system at rest, standing upright with the foot on the ground surface.
    pub fn new(model: Model) -> System {
        let mut s = System {
            model,
            state: state::at_rest(0.0, 0.0, std::f64::consts::FRAC_PI_2, 0.0),
            contact: Contact::default(),
            diverged: None,
            energy_budget: 0.0,
        };
        s.refresh();
        s.energy_budget = s.total_energy();
        s
    }

    /// The current state.
    pub fn state(&self) -> &State {
        &self.state
    }

    /// Contact forces and flags at the current state.
    pub fn contact(&self) -> &Contact {
        &self.contact
    }

    /// `Some` once the state has diverged; the system is then frozen at its last good state.
    pub fn diverged(&self) -> Option<Divergence> {
        self.diverged
    }

    /// Replaces the state (clearing any divergence) after checking it is finite and
    /// within [`state::BOUNDS`].
    pub fn set_state(&mut self, s: &State, index: usize) -> Result<()> {
        check_state(s, index)?;
        self.state = *s;
        self.diverged = None;
        self.refresh();
        self.energy_budget = self.total_energy();
        Ok(())
    }

    /// Replaces the model, keeping the state.
    pub fn set_model(&mut self, model: Model) {
        self.model = model;
        self.refresh();
        self.energy_budget = self.total_energy();
    }

    /// Checks a system that did not come from [`System::new`] (a snapshot): its model
    /// re-derives from its parameters and its state is physical.
    pub fn check(&self, index: usize) -> Result<()> {
        let m = Model::new(self.model.params)?;
        if m != self.model {
            return Err(Error::InvalidConfig {
                name: "snapshot",
                reason: format!("the model of system {index} does not match its parameters"),
            });
        }
        check_state(&self.state, index)?;
        if !self.energy_budget.is_finite() {
            return Err(Error::InvalidConfig {
                name: "snapshot",
                reason: format!("system {index}: bad energy budget"),
            });
        }
        Ok(())
    }

    /// Mechanical energy: kinetic, potential and stored in the ground's springs \[J\].
    pub fn total_energy(&self) -> Real {
        let s = &self.state;
        crate::dynamics::energy(&self.model, s)
            + crate::contact::elastic_energy(&self.model.params, s[state::Y], s[state::U])
    }

    fn refresh(&mut self) {
        let s = &self.state;
        self.contact = contact(&self.model.params, s[state::Y], s[state::VX], s[state::VY], s[state::U]);
    }

    /// Applies a horizontal impulse `p` [N s] at the upper link's CoM (a push): the
    /// velocities jump by `M⁻¹ Jᵀ (p, 0)`, `J` the Jacobian of that point.
    pub fn apply_push(&mut self, p: Real) {
        let s = &mut self.state;
        let t = crate::dynamics::Trig::new(s[state::Q1], s[state::Q2]);
        let prm = &self.model.params;
        let jt = crate::math::Vec4::new(1.0, 0.0, -prm.l1 * t.s1 - prm.lc2 * t.s12, -prm.lc2 * t.s12) * p;
        let dv = crate::dynamics::solve_mass(&self.model, &t, &jt);
        for k in 0..4 {
            s[state::VX + k] += dv[k];
        }
        self.refresh();
        // The push's work is energy the system may now have.
        self.energy_budget = self.energy_budget.max(self.total_energy());
        if state::out_of_bounds(&self.state).is_some() {
            self.diverged = Some(Divergence::OutOfBounds);
        }
    }

    /// Advances `substeps` physics steps with the knee torque held at `tau`.
    /// A diverged system is left untouched. A step that leaves the state's physical
    /// bounds, goes deeper than `max_penetration` or cannot be integrated stably
    /// flags the system and is not taken; at the end, energy above the budget (the
    /// start energy plus the knee's work `τ Δq2`) flags it as unstable.
    pub fn advance(&mut self, cfg: &SimConfig, tau: Real, substeps: usize) {
        let mut g = Group::load(0.0, 1, |_| &*self);
        g.advance(cfg, &[tau], substeps);
        g.store_lane(0, self);
    }
}

/// Up to [`Lane::LANES`] systems advanced together, one per lane, each exactly as
/// [`System::advance`] would advance it alone (the same operations on its lane; the
/// per-lane decisions, divergence and splits, are the same functions of its state).
pub struct Group<T: Lane> {
    model: ModelLanes<T>,
    state: StateLanes<T>,
    contact: ContactLanes<T>,
    budget: T,
    diverged: [Option<Divergence>; MAX_LANES],
    len: usize,
    /// The trigonometric terms of `state`, once computed (the energy check's are the
    /// next step's first).
    trig: Option<Trig<T>>,
}

impl<T: Lane> Group<T> {
    /// The models and states of `len` systems in lanes, lane `i` from `system(i)`
    /// (`unit` only supplies the lane type); at most [`Lane::LANES`] systems, the lanes
    /// past them repeat the last one.
    #[inline(always)]
    pub fn load<'a>(unit: T, len: usize, system: impl Fn(usize) -> &'a System) -> Group<T> {
        let len = len.clamp(1, T::LANES);
        let pick = |i: usize| system(i.min(len - 1));
        let lanes = |f: &dyn Fn(&System) -> Real| unit.with_lanes_of(&each(|i| f(pick(i))));
        let state = each(|c| lanes(&|s| s.state[c]));
        let model = ModelLanes::gather(unit, |i| &pick(i).model);
        let contact = contact_lanes(
            &model.ground,
            state[state::Y],
            state[state::VX],
            state[state::VY],
            state[state::U],
        );
        Group {
            model,
            state,
            contact,
            budget: lanes(&|s| s.energy_budget),
            diverged: each(|i| if i < len { pick(i).diverged } else { None }),
            len,
            trig: None,
        }
    }

    /// Lane `i`'s state.
    #[inline(always)]
    pub fn state(&self, i: usize) -> State {
        State::from(each(|c| self.state[c].to_array()[i]))
    }

    /// State component `c` of every lane.
    #[inline(always)]
    pub fn component(&self, c: usize) -> [Real; MAX_LANES] {
        self.state[c].to_array()
    }

    /// The lanes' contacts.
    #[inline(always)]
    pub fn contacts(&self) -> [Contact; MAX_LANES] {
        let c = &self.contact;
        let (fx, fy, u_dot) = (c.fx.to_array(), c.fy.to_array(), c.u_dot.to_array());
        let (inc, slip) = (T::mask_to_array(c.in_contact), T::mask_to_array(c.slipping));
        each(|i| Contact { fx: fx[i], fy: fy[i], u_dot: u_dot[i], in_contact: inc[i], slipping: slip[i] })
    }

    /// Whether lane `i` has diverged.
    pub fn diverged(&self, i: usize) -> bool {
        self.diverged[i].is_some()
    }

    /// [`System::advance`] for every lane, lane `i` with torque `tau[i]`.
    #[inline(always)]
    pub fn advance(&mut self, cfg: &SimConfig, tau: &[Real], substeps: usize) {
        let live: [bool; MAX_LANES] = each(|i| i < self.len && self.diverged[i].is_none());
        if !live.iter().any(|&l| l) {
            return;
        }
        let unit = self.budget;
        let tau = unit.with_lanes_of(&each(|i| tau[i.min(self.len - 1)]));
        let started = lanes::mask_from(unit, &live);
        let mut going = live;
        let mut going_mask = started;
        let q2_start = self.state[state::Q2];
        let s = &mut self.state;
        let mut cached = self.trig.take();
        for _ in 0..substeps {
            let t = match cached.take() {
                Some(t) => t,
                None => Trig::new(s[state::Q1], s[state::Q2]),
            };
            let wanted = integrator::split_lanes(&self.model, s, &t, cfg.dt);
            let n = wanted.map(|w| w.min(integrator::MAX_SPLIT));
            let next = integrator::step_split_lanes(&self.model, s, &t, tau, cfg.dt, &n);
            // Out of bounds (NaN included), too deep, or beyond the guard's reach.
            let mut bad = unit.splat(cfg.max_penetration).lt(-next[state::Y]);
            for (c, b) in state::BOUNDS.iter().enumerate() {
                bad = T::or(bad, T::not(next[c].abs().le(unit.splat(*b))));
            }
            let unstable: [bool; MAX_LANES] = each(|i| wanted[i] > integrator::MAX_SPLIT);
            if T::any(T::and(bad, going_mask)) || (0..T::LANES).any(|i| going[i] && unstable[i]) {
                let bad = T::mask_to_array(bad);
                for i in 0..self.len {
                    if !(going[i] && (bad[i] || unstable[i])) {
                        continue;
                    }
                    let x = State::from(each(|c| next[c].to_array()[i]));
                    self.diverged[i] = Some(if let Some(c) = state::out_of_bounds(&x) {
                        if x[c].is_finite() {
                            Divergence::OutOfBounds
                        } else {
                            Divergence::NonFinite
                        }
                    } else if unstable[i] {
                        Divergence::Unstable
                    } else {
                        Divergence::Penetration
                    });
                    going[i] = false;
                }
                going_mask = lanes::mask_from(unit, &going);
            }
            for c in 0..state::DIM {
                s[c] = T::select(going_mask, next[c], s[c]);
            }
            if !going.iter().any(|&g| g) {
                break;
            }
        }
        self.contact =
            contact_lanes(&self.model.ground, s[state::Y], s[state::VX], s[state::VY], s[state::U]);
        // Constant torque on q2: its work over the call is exactly τ Δq2.
        let work = tau * (s[state::Q2] - q2_start);
        let zero = unit.splat(0.0);
        self.budget = T::select(started, self.budget + T::select(zero.lt(work), work, zero), self.budget);
        let t = Trig::new(s[state::Q1], s[state::Q2]);
        self.trig = Some(t);
        let e = kinetic_energy_lanes(&self.model, &t, s)
            + potential_energy_lanes(&self.model, &t, s[state::Y])
            + elastic_energy_lanes(&self.model.ground, s[state::Y], s[state::U]);
        let over = T::mask_to_array((self.budget * (1.0 + ENERGY_SLACK_REL) + ENERGY_SLACK).lt(e));
        for i in 0..self.len {
            if live[i] && over[i] && self.diverged[i].is_none() {
                self.diverged[i] = Some(Divergence::Unstable);
            }
        }
    }

    /// Writes lane `i` back into its system (the one [`Group::load`] read it from).
    #[inline(always)]
    pub fn store_lane(&self, i: usize, sys: &mut System) {
        sys.state = self.state(i);
        sys.contact = self.contacts()[i];
        sys.energy_budget = self.budget.to_array()[i];
        sys.diverged = self.diverged[i];
    }
}

/// Checks that `s` is a physical state (finite, within [`state::BOUNDS`]).
pub fn check_state(s: &State, index: usize) -> Result<()> {
    if let Some(c) = s.iter().position(|v| !v.is_finite()) {
        return Err(Error::NonFinite { what: "state", index, component: Some(c) });
    }
    if let Some(c) = state::out_of_bounds(s) {
        return Err(Error::InvalidConfig {
            name: "state",
            reason: format!(
                "component {c} (`{}`) of system {index} is {:?}, beyond its physical bound ±{:?}",
                state::NAMES[c],
                s[c],
                state::BOUNDS[c]
            ),
        });
    }
    Ok(())
}
