//! Exact snapshots: everything a simulator, a task batch or a controller holds, as
//! bytes (serde + bincode), so that a copy continues bit-identically. The bindings
//! use them for pickling, `copy.deepcopy` and `get_snapshot()`/`set_snapshot()`.

use serde::de::DeserializeOwned;
use serde::Serialize;

use crate::error::{Error, Result};

/// First bytes of every snapshot, with the format version (2: the task's env version
/// and the controllers' mass identification; 3: the Hop episode's landed error; 4: the
/// task's mass factor as a range; 5: the robust balance's recovery layer; 6: the robust
/// hop's friction probe; 7: the recovery layer's search retry time).
const MAGIC: &[u8; 8] = b"HOPSNAP7";

/// What a snapshot holds; a snapshot of one kind is refused by the others.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A [`Batch`](crate::Batch) (the Python `Simulator`).
    Batch = 1,
    /// A task batch ([`EnvBatch`](crate::task::EnvBatch)).
    Tasks = 2,
    /// A batch of analytic controllers.
    Controller = 3,
    /// One environment of a task batch, with its last observation.
    TaskEnv = 4,
    /// A batch of mass-factor estimates ([`MassEstimate`](crate::controller::adapt::MassEstimate)).
    MassEstimates = 5,
}

/// `value` as a snapshot of `kind`.
pub fn encode<T: Serialize>(kind: Kind, value: &T) -> Result<Vec<u8>> {
    let mut out = MAGIC.to_vec();
    out.push(kind as u8);
    bincode::serialize_into(&mut out, value)
        .map_err(|e| Error::InvalidConfig { name: "snapshot", reason: e.to_string() })?;
    Ok(out)
}

/// The value in a snapshot of `kind`, or an error saying why the bytes are not one.
pub fn decode<T: DeserializeOwned>(kind: Kind, bytes: &[u8]) -> Result<T> {
    let bad = |reason: String| Error::InvalidConfig { name: "snapshot", reason };
    if bytes.len() < MAGIC.len() + 1 || &bytes[..MAGIC.len()] != MAGIC {
        return Err(bad("not a hopper_env snapshot (or one of another version)".into()));
    }
    if bytes[MAGIC.len()] != kind as u8 {
        return Err(bad(format!("a snapshot of another kind ({}), expected {kind:?}", bytes[MAGIC.len()])));
    }
    bincode::deserialize(&bytes[MAGIC.len() + 1..]).map_err(|e| bad(format!("corrupt: {e}")))
}
