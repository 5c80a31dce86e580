//! A firmware replay (`rlvo record`, `firmware_sim::replay`) as a
//! [`FrameSource`], so `rlvo run` and the runner see exactly the frames,
//! timestamps and ground truth the firmware loop sees.

use std::path::{Path, PathBuf};

use firmware_sim::replay::{ReplayReader, SliceSource};
use vo_core::{Camera, Se3};

use crate::error::{Error, Result};
use crate::runner::FrameSource;

/// The frames of a replay, decoded into memory.
#[derive(Clone, Debug)]
pub struct ReplayFrames {
    camera: Camera,
    frames: Vec<(Vec<u8>, f64, Option<Se3>)>,
}

impl ReplayFrames {
    /// Decode all frames of the replay `bytes` (`what` names it in errors).
    pub fn from_bytes(bytes: &[u8], what: impl Into<PathBuf>) -> Result<Self> {
        let what = what.into();
        let err = |source| Error::Replay {
            path: what.clone(),
            source,
        };
        let mut reader = ReplayReader::open(SliceSource::new(bytes)).map_err(err)?;
        let camera = reader.camera().map_err(err)?;
        let mut buf = vec![0u8; reader.header().frame_record_capacity()];
        let mut frames = Vec::with_capacity(reader.header().frame_count as usize);
        while let Some(f) = reader.next_frame(&mut buf).map_err(err)? {
            frames.push((f.pixels.to_vec(), f.timestamp, f.gt_se3()));
        }
        Ok(Self { camera, frames })
    }

    /// Read and decode the replay file at `path`.
    pub fn open(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        Self::from_bytes(&bytes, path)
    }
}

impl FrameSource for ReplayFrames {
    fn camera(&self) -> Camera {
        self.camera
    }
    fn len(&self) -> usize {
        self.frames.len()
    }
    fn frame(&self, i: usize) -> Result<(Vec<u8>, f64, Option<Se3>)> {
        crate::runner::stored_frame(&self.frames, i)
    }
}
