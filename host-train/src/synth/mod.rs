//! Synthetic worlds: procedural scenes, camera motion and a fast renderer,
//! with exact ground truth, for testing the VO and training the agent.
//!
//! # Use
//! ```
//! use host_train::synth::{FrameBuffer, SynthSequence, SynthSpec, WorldFamily};
//!
//! // a random office flight, 30 frames, TartanAir-like 640x480 camera
//! let spec = SynthSpec::new(WorldFamily::Office, 7).with_frames(30);
//! let seq = SynthSequence::new(spec)?;
//! let mut frame = FrameBuffer::default();
//! for i in 0..seq.len() {
//!     seq.render(i, &mut frame)?;
//!     let (t, pose, image) = (frame.timestamp(), frame.pose(), frame.image());
//!     assert_eq!(image.len(), 640 * 480);
//!     # let _ = (t, pose);
//! }
//! # Ok::<(), host_train::Error>(())
//! ```
//! - [`SynthSequence::new`] builds the trajectory, then the world around it
//!   (textures are baked once per process and shared), in a few
//!   milliseconds: construct one per RL episode. The sequence is `Sync`:
//!   many environments can render in parallel (rayon), each with its own
//!   [`FrameBuffer`] (which keeps its allocations between frames).
//! - Frames render in any order; frame `i` depends only on the spec and `i`
//!   (noise is seeded per frame), so the same spec gives identical images.
//! - [`SynthSpec::training`] draws random photometrics for training; seeds
//!   of the evaluation suites ([`suites`]) never overlap the training range
//!   (see `docs/synthetic-worlds.md`).
//!
//! # Geometry and conventions
//! Poses are `T_world_cam` (camera x right, y down, z forward). Pixel
//! centres are integer coordinates, as in [`vo_core::Camera`]: the surface
//! point `X` seen at pixel `(u, v)` satisfies `camera.project(T_cam_world X)
//! == (u, v)` (test `rendered_points_land_where_the_camera_projects_them`).
//! Distorted cameras render an ideal pinhole canvas large enough to cover
//! every pixel's ray, then resample it through the distortion ([`Remap`]).
//! [`FrameBuffer::depth`] holds the camera-frame z of the visible surface.

pub mod export;
pub mod motion;
pub mod photometric;
pub mod raster;
pub mod rng;
pub mod scene;
pub mod suites;
pub mod texture;
pub mod worlds;

pub use motion::{MotionStyle, PoseTrack, Spline};
pub use photometric::{Photometric, Remap};
pub use scene::Scene;
pub use worlds::WorldFamily;

use vo_core::{Camera, ImageView, Se3, Vec3};

use crate::error::Error;

use raster::RenderTarget;
use rng::{mix64, Rng};

/// Seeds `[0, TRAIN_SEED_END)` are for training; evaluation suites use seeds
/// from [`suites::SUITE_SEED_BASE`] up, and procedural validation uses
/// `[TRAIN_SEED_END, suites::SUITE_SEED_BASE)`.
pub const TRAIN_SEED_END: u64 = 1_000_000;

/// Where the camera motion comes from.
#[derive(Clone, Debug)]
pub enum MotionSpec {
    /// Random smooth 6-DoF motion in the family's style, seeded by the spec.
    Random,
    /// Replay recorded camera poses `T_world_cam` (timestamps as recorded).
    Replay {
        /// The poses; one frame per sample.
        track: PoseTrack,
        /// Gravity "up" in the track's world frame (orients the world).
        up: Vec3,
        /// Name of the source (for logs and exports).
        source: String,
    },
}

/// Everything that defines a synthetic sequence.
#[derive(Clone, Debug)]
pub struct SynthSpec {
    /// World family.
    pub world: WorldFamily,
    /// Camera motion.
    pub motion: MotionSpec,
    /// Number of frames (a replay is cut to its track's length).
    pub frames: usize,
    /// Seed of the world, the random motion and the noise.
    pub seed: u64,
    /// The camera (pinhole or with distortion).
    pub camera: Camera,
    /// Frame rate of random motion (Hz).
    pub fps: f64,
    /// Sensor model.
    pub photometric: Photometric,
}

/// The default synthetic camera: TartanAir's 640x480, fx = fy = 320.
pub fn tartanair_camera() -> Camera {
    Camera::pinhole(640, 480, 320.0, 320.0, 320.0, 240.0)
}

impl SynthSpec {
    /// Random motion in `world`, 300 frames at 20 Hz, TartanAir-like camera,
    /// default (mild) photometrics.
    pub fn new(world: WorldFamily, seed: u64) -> Self {
        Self {
            world,
            motion: MotionSpec::Random,
            frames: 300,
            seed,
            camera: tartanair_camera(),
            fps: 20.0,
            photometric: Photometric::default(),
        }
    }

    /// A training episode: random motion and random photometrics (from clean
    /// to hard). Fails for seeds outside the training range.
    pub fn training(world: WorldFamily, seed: u64, frames: usize) -> Result<Self, Error> {
        if seed >= TRAIN_SEED_END {
            return Err(Error::InvalidArgument(format!(
                "seed {seed} is outside the training range [0, {TRAIN_SEED_END})"
            )));
        }
        let mut rng = Rng::derive(seed, 0x9407);
        Ok(Self {
            photometric: Photometric::random(&mut rng),
            frames,
            ..Self::new(world, seed)
        })
    }

    /// A held-out procedural validation sequence: like [`SynthSpec::training`]
    /// (random motion and photometrics) but only for seeds in
    /// `[TRAIN_SEED_END, suites::SUITE_SEED_BASE)`, which training never draws.
    pub fn validation(world: WorldFamily, seed: u64, frames: usize) -> Result<Self, Error> {
        if !(TRAIN_SEED_END..suites::SUITE_SEED_BASE).contains(&seed) {
            return Err(Error::InvalidArgument(format!(
                "seed {seed} is outside the validation range [{TRAIN_SEED_END}, {})",
                suites::SUITE_SEED_BASE
            )));
        }
        let mut rng = Rng::derive(seed, 0x9407);
        Ok(Self {
            photometric: Photometric::random(&mut rng),
            frames,
            ..Self::new(world, seed)
        })
    }

    /// Set the number of frames.
    pub fn with_frames(mut self, frames: usize) -> Self {
        self.frames = frames;
        self
    }

    /// Set the camera.
    pub fn with_camera(mut self, camera: Camera) -> Self {
        self.camera = camera;
        self
    }

    /// Set the photometric model.
    pub fn with_photometric(mut self, photometric: Photometric) -> Self {
        self.photometric = photometric;
        self
    }
}

/// The random-motion style of each family.
fn motion_style(world: WorldFamily, rng: &mut Rng) -> MotionStyle {
    match world {
        WorldFamily::Office => MotionStyle::Free {
            extent: Vec3::new(
                rng.range(2.5, 5.0),
                rng.range(2.5, 5.0),
                rng.range(0.5, 1.2),
            ),
            speed: 0.6,
        },
        WorldFamily::Hall => MotionStyle::Free {
            extent: Vec3::new(
                rng.range(8.0, 20.0),
                rng.range(6.0, 15.0),
                rng.range(1.0, 3.0),
            ),
            speed: 1.5,
        },
        WorldFamily::Clutter => MotionStyle::Free {
            extent: Vec3::new(
                rng.range(4.0, 10.0),
                rng.range(4.0, 10.0),
                rng.range(1.0, 4.0),
            ),
            speed: 1.2,
        },
        WorldFamily::Street => MotionStyle::Car { speed: 10.0 },
    }
}

#[derive(Clone, Debug)]
enum Motion {
    Spline(Spline),
    Track(PoseTrack),
}

impl Motion {
    fn pose_at(&self, t: f64) -> Se3 {
        match self {
            Motion::Spline(s) => s.pose_at(t),
            Motion::Track(tr) => tr.pose_at(t),
        }
    }
}

/// A synthetic sequence ready to render: world, trajectory, sensor.
#[derive(Clone, Debug)]
pub struct SynthSequence {
    spec: SynthSpec,
    scene: Scene,
    motion: Motion,
    times: Vec<f64>,
    poses: Vec<Se3>,
    exposure: Vec<f32>,
    remap: Option<Remap>,
    frame_interval: f64,
}

impl SynthSequence {
    /// Build the trajectory and the world around it.
    pub fn new(spec: SynthSpec) -> Result<Self, Error> {
        spec.camera
            .validate()
            .map_err(|e| Error::InvalidArgument(format!("camera: {e:?}")))?;
        if spec.frames == 0 {
            return Err(Error::InvalidArgument("zero frames".into()));
        }
        if !(spec.fps.is_finite() && spec.fps > 0.0) {
            return Err(Error::InvalidArgument(format!("frame rate {}", spec.fps)));
        }
        if spec.photometric.blur_subframes == 0 {
            return Err(Error::InvalidArgument("zero blur sub-frames".into()));
        }
        let (motion, times, up) = match &spec.motion {
            MotionSpec::Random => {
                let mut rng = Rng::derive(spec.seed, 0x5171);
                let style = motion_style(spec.world, &mut rng);
                let duration = (spec.frames + 1) as f64 / spec.fps;
                let spline = Spline::random(style, duration, spec.seed);
                let times: Vec<f64> = (0..spec.frames).map(|i| i as f64 / spec.fps).collect();
                (Motion::Spline(spline), times, Vec3::z())
            }
            MotionSpec::Replay { track, up, .. } => {
                if track.times.is_empty() || track.times.len() != track.poses.len() {
                    return Err(Error::InvalidArgument("empty replay track".into()));
                }
                if track
                    .times
                    .windows(2)
                    .any(|w| w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater))
                {
                    return Err(Error::InvalidArgument("replay times not increasing".into()));
                }
                if !track.poses.iter().all(|p| p.is_finite())
                    || up.norm().is_nan()
                    || up.norm() == 0.0
                {
                    return Err(Error::InvalidArgument("non-finite replay pose".into()));
                }
                let n = spec.frames.min(track.times.len());
                let times = track.times[..n].to_vec();
                (Motion::Track(track.clone()), times, *up)
            }
        };
        let poses: Vec<Se3> = times.iter().map(|&t| motion.pose_at(t)).collect();
        let frame_interval = if times.len() > 1 {
            (times[times.len() - 1] - times[0]) / (times.len() - 1) as f64
        } else {
            1.0 / spec.fps
        };
        let scene = worlds::build_around(spec.world, spec.seed, &poses, &up);
        let exposure = spec.photometric.schedule(times.len(), spec.seed);
        let remap = Remap::new(&spec.camera);
        // built once per process, here rather than inside the first render
        photometric::noise_table();
        Ok(Self {
            spec,
            scene,
            motion,
            times,
            poses,
            exposure,
            remap,
            frame_interval,
        })
    }

    /// The camera the images are taken with.
    pub fn camera(&self) -> &Camera {
        &self.spec.camera
    }

    /// The spec this sequence was built from.
    pub fn spec(&self) -> &SynthSpec {
        &self.spec
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.times.len()
    }

    /// True when there are no frames (never, for a built sequence).
    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }

    /// Timestamps (seconds).
    pub fn timestamps(&self) -> &[f64] {
        &self.times
    }

    /// Ground-truth camera poses `T_world_cam`, one per frame.
    pub fn poses(&self) -> &[Se3] {
        &self.poses
    }

    /// The ground truth as a trajectory (for evaluation and export).
    pub fn ground_truth(&self) -> Result<crate::trajectory::Trajectory, Error> {
        crate::trajectory::Trajectory::new(self.times.clone(), self.poses.clone())
    }

    /// The world.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// Render frame `i` into `frame`.
    pub fn render(&self, i: usize, frame: &mut FrameBuffer) -> Result<(), Error> {
        let (Some(&t), Some(&pose)) = (self.times.get(i), self.poses.get(i)) else {
            return Err(Error::FrameOutOfRange {
                index: i,
                len: self.len(),
            });
        };
        let cam = &self.spec.camera;
        let canvas = self.remap.as_ref().map_or(cam, |r| &r.canvas);
        let k = self.spec.photometric.blur_subframes;
        if k <= 1 {
            raster::render(&self.scene, canvas, &pose.inverse(), &mut frame.target);
        } else {
            // average sub-frames over the shutter, centred on the frame time;
            // the middle one (odd k) or the last keeps the exact depth
            let shutter = self.spec.photometric.shutter * self.frame_interval;
            frame.accum.clear();
            frame
                .accum
                .resize((canvas.width * canvas.height) as usize, 0.0);
            let mut mid_depth = Vec::new();
            for s in 0..k {
                let dt = (s as f64 / (k - 1) as f64 - 0.5) * shutter;
                let p = if s * 2 + 1 == k {
                    pose
                } else {
                    self.motion.pose_at(t + dt)
                };
                raster::render(&self.scene, canvas, &p.inverse(), &mut frame.target);
                for (a, r) in frame.accum.iter_mut().zip(&frame.target.radiance) {
                    *a += r / k as f32;
                }
                if s * 2 + 1 == k {
                    mid_depth = frame.target.depth.clone();
                }
            }
            std::mem::swap(&mut frame.target.radiance, &mut frame.accum);
            if !mid_depth.is_empty() {
                frame.target.depth = mid_depth;
            }
        }
        let n = (cam.width * cam.height) as usize;
        frame.image.resize(n, 0);
        let noise_seed = mix64(self.spec.seed ^ mix64(i as u64 + 0xF4A3));
        let gain = self.exposure.get(i).copied().unwrap_or(1.0);
        let photometric = &self.spec.photometric;
        match &self.remap {
            Some(remap) => {
                remap.apply(
                    &frame.target.radiance,
                    &frame.target.depth,
                    &mut frame.remapped,
                    &mut frame.depth,
                );
                photometric.apply(&frame.remapped, cam, gain, noise_seed, &mut frame.image);
            }
            None => {
                photometric.apply(
                    &frame.target.radiance,
                    cam,
                    gain,
                    noise_seed,
                    &mut frame.image,
                );
                // the next render rewrites every depth, so lend it the old buffer
                std::mem::swap(&mut frame.depth, &mut frame.target.depth);
            }
        }
        frame.index = i;
        frame.timestamp = t;
        frame.pose = pose;
        frame.width = cam.width as usize;
        frame.height = cam.height as usize;
        Ok(())
    }

    /// All frames in order, each rendered into a fresh image.
    pub fn frames(&self) -> impl Iterator<Item = Frame> + '_ {
        let mut buf = FrameBuffer::default();
        (0..self.len()).filter_map(move |i| {
            self.render(i, &mut buf).ok()?;
            Some(Frame {
                index: i,
                timestamp: buf.timestamp,
                t_world_cam: buf.pose,
                image: buf.image.clone(),
            })
        })
    }
}

/// A rendered frame with its ground truth (owned).
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Frame index.
    pub index: usize,
    /// Timestamp (seconds).
    pub timestamp: f64,
    /// Ground-truth camera pose.
    pub t_world_cam: Se3,
    /// Greyscale image, row-major, `camera.width` wide.
    pub image: Vec<u8>,
}

/// Reusable buffers for rendering frames; holds the last rendered frame.
#[derive(Clone, Debug, Default)]
pub struct FrameBuffer {
    target: RenderTarget,
    accum: Vec<f32>,
    remapped: Vec<f32>,
    depth: Vec<f32>,
    image: Vec<u8>,
    index: usize,
    timestamp: f64,
    pose: Se3,
    width: usize,
    height: usize,
}

impl FrameBuffer {
    /// The greyscale image (row-major, tightly packed).
    pub fn image(&self) -> &[u8] {
        &self.image
    }

    /// The image as a `vo_core` view.
    pub fn view(&self) -> Result<ImageView<'_>, Error> {
        ImageView::new(&self.image, self.width, self.height)
            .map_err(|e| Error::InvalidArgument(format!("no frame rendered yet: {e:?}")))
    }

    /// Camera-frame depth (z) per pixel; `f32::INFINITY` where no surface.
    pub fn depth(&self) -> &[f32] {
        &self.depth
    }

    /// Ground-truth `T_world_cam` of the frame.
    pub fn pose(&self) -> Se3 {
        self.pose
    }

    /// Timestamp of the frame (seconds).
    pub fn timestamp(&self) -> f64 {
        self.timestamp
    }

    /// Index of the frame.
    pub fn index(&self) -> usize {
        self.index
    }

    /// Image width and height.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }
}

#[cfg(test)]
mod tests;
