//! Training checkpoints: one file holding the trainer state and the run's
//! configuration text, written atomically (temporary file in the same
//! directory, fsync, rename), so a crash or `kill -9` at any moment leaves
//! either the previous or the new checkpoint, never a torn one.
//!
//! ```text
//! file := MAGIC "RLVOCKPT" | version u32 LE (2) | body length u64 LE | body (postcard) | CRC-32(body) u32 LE
//! ```
//!
//! The CRC is verified on load, so a damaged checkpoint is refused by
//! `--resume` and by `export` instead of training on or shipping flipped
//! weights. Version 1 files (no length, no CRC; written before checksums)
//! still load, unverified.

use std::fs;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::atomic_file::write_atomic;
use crate::error::{Error, Result};
use crate::rl::learn::ppo::TrainerState;

/// File signature.
const MAGIC: &[u8; 8] = b"RLVOCKPT";
/// Format version (bump on incompatible changes).
const VERSION: u32 = 2;
/// The version without length and checksum, still read.
const VERSION_UNCHECKED: u32 = 1;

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
        let mut bytes = Vec::with_capacity(body.len() + 24);
        bytes.extend_from_slice(MAGIC);
        bytes.extend_from_slice(&VERSION.to_le_bytes());
        bytes.extend_from_slice(&(body.len() as u64).to_le_bytes());
        bytes.extend_from_slice(&body);
        bytes.extend_from_slice(&agent_core::crc32(&body).to_le_bytes());
        write_atomic(path, &bytes)
    }

    /// Read a checkpoint written by [`Checkpoint::save`], verifying its
    /// length and checksum.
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
        let body = match version {
            VERSION => {
                let len = bytes
                    .get(12..20)
                    .and_then(|b| b.try_into().ok())
                    .map(u64::from_le_bytes)
                    .ok_or_else(|| bad("truncated header".into()))?;
                let end = usize::try_from(len)
                    .ok()
                    .and_then(|n| n.checked_add(20))
                    .filter(|&end| end.checked_add(4) == Some(bytes.len()))
                    .ok_or_else(|| {
                        bad(format!(
                            "length {len} does not match the file ({} bytes): truncated or \
                             extended",
                            bytes.len()
                        ))
                    })?;
                let body = &bytes[20..end];
                let stored = u32::from_le_bytes([
                    bytes[end],
                    bytes[end + 1],
                    bytes[end + 2],
                    bytes[end + 3],
                ]);
                if agent_core::crc32(body) != stored {
                    return Err(bad(
                        "checksum mismatch: the file is damaged (restore it or train again)".into(),
                    ));
                }
                body
            }
            VERSION_UNCHECKED => &bytes[12..],
            _ => return Err(bad(format!("format version {version}, expected {VERSION}"))),
        };
        let (checkpoint, rest) =
            postcard::take_from_bytes(body).map_err(|e| bad(format!("decoding: {e}")))?;
        if !rest.is_empty() && version == VERSION {
            return Err(bad(format!("{} bytes after the checkpoint", rest.len())));
        }
        Ok(checkpoint)
    }
}
