//! N independent hoppers stepped in one call, in parallel where N makes it pay.
//!
//! Each system's arithmetic is the same whichever thread runs it and whatever
//! else is in the batch, so results are bit-identical for any thread count and
//! any batch size (tested).

use crate::error::{Error, Result};
use crate::lanes::{self, V};
use crate::math::Real;
use crate::params::Model;
use crate::snapshot;
use crate::state::State;
use crate::system::{check_state, Group, SimConfig, System};

/// System-substeps per thread below which splitting a call costs more than it saves:
/// one substep of one system is 60–80 ns in SIMD lanes (0.5 ms for 8192), and waking a
/// sleeping worker took 90 µs (median) to 400 µs (p90) on the 2-core VM this was
/// measured on (README "Performance").
const MIN_SUBSTEPS_PER_TASK: usize = 8192;

/// Memory the system can still give [bytes], where the platform says (Linux).
fn available_memory() -> Option<u128> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u128 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// [`Error::Memory`] if `bytes` more do not fit in the memory available.
pub fn check_memory(bytes: u128, what: &'static str) -> Result<()> {
    if available_memory().is_some_and(|avail| bytes > avail) {
        return Err(Error::Memory { what, bytes });
    }
    Ok(())
}

/// `n` copies of `value`, or [`Error::Memory`] if they do not fit: checked against
/// the memory available (an allocation the OS over-commits would be killed later,
/// not refused) and allocated fallibly.
pub fn try_filled<T: Clone>(n: usize, value: T, what: &'static str) -> Result<Vec<T>> {
    let bytes = n as u128 * std::mem::size_of::<T>().max(1) as u128;
    check_memory(bytes, what)?;
    let mut v = Vec::new();
    v.try_reserve_exact(n).map_err(|_| Error::Memory { what, bytes })?;
    v.resize(n, value);
    Ok(v)
}

/// Most worker threads a batch may ask for: far more than any machine this runs on
/// has cores, and few enough that building the pool cannot exhaust the process.
pub const MAX_THREADS: usize = 256;

/// The threads a batch steps on: the calling thread and `threads − 1` rayon workers
/// (`0` = as many threads as cores; `1` = the calling thread alone, no pool).
///
/// The calling thread does a share of every parallel call itself. A pool that did all
/// the work while its caller waited would, between calls, leave all its workers spinning
/// (rayon's idle workers spin before they sleep) on the cores the caller needs for its
/// own work, e.g. Python's side of a vector env step: measured at N = 256 on 2 cores,
/// 2 workers made the Gymnasium vector env slower than 1 (228k vs 324k env steps/s).
pub struct Workers {
    pool: Option<rayon::ThreadPool>,
}

impl Workers {
    /// `threads` threads in all (`0` = one per core).
    pub fn new(threads: usize) -> Result<Workers> {
        if threads > MAX_THREADS {
            return Err(Error::InvalidConfig {
                name: "num_threads",
                reason: format!("must be at most {MAX_THREADS} (0 = all cores), got {threads}"),
            });
        }
        let total = match threads {
            0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
            t => t,
        };
        if total <= 1 {
            return Ok(Workers { pool: None });
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(total - 1)
            .build()
            .map_err(|e| Error::InvalidConfig { name: "num_threads", reason: e.to_string() })?;
        Ok(Workers { pool: Some(pool) })
    }

    /// Threads in all, the calling thread included.
    pub fn threads(&self) -> usize {
        self.pool.as_ref().map_or(1, |p| p.current_num_threads() + 1)
    }

    /// Runs `f` on every job; split over the threads when the jobs hold at least
    /// 16384 system-substeps (`substeps` each), serially otherwise. The jobs are dealt
    /// round-robin (neighbouring jobs cost alike), the calling thread keeping the first
    /// share. Each job's arithmetic is the same either way, so results do not depend
    /// on the thread count.
    pub(crate) fn for_each<J: Send>(&self, jobs: Vec<J>, substeps: usize, f: impl Fn(J) + Send + Sync) {
        let pool = match &self.pool {
            Some(pool) if jobs.len() * substeps >= 2 * MIN_SUBSTEPS_PER_TASK => pool,
            _ => return jobs.into_iter().for_each(f),
        };
        let t = self.threads();
        let mut shares: Vec<Vec<J>> = (0..t).map(|_| Vec::with_capacity(jobs.len() / t + 1)).collect();
        for (k, job) in jobs.into_iter().enumerate() {
            shares[k % t].push(job);
        }
        let mut shares = shares.into_iter();
        let mine = shares.next().unwrap_or_default();
        let f = &f;
        pool.in_place_scope(|scope| {
            for share in shares {
                scope.spawn(move |_| share.into_iter().for_each(f));
            }
            mine.into_iter().for_each(f);
        });
    }
}

/// A batch of systems sharing one [`SimConfig`].
pub struct Batch {
    config: SimConfig,
    systems: Vec<System>,
    workers: Workers,
}

impl Batch {
    /// `models.len()` systems, each at rest upright. `threads = 0` uses all cores,
    /// `1` steps serially without a thread pool.
    pub fn new(models: Vec<Model>, config: SimConfig, threads: usize) -> Result<Batch> {
        config.validate()?;
        if models.is_empty() {
            return Err(Error::InvalidConfig { name: "num_systems", reason: "must be at least 1".into() });
        }
        let workers = Workers::new(threads)?;
        Ok(Batch { config, systems: models.into_iter().map(System::new).collect(), workers })
    }

    /// Number of systems.
    pub fn len(&self) -> usize {
        self.systems.len()
    }

    /// Everything the batch holds but its thread pool, as bytes.
    pub fn snapshot(&self) -> Result<Vec<u8>> {
        snapshot::encode(snapshot::Kind::Batch, &(&self.config, &self.systems))
    }

    /// A batch from [`snapshot`](Self::snapshot) bytes, stepped on `threads` threads;
    /// it continues bit-identically. The bytes are checked (models, states) first.
    pub fn from_snapshot(bytes: &[u8], threads: usize) -> Result<Batch> {
        let (config, systems): (SimConfig, Vec<System>) = snapshot::decode(snapshot::Kind::Batch, bytes)?;
        config.validate()?;
        if systems.is_empty() {
            return Err(Error::InvalidConfig { name: "snapshot", reason: "holds no system".into() });
        }
        for (i, s) in systems.iter().enumerate() {
            s.check(i)?;
        }
        Ok(Batch { config, systems, workers: Workers::new(threads)? })
    }

    /// Restores [`snapshot`](Self::snapshot) bytes of a batch of the same size, keeping
    /// this batch's threads; all or nothing.
    pub fn restore(&mut self, bytes: &[u8]) -> Result<()> {
        let other = Batch::from_snapshot(bytes, 1)?;
        if other.len() != self.len() {
            return Err(Error::Shape { what: "snapshot systems", expected: self.len(), got: other.len() });
        }
        self.config = other.config;
        self.systems = other.systems;
        Ok(())
    }

    /// Always false: a batch has at least one system.
    pub fn is_empty(&self) -> bool {
        self.systems.is_empty()
    }

    /// Integration settings.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// Number of worker threads used for large batches.
    pub fn threads(&self) -> usize {
        self.workers.threads()
    }

    /// All systems.
    pub fn systems(&self) -> &[System] {
        &self.systems
    }

    fn check_index(&self, index: usize) -> Result<()> {
        if index >= self.systems.len() {
            return Err(Error::Index { index, len: self.systems.len() });
        }
        Ok(())
    }

    /// System `index`.
    pub fn system(&self, index: usize) -> Result<&System> {
        self.check_index(index)?;
        Ok(&self.systems[index])
    }

    /// Sets the state of system `index` (clears its divergence flag).
    pub fn set_state(&mut self, index: usize, s: &State) -> Result<()> {
        self.set_states(&[index], std::slice::from_ref(s))
    }

    /// Sets the states of `indices` from `states`, all or nothing: every state is
    /// checked (finite, physical, not deeper than `max_penetration`, each index once)
    /// before any is written.
    pub fn set_states(&mut self, indices: &[usize], states: &[State]) -> Result<()> {
        if indices.len() != states.len() {
            return Err(Error::Shape { what: "states", expected: indices.len(), got: states.len() });
        }
        // Each index at most once (sorting a copy: the index list is usually short).
        let mut sorted = indices.to_vec();
        sorted.sort_unstable();
        if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
            return Err(Error::InvalidConfig {
                name: "indices",
                reason: format!("system {} is given twice", w[0]),
            });
        }
        for (&i, s) in indices.iter().zip(states) {
            self.check_index(i)?;
            check_state(s, i)?;
            if -s[crate::state::Y] > self.config.max_penetration {
                return Err(Error::InvalidConfig {
                    name: "state",
                    reason: format!(
                        "the foot of system {i} is {} m deep, beyond max_penetration = {} m",
                        -s[crate::state::Y],
                        self.config.max_penetration
                    ),
                });
            }
        }
        for (&i, s) in indices.iter().zip(states) {
            self.systems[i].set_state(s, i)?;
        }
        Ok(())
    }

    /// Replaces the model of system `index`.
    pub fn set_model(&mut self, index: usize, model: Model) -> Result<()> {
        self.check_index(index)?;
        self.systems[index].set_model(model);
        Ok(())
    }

    /// Advances every system by `substeps` physics steps with its torque in `tau`
    /// held constant (zero-order hold). All torques are checked first: on a bad
    /// one nothing is advanced.
    pub fn step(&mut self, tau: &[Real], substeps: usize) -> Result<()> {
        if tau.len() != self.systems.len() {
            return Err(Error::Shape { what: "torque", expected: self.systems.len(), got: tau.len() });
        }
        if let Some(i) = tau.iter().position(|t| !t.is_finite()) {
            return Err(Error::NonFinite { what: "torque", index: i, component: None });
        }
        let cfg = self.config;
        // Groups of one system per SIMD lane; the grouping does not change any
        // system's arithmetic.
        let width = crate::lanes::lane_width();
        let jobs: Vec<_> = self.systems.chunks_mut(width).zip(tau.chunks(width)).collect();
        self.workers.for_each(jobs, substeps * width, |(systems, tau)| {
            crate::lanes::dispatch(AdvanceGroup { systems, tau, cfg: &cfg, substeps })
        });
        Ok(())
    }
}

/// One group of systems advanced in the lanes of the instruction set [`lanes::dispatch`] picked.
struct AdvanceGroup<'a> {
    systems: &'a mut [System],
    tau: &'a [Real],
    cfg: &'a SimConfig,
    substeps: usize,
}

impl lanes::WithLanes for AdvanceGroup<'_> {
    type Output = ();
    #[inline(always)]
    fn with_lanes<S: pulp::Simd>(self, simd: S) {
        let systems = self.systems;
        // A group costs what 2-3 systems stepped alone cost whatever its size: a
        // group this small is cheaper one system at a time (the same results either way).
        let width = S::F64_LANES;
        if width == 1 || systems.len() * 4 <= width {
            for (sys, &tau) in systems.iter_mut().zip(self.tau) {
                sys.advance(self.cfg, tau, self.substeps);
            }
            return;
        }
        // The chunk was cut for the widest lanes; narrower ones take it in parts.
        for (systems, tau) in systems.chunks_mut(width).zip(self.tau.chunks(width)) {
            let mut g = Group::load(V::splat_with(simd, 0.0), systems.len(), |i| &systems[i]);
            g.advance(self.cfg, tau, self.substeps);
            for (i, sys) in systems.iter_mut().enumerate() {
                g.store_lane(i, sys);
            }
        }
    }
}
