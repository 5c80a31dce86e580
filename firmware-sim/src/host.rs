//! The firmware loop on the host (`std`): timing with `Instant`, memory
//! allocated once at start-up, a per-frame log and totals.
//!
//! [`HostFirmware::start`] does every allocation; [`HostFirmware::run`]
//! allocates nothing (proved by `tests/no_heap.rs` with a counting global
//! allocator).

use std::mem::MaybeUninit;
use std::time::Instant;

use agent_core::{FoldedF32, LoadedModel, ModelF32, ModelInt8};
use vo_core::{Camera, Config, Se3, So3, Vec3};

use crate::error::Error;
use crate::firmware::{
    init_vo, Clock, Firmware, FrameResult, Totals, STORAGE_BYTES, VO_STATE_BYTES,
};
use crate::replay::{ReplayHeader, ReplayReader, ReplayWriter, SliceSource, FRAME_HEAD_MAX};

/// Nanoseconds since the clock was made.
#[derive(Clone, Copy, Debug)]
pub struct HostClock(Instant);

impl Default for HostClock {
    fn default() -> Self {
        Self(Instant::now())
    }
}

impl Clock for HostClock {
    fn ticks(&mut self) -> u64 {
        u64::try_from(self.0.elapsed().as_nanos()).unwrap_or(u64::MAX)
    }
}

/// Static memory of the loop, in bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Memory {
    /// VO state without its pyramid storage
    /// ([`crate::firmware::VO_STATE_BYTES`]).
    pub state: usize,
    /// VO pyramid storage.
    pub storage: usize,
    /// The decoded model.
    pub model: usize,
    /// The frame buffer outside the VO: only a record's head, on the stack
    /// ([`FRAME_HEAD_MAX`]); the pixels go straight into the VO's pyramid.
    pub frame_buf: usize,
}

impl Memory {
    /// All of it.
    pub fn total(&self) -> usize {
        self.state + self.storage + self.model + self.frame_buf
    }
}

/// What a host run produced.
#[derive(Clone, Debug, PartialEq)]
pub struct HostRun {
    /// Replay header.
    pub header: ReplayHeader,
    /// Per-frame results (times in nanoseconds).
    pub frames: Vec<FrameResult>,
    /// Totals.
    pub totals: Totals,
    /// The telemetry stream, as the firmware would send it.
    pub telemetry: Vec<u8>,
    /// Static memory.
    pub memory: Memory,
}

/// A decoded agent blob on the heap (f32 or int8, as its header says).
pub type BoxedModel = LoadedModel<Box<FoldedF32>, Box<ModelInt8>>;

/// Decode `blob` (f32 or int8, from its header) onto the heap.
pub fn load_model(blob: &[u8]) -> Result<BoxedModel, agent_core::Error> {
    LoadedModel::load(
        blob,
        || Box::new(ModelF32::zeroed()),
        || Box::new(FoldedF32::zeroed()),
        || Box::new(ModelInt8::zeroed()),
    )
}

/// The loop's memory, allocated at start-up: the model, the VO storage and
/// the output buffers (sized for the replay's frame count).
pub struct HostFirmware<'r> {
    reader: ReplayReader<SliceSource<'r>>,
    model: BoxedModel,
    storage: Vec<u8>,
    frames: Vec<FrameResult>,
    telemetry: Vec<u8>,
    config: Config,
}

impl<'r> HostFirmware<'r> {
    /// Open the replay, load the blob and allocate everything. The output
    /// buffers are sized from the header's frame count capped by what the
    /// replay's length can hold, so a corrupt count cannot ask for gigabytes.
    pub fn start(replay: &'r [u8], blob: &[u8], config: Config) -> Result<Self, Error> {
        let reader = ReplayReader::open(SliceSource::new(replay))?;
        let header = *reader.header();
        // at most as many frames as the file can hold: a corrupt count then
        // ends in the reader's `Truncated` at the first missing record, as on
        // the firmware, instead of a buffer sized from the header
        let n = header.frame_count.min(header.max_frames_in(replay.len())) as usize;
        let model = load_model(blob).map_err(Error::Blob)?;
        Ok(Self {
            reader,
            model,
            storage: vec![0u8; STORAGE_BYTES],
            frames: Vec::with_capacity(n),
            telemetry: Vec::with_capacity(n * crate::telemetry::TELEMETRY_MAX),
            config,
        })
    }

    /// The decoded network.
    pub fn model(&self) -> &BoxedModel {
        &self.model
    }

    /// Run the loop over the whole replay; allocates nothing.
    pub fn run(&mut self) -> Result<(Totals, Memory), Error> {
        let Self {
            reader,
            model,
            storage,
            frames,
            telemetry,
            config,
        } = self;
        let camera = reader.camera()?;
        let mut clock = HostClock::default();
        let push = |r: &FrameResult| frames.push(*r);
        let mut vo_slot = MaybeUninit::uninit();
        let vo = init_vo(&mut vo_slot, camera, *config, storage)?;
        let totals = Firmware::new(vo, &*model).run(reader, &mut clock, telemetry, push)?;
        let memory = Memory {
            state: VO_STATE_BYTES,
            storage: self.storage.len(),
            model: self.model.bytes(),
            frame_buf: FRAME_HEAD_MAX,
        };
        Ok((totals, memory))
    }

    /// The results.
    pub fn finish(self, totals: Totals, memory: Memory) -> HostRun {
        HostRun {
            header: *self.reader.header(),
            frames: self.frames,
            totals,
            telemetry: self.telemetry,
            memory,
        }
    }
}

/// Run a replay with an agent blob (f32 or int8) on the host: start, run,
/// finish.
pub fn run_host(replay: &[u8], blob: &[u8], config: Config) -> Result<HostRun, Error> {
    let mut fw = HostFirmware::start(replay, blob, config)?;
    let (totals, memory) = fw.run()?;
    Ok(fw.finish(totals, memory))
}

/// The VO configuration the onboard loop runs a replay with: the defaults
/// sized for its frames ([`Config::for_image`]), as the Cortex-M7 image
/// builds it before its `NAME=VALUE` settings. An unreadable header is the
/// reader's error.
pub fn replay_config(replay: &[u8]) -> Result<Config, Error> {
    let reader = ReplayReader::open(SliceSource::new(replay))?;
    let camera = reader.camera()?;
    Ok(Config::for_image(camera.width, camera.height))
}

/// [`run_host`] with [`replay_config`]: the loop exactly as the Cortex-M7
/// image runs it without settings.
pub fn run_host_sized(replay: &[u8], blob: &[u8]) -> Result<HostRun, Error> {
    run_host(replay, blob, replay_config(replay)?)
}

/// An f32 blob of a randomly initialised (untrained) policy, seeded: a
/// stand-in for smoke runs and tests when no trained blob is at hand.
pub fn random_policy_blob(seed: u64) -> Result<Vec<u8>, Error> {
    let mut model = Box::new(ModelF32::zeroed());
    agent_core::synthetic::random_model(seed, &mut model);
    let mut out = vec![0u8; agent_core::blob::F32_BLOB_MAX_LEN];
    let n =
        agent_core::encode_f32(&model.params(), &model.header, &mut out).map_err(Error::Blob)?;
    out.truncate(n);
    Ok(out)
}

/// Texture of the synthetic wall: a mosaic of 0.1 m cells of hashed
/// brightness (corners everywhere, no repetition to alias KLT), plus a
/// smooth shading.
fn wall_texture(x: f64, y: f64) -> f64 {
    let (ix, iy) = ((x * 10.0).floor() as i64, (y * 10.0).floor() as i64);
    let mut h = (ix.wrapping_mul(73_856_093) ^ iy.wrapping_mul(19_349_663)) as u64;
    h ^= h >> 13;
    h = h.wrapping_mul(0x5bd1_e995);
    h ^= h >> 15;
    30.0 + (h % 180) as f64 + 20.0 * (3.0 * x).sin() * (2.0 * y).cos()
}

/// A replay of a camera sliding sideways (5 cm a frame) and slightly
/// forward in front of a textured wall 2 m away, rendered exactly (2x2
/// supersampling) with its ground-truth poses: the VO initialises from the
/// GT and then tracks, so the agent gets to decide.
pub fn synthetic_wall_replay(width: u32, height: u32, frames: u32) -> Result<Vec<u8>, Error> {
    let f = 0.9 * width as f64;
    let (cx, cy) = (width as f64 / 2.0 - 0.5, height as f64 / 2.0 - 0.5);
    let cam = Camera::pinhole(width, height, f, f, cx, cy);
    let mut w = ReplayWriter::new(Vec::new(), &cam, frames)?;
    for i in 0..frames {
        let t = Vec3::new(0.05 * i as f64, 0.005 * i as f64, 0.01 * i as f64);
        let depth = 2.0 - t.z;
        let mut px = Vec::with_capacity((width * height) as usize);
        for v in 0..height {
            for u in 0..width {
                let mut acc = 0.0;
                for (du, dv) in [(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)] {
                    let x = t.x + depth * (u as f64 + du - cx) / f;
                    let y = t.y + depth * (v as f64 + dv - cy) / f;
                    acc += wall_texture(x, y);
                }
                px.push((acc / 4.0).round().clamp(0.0, 255.0) as u8);
            }
        }
        let gt = Se3::new(So3::identity(), t);
        w.write_frame(0.05 * i as f64, Some(&gt), &px)?;
    }
    w.finish()
}
