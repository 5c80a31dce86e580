//! Training checkpoints: one file holding the trainer state and the run's
//! configuration text, written atomically (temporary file in the same
//! directory, fsync, rename), so a crash or `kill -9` at any moment leaves
//! either the previous or the new checkpoint, never a torn one.
//!
//! The file's framing (signature, version, length, CRC-32) is in
//! [`crate::rl::checkpoint_format`], built without the training stack; the
//! body is the postcard encoding of [`Checkpoint`]. The CRC is verified on load, so a damaged checkpoint is refused by
//! `--resume` and by `export` instead of training on or shipping flipped
//! weights. Version 1 files (no length, no CRC; written before checksums)
//! are refused with an error naming the file and the fix: their weights
//! cannot be verified, and a flipped bit would train on or ship silently.

use std::fs;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::atomic_file::write_atomic;
use crate::error::{Error, Result};
use crate::rl::checkpoint_format;
use crate::rl::learn::ppo::TrainerState;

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
        write_atomic(path, &checkpoint_format::frame(&body))
    }

    /// Read a checkpoint written by [`Checkpoint::save`], verifying its
    /// length and checksum; a version 1 file (no checksum) is an error
    /// ([`checkpoint_format::body`]).
    pub fn load(path: &Path) -> Result<Checkpoint> {
        let bytes = fs::read(path).map_err(|e| Error::io(path, e))?;
        let body = checkpoint_format::body(&bytes, path)?;
        let (checkpoint, rest) =
            postcard::take_from_bytes(body).map_err(|e| Error::Checkpoint {
                path: path.to_path_buf(),
                msg: format!("decoding: {e}"),
            })?;
        if !rest.is_empty() {
            return Err(Error::Checkpoint {
                path: path.to_path_buf(),
                msg: format!("{} bytes after the checkpoint", rest.len()),
            });
        }
        Ok(checkpoint)
    }
}
