//! Deterministic perturbed copies of a trajectory: a stand-in estimate for
//! evaluator tests and the demo (noise, drift and a change of frame and
//! scale, dropped frames and jittered stamps).
//!
//! Uses its own SplitMix64 generator and an Irwin-Hall normal (no
//! transcendental functions in the noise), so a seed gives the same copy
//! bit for bit on every platform; the evo agreement test depends on that.

use vo_core::geometry::Vec6;
use vo_core::{Se3, Sim3, So3, Vec3};

use crate::trajectory::Trajectory;

/// SplitMix64: a tiny seeded generator.
#[derive(Clone, Debug)]
pub struct SplitMix(pub u64);

impl SplitMix {
    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Approximately standard normal (sum of 12 uniforms minus 6).
    pub fn normal(&mut self) -> f64 {
        (0..12).map(|_| self.uniform()).sum::<f64>() - 6.0
    }

    /// A 3-vector of independent normals times `sigma`.
    pub fn vec3(&mut self, sigma: f64) -> Vec3 {
        Vec3::new(self.normal(), self.normal(), self.normal()) * sigma
    }
}

/// How to perturb a trajectory.
#[derive(Clone, Debug, PartialEq)]
pub struct Perturbation {
    /// Factor on every step's translation (scale drift).
    pub step_scale: f64,
    /// Rotation added to every step (rotation vector, rad): heading drift.
    pub step_drift: Vec3,
    /// Standard deviation of per-step translation noise (m).
    pub step_translation_sigma: f64,
    /// Standard deviation of per-step rotation noise (rad).
    pub step_rotation_sigma: f64,
    /// Standard deviation of position jitter on each output pose (m).
    pub position_jitter: f64,
    /// Half width of the uniform stamp jitter (s).
    pub stamp_jitter: f64,
    /// Drop frame `i` when `i % drop_every == drop_phase` (`0`: drop none).
    pub drop_every: usize,
    /// See `drop_every`.
    pub drop_phase: usize,
    /// The frame (and scale) the estimate is expressed in.
    pub frame: Sim3,
}

impl Default for Perturbation {
    /// 3 % too long steps, 0.04 deg/frame yaw and 0.01 deg/frame roll drift,
    /// 1 cm / 0.11 deg step noise, 2 cm jitter, +-4 ms stamps, every 23rd
    /// frame dropped from frame 5, and a frame at scale 0.5.
    fn default() -> Self {
        Self {
            step_scale: 1.03,
            step_drift: Vec3::new(0.0, 0.04f64.to_radians(), 0.01f64.to_radians()),
            step_translation_sigma: 0.01,
            step_rotation_sigma: 0.002,
            position_jitter: 0.02,
            stamp_jitter: 0.004,
            drop_every: 23,
            drop_phase: 5,
            frame: Sim3::new(
                0.5,
                So3::exp(&Vec3::new(0.1, 0.7, -0.2)),
                Vec3::new(10.0, -3.0, 2.0),
            ),
        }
    }
}

/// A perturbed copy of `gt`: integrates the ground-truth steps with drift
/// and noise, adds jitter, re-expresses it in `p.frame`, jitters stamps and
/// drops frames.
pub fn perturbed_copy(gt: &Trajectory, p: &Perturbation, seed: u64) -> Trajectory {
    let mut rng = SplitMix(seed);
    let drift = So3::exp(&p.step_drift);
    let mut est = Trajectory::default();
    let Some(&first) = gt.poses.first() else {
        return est;
    };
    let mut cur = first;
    for i in 0..gt.len() {
        if i > 0 {
            let rel = gt.poses[i - 1].inverse() * gt.poses[i];
            let (st, sr) = (p.step_translation_sigma, p.step_rotation_sigma);
            let noise = Se3::exp(&Vec6::new(
                st * rng.normal(),
                st * rng.normal(),
                st * rng.normal(),
                sr * rng.normal(),
                sr * rng.normal(),
                sr * rng.normal(),
            ));
            let step = Se3::new(rel.rotation * drift, rel.translation * p.step_scale);
            cur = cur * step * noise;
        }
        let jitter = rng.vec3(p.position_jitter);
        let dt = (rng.uniform() - 0.5) * 2.0 * p.stamp_jitter;
        if p.drop_every > 0 && i % p.drop_every == p.drop_phase {
            continue;
        }
        let noisy = Se3::new(cur.rotation, cur.translation + jitter);
        est.stamps.push(gt.stamps[i] + dt);
        est.poses.push(p.frame.transform_pose(&noisy));
    }
    est
}
