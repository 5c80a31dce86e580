//! Training checkpoints: one file holding the trainer state and the run's
//! configuration text, written atomically (temporary file in the same
//! directory, fsync, rename), so a crash or `kill -9` at any moment leaves
//! either the previous or the new checkpoint, never a torn one.

use std::fs;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::atomic_file::write_atomic;
use crate::error::{Error, Result};
use crate::rl::learn::ppo::TrainerState;

/// File signature.
const MAGIC: &[u8; 8] = b"RLVOCKPT";
/// Format version (bump on incompatible changes).
const VERSION: u32 = 1;

/// What a checkpoint file holds.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Checkpoint {
    /// The trainer (network, optimizer, normaliser, RNG, counters).
    pub state: TrainerState,
    /// The training configuration text (TOML) the run was started with.
    pub config_toml: String,
}

impl Checkpoint {
    /// Serialise and write atomically to `path`.
    pub fn save(&self, path: &Path) -> Result<()> {
        let body = postcard::to_allocvec(self).map_err(|e| Error::Checkpoint {
            path: path.to_path_buf(),
            msg: format!("encoding: {e}"),
        })?;
        let mut bytes = Vec::with_capacity(body.len() + 12);
        bytes.extend_from_slice(MAGIC);
        bytes.extend_from_slice(&VERSION.to_le_bytes());
        bytes.extend_from_slice(&body);
        write_atomic(path, &bytes)
    }

    /// Read a checkpoint written by [`Checkpoint::save`].
    pub fn load(path: &Path) -> Result<Checkpoint> {
        let bytes = fs::read(path).map_err(|e| Error::io(path, e))?;
        let bad = |msg: String| Error::Checkpoint {
            path: path.to_path_buf(),
            msg,
        };
        if bytes.len() < 12 || &bytes[..8] != MAGIC {
            return Err(bad("not an rlvo checkpoint (bad signature)".into()));
        }
        let version = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
        if version != VERSION {
            return Err(bad(format!("format version {version}, expected {VERSION}")));
        }
        postcard::from_bytes(&bytes[12..]).map_err(|e| bad(format!("decoding: {e}")))
    }
}
