//! Named evaluation suites: real benchmark motion flown through synthetic
//! worlds, with that benchmark's camera.
//!
//! | suite | sources (under `../shared/data/trajectories`) | world | camera | crop |
//! | --- | --- | --- | --- | --- |
//! | `euroc-motion` | 11 EuRoC, body poses x `T_BS` of cam0 | MH: hall, V: office | EuRoC cam0 752x480 radtan, 20 Hz | 300 frames from the first frame 0.5 m from the start |
//! | `tum-motion` | fr1 xyz, fr1 rpy, resampled to 30 Hz | office | TUM fr1 640x480 intrinsics, pinhole, 30 Hz | frames 0-299 |
//! | `kitti-motion` | KITTI 00-10 | street | 1226x370 fx 707.09 pinhole, 10 Hz | frames 0-199 |
//!
//! Seeds are `SUITE_SEED_BASE + k` (EuRoC k = 0..10, TUM 100..101, KITTI
//! 200..210), outside the training range: suites are never trained on.

use std::path::Path;

use vo_core::{Camera, Se3, Vec3};

use super::motion::PoseTrack;
use super::{MotionSpec, Photometric, SynthSpec, WorldFamily};
use crate::dataset::{read_sensor_yaml, tum_default_camera};
use crate::error::Error;
use crate::trajectory::Trajectory;

/// First seed used by evaluation suites (never used for training).
pub const SUITE_SEED_BASE: u64 = 9_000_000;
const _: () = assert!(SUITE_SEED_BASE >= super::TRAIN_SEED_END);
/// Frames per EuRoC suite sequence (15 s at 20 Hz).
pub const EUROC_FRAMES: usize = 300;
/// Frames per TUM suite sequence (10 s at 30 Hz).
pub const TUM_FRAMES: usize = 300;
/// Frames per KITTI suite sequence (20 s at 10 Hz).
pub const KITTI_FRAMES: usize = 200;

/// The EuRoC sequences, in suite order.
pub const EUROC_SEQUENCES: [&str; 11] = [
    "MH_01_easy",
    "MH_02_easy",
    "MH_03_medium",
    "MH_04_difficult",
    "MH_05_difficult",
    "V1_01_easy",
    "V1_02_medium",
    "V1_03_difficult",
    "V2_01_easy",
    "V2_02_medium",
    "V2_03_difficult",
];

/// An evaluation suite.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Suite {
    /// The 11 EuRoC trajectories.
    EurocMotion,
    /// TUM fr1 xyz and rpy.
    TumMotion,
    /// KITTI odometry 00-10.
    KittiMotion,
}

/// The KITTI left grey camera of sequences 04-10 (the suite uses it for all).
pub fn kitti_camera() -> Camera {
    Camera::pinhole(1226, 370, 707.0912, 707.0912, 601.8873, 183.1104)
}

impl Suite {
    /// All suites.
    pub const ALL: [Suite; 3] = [Suite::EurocMotion, Suite::TumMotion, Suite::KittiMotion];

    /// Parse a suite name.
    pub fn from_name(name: &str) -> Result<Self, Error> {
        match name {
            "euroc-motion" => Ok(Suite::EurocMotion),
            "tum-motion" => Ok(Suite::TumMotion),
            "kitti-motion" => Ok(Suite::KittiMotion),
            _ => Err(Error::InvalidArgument(format!(
                "unknown suite `{name}` (euroc-motion, tum-motion, kitti-motion)"
            ))),
        }
    }

    /// The suite's name.
    pub fn name(self) -> &'static str {
        match self {
            Suite::EurocMotion => "euroc-motion",
            Suite::TumMotion => "tum-motion",
            Suite::KittiMotion => "kitti-motion",
        }
    }

    /// The named specs of the suite, reading trajectories under `data` (the
    /// shared data root, `../shared/data` from the repository).
    pub fn specs(self, data: &Path) -> Result<Vec<(String, SynthSpec)>, Error> {
        let root = data.join("trajectories");
        match self {
            Suite::EurocMotion => {
                let yaml = data.join("euroc/V1_01_easy_first95/mav0/cam0/sensor.yaml");
                let (camera, t_bs) = read_sensor_yaml(&yaml)?;
                EUROC_SEQUENCES
                    .iter()
                    .enumerate()
                    .map(|(k, name)| {
                        let body = Trajectory::read_tum(root.join(format!("euroc/{name}.txt")))?;
                        let cam = body.right_multiplied(&t_bs);
                        let start = first_moved(&cam, 0.5);
                        let track = crop(&cam, start, EUROC_FRAMES);
                        let world = if name.starts_with("MH") {
                            WorldFamily::Hall
                        } else {
                            WorldFamily::Office
                        };
                        Ok((
                            format!("euroc-{name}"),
                            replay(world, k as u64, camera, track, Vec3::z(), name),
                        ))
                    })
                    .collect()
            }
            Suite::TumMotion => {
                // fr1 intrinsics, ideal pinhole: the published fr1 model needs
                // k3, and without it the radial polynomial folds back near
                // the image corners
                let camera = tum_default_camera(1)
                    .ok_or_else(|| Error::InvalidArgument("no TUM fr1 camera".into()))?
                    .undistorted();
                ["fr1_xyz", "fr1_rpy"]
                    .iter()
                    .enumerate()
                    .map(|(k, name)| {
                        let path = root.join(format!("tum/{name}.txt"));
                        let gt = Trajectory::read_tum(&path)?;
                        let track = resample(&gt, 30.0, TUM_FRAMES);
                        if track.times.len() < 2 {
                            return Err(Error::Empty { path });
                        }
                        let up = estimate_up(&track.poses);
                        Ok((
                            format!("tum-{name}"),
                            replay(WorldFamily::Office, 100 + k as u64, camera, track, up, name),
                        ))
                    })
                    .collect()
            }
            Suite::KittiMotion => (0..=10u64)
                .map(|k| {
                    let poses = root.join(format!("kitti/poses/{k:02}.txt"));
                    let times = root.join(format!("kitti/times/{k:02}.txt"));
                    let gt = Trajectory::read_kitti(&poses, Some(&times))?;
                    let track = crop(&gt, 0, KITTI_FRAMES);
                    // KITTI's world is the first camera frame: y points down
                    Ok((
                        format!("kitti-{k:02}"),
                        replay(
                            WorldFamily::Street,
                            200 + k,
                            kitti_camera(),
                            track,
                            -Vec3::y(),
                            &format!("kitti {k:02}"),
                        ),
                    ))
                })
                .collect(),
        }
    }
}

fn replay(
    world: WorldFamily,
    k: u64,
    camera: Camera,
    track: PoseTrack,
    up: Vec3,
    source: &str,
) -> SynthSpec {
    SynthSpec {
        world,
        frames: track.times.len(),
        motion: MotionSpec::Replay {
            track,
            up,
            source: source.to_string(),
        },
        seed: SUITE_SEED_BASE + k,
        camera,
        fps: 20.0,
        photometric: Photometric::default(),
    }
}

/// Index of the first pose at least `dist` metres from the first one (0 if
/// none), so crops skip the motionless start (EuRoC drones wait on the
/// ground before take-off).
fn first_moved(t: &Trajectory, dist: f64) -> usize {
    let p = t.positions();
    let Some(p0) = p.first() else { return 0 };
    p.iter().position(|q| (q - p0).norm() >= dist).unwrap_or(0)
}

/// `frames` poses from `start` (shifted back when the trajectory is short).
fn crop(t: &Trajectory, start: usize, frames: usize) -> PoseTrack {
    let n = t.len();
    let start = start.min(n.saturating_sub(frames));
    let end = (start + frames).min(n);
    PoseTrack {
        times: t.stamps[start..end].to_vec(),
        poses: t.poses[start..end].to_vec(),
    }
}

/// The first `frames` poses at `rate` Hz from the trajectory's start,
/// interpolated; stops at the end or at the first gap.
fn resample(t: &Trajectory, rate: f64, frames: usize) -> PoseTrack {
    let mut track = PoseTrack::default();
    let Some(&t0) = t.stamps.first() else {
        return track;
    };
    for k in 0..frames {
        let ts = t0 + k as f64 / rate;
        match t.pose_at(ts) {
            Some(p) => {
                track.times.push(ts);
                track.poses.push(p);
            }
            None => break,
        }
    }
    track
}

/// Gravity "up" of a hand-held camera track: the mean of the cameras' -y
/// axes (cameras are held roughly level).
fn estimate_up(poses: &[Se3]) -> Vec3 {
    let sum: Vec3 = poses.iter().map(|p| -p.rotation.act(&Vec3::y())).sum();
    if sum.norm() > 1e-9 {
        sum.normalize()
    } else {
        Vec3::z()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::Sequence;
    use crate::synth::{export, FrameBuffer, SynthSequence};

    fn data() -> Option<std::path::PathBuf> {
        let d = std::path::PathBuf::from("../shared/data");
        let d = if d.is_dir() {
            d
        } else {
            std::path::PathBuf::from("../../shared/data")
        };
        if d.join("trajectories").is_dir() {
            Some(d)
        } else {
            eprintln!("skipping: ../shared/data not found");
            None
        }
    }

    #[test]
    fn suites_list_every_trajectory_with_disjoint_seeds() {
        let Some(data) = data() else { return };
        let mut seeds = std::collections::HashSet::new();
        let mut count = 0;
        for suite in Suite::ALL {
            for (name, spec) in suite.specs(&data).unwrap() {
                assert!(seeds.insert(spec.seed), "{name}: seed reused");
                assert!(spec.seed >= SUITE_SEED_BASE);
                assert!(
                    spec.frames >= 100 && spec.frames <= 300,
                    "{name}: {} frames",
                    spec.frames
                );
                count += 1;
            }
        }
        assert_eq!(count, 11 + 2 + 11);
    }

    #[test]
    fn suites_render_and_load_back_through_the_dataset_readers() {
        let Some(data) = data() else { return };
        let tmp = std::env::temp_dir().join(format!("rlvo-synth-suite-{}", std::process::id()));
        for (suite, format) in [
            (Suite::EurocMotion, "euroc"),
            (Suite::TumMotion, "tum"),
            (Suite::KittiMotion, "euroc"),
        ] {
            let (name, mut spec) = suite.specs(&data).unwrap().remove(0);
            spec.frames = 3;
            let seq = SynthSequence::new(spec).unwrap();
            let dir = tmp.join(&name);
            match format {
                "euroc" => export::write_euroc(&seq, &dir, || {}).unwrap(),
                _ => export::write_tum(&seq, &dir, || {}).unwrap(),
            };
            let back = Sequence::open(&dir, None).unwrap();
            assert_eq!(back.len(), 3, "{name}");
            assert_eq!(back.camera().width, seq.camera().width);
            assert!((back.camera().fx - seq.camera().fx).abs() < 1e-9, "{name}");
            // the same model (a zero radial-tangential one reads back for none)
            for p in [Vec3::new(0.3, -0.2, 1.0), Vec3::new(-0.5, 0.25, 1.2)] {
                let a = back.camera().project(&p).unwrap();
                let b = seq.camera().project(&p).unwrap();
                assert!((a - b).norm() < 1e-9, "{name}: {a:?} vs {b:?}");
            }
            let mut frame = FrameBuffer::default();
            for i in 0..3 {
                seq.render(i, &mut frame).unwrap();
                assert_eq!(
                    back.image(i).unwrap().data,
                    frame.image(),
                    "{name} frame {i}"
                );
                let gt = back.ground_truth(i).unwrap();
                let d = (gt.inverse() * seq.poses()[i]).log();
                assert!(
                    d.norm() < 1e-6,
                    "{name} frame {i}: ground truth off by {d:?}"
                );
                assert!((back.timestamp(i).unwrap() - seq.timestamps()[i]).abs() < 1e-6);
            }
        }
        let _ = std::fs::remove_dir_all(&tmp);
    }
}
