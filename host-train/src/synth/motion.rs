//! Camera motion: timed pose tracks, and random smooth 6-DoF splines.
//!
//! Procedural motion lives in a z-up world with camera axes x right, y down,
//! z forward. A spline passes through key poses spaced `key_dt` apart
//! (uniform Catmull-Rom on position and on unwrapped yaw / pitch / roll), so
//! position and orientation are C1-smooth. Keys come from segments of random
//! kind: forward flight, sideways strafing, hovering, looking down, fast
//! rotation, and free 3-D motion, each with its own speed and turn rate,
//! kept inside a family-specific region. Street motion is car-like instead:
//! straight roads, 90-degree turns, stops.

use vo_core::geometry::Mat3;
use vo_core::{Se3, So3, Vec3};

use super::rng::Rng;

/// Camera poses `T_world_cam` at sorted times, interpolated between samples.
#[derive(Clone, Debug, Default)]
pub struct PoseTrack {
    /// Sample times (seconds, increasing).
    pub times: Vec<f64>,
    /// `T_world_cam` at each time.
    pub poses: Vec<Se3>,
}

impl PoseTrack {
    /// The pose at time `t` (clamped to the track; slerp + lerp between
    /// samples).
    pub fn pose_at(&self, t: f64) -> Se3 {
        let n = self.times.len();
        if n == 0 {
            return Se3::identity();
        }
        if t <= self.times[0] {
            return self.poses[0];
        }
        if t >= self.times[n - 1] {
            return self.poses[n - 1];
        }
        let k = self.times.partition_point(|&x| x <= t).clamp(1, n - 1);
        let (t0, t1) = (self.times[k - 1], self.times[k]);
        let a = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
        self.poses[k - 1].interpolate_decoupled(&self.poses[k], a)
    }
}

/// Camera rotation `R_world_cam` (z-up world) from yaw (about +z, 0 = looking
/// along +x), pitch (positive looks up) and roll (about the optical axis).
pub fn camera_rotation(yaw: f64, pitch: f64, roll: f64) -> So3 {
    let (sy, cy) = (libm::sin(yaw), libm::cos(yaw));
    let (sp, cp) = (libm::sin(pitch), libm::cos(pitch));
    let (sr, cr) = (libm::sin(roll), libm::cos(roll));
    let f = Vec3::new(cp * cy, cp * sy, sp);
    let r0 = Vec3::new(sy, -cy, 0.0);
    let d0 = f.cross(&r0);
    let r = r0 * cr + d0 * sr;
    let d = d0 * cr - r0 * sr;
    let m = Mat3::from_columns(&[r, d, f]);
    So3::from_matrix(&m).unwrap_or_default()
}

/// How a procedural trajectory moves, per world family.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MotionStyle {
    /// Hand-held / drone motion inside a box region of this size (metres,
    /// x, y, z extents), heights above the region floor.
    Free {
        /// Region extent.
        extent: Vec3,
        /// Typical speed (m/s).
        speed: f64,
    },
    /// Car on roads: typical speed (m/s).
    Car {
        /// Typical speed (m/s).
        speed: f64,
    },
}

/// A key pose: position and yaw / pitch / roll.
#[derive(Clone, Copy, Debug)]
struct Key {
    p: Vec3,
    ypr: Vec3,
}

/// A smooth procedural trajectory (Catmull-Rom through random keys).
#[derive(Clone, Debug)]
pub struct Spline {
    keys: Vec<Key>,
    key_dt: f64,
}

impl Spline {
    /// Random motion of `duration` seconds in `style` for `seed`.
    pub fn random(style: MotionStyle, duration: f64, seed: u64) -> Self {
        let mut rng = Rng::derive(seed, 0x4D07);
        match style {
            MotionStyle::Free { extent, speed } => free_keys(&mut rng, extent, speed, duration),
            MotionStyle::Car { speed } => car_keys(&mut rng, speed, duration),
        }
    }

    /// The pose `T_world_cam` at time `t` (seconds from the start).
    pub fn pose_at(&self, t: f64) -> Se3 {
        let n = self.keys.len();
        let x = (t / self.key_dt).max(0.0);
        let seg = (x.floor() as usize).min(n.saturating_sub(2));
        let a = (x - seg as f64).clamp(0.0, 1.0);
        let k = |i: isize| self.keys[(i.max(0) as usize).min(n - 1)];
        let s = seg as isize;
        let (k0, k1, k2, k3) = (k(s - 1), k(s), k(s + 1), k(s + 2));
        let cr = |p0: Vec3, p1: Vec3, p2: Vec3, p3: Vec3| {
            let a2 = a * a;
            let a3 = a2 * a;
            (p1 * 2.0
                + (p2 - p0) * a
                + (p0 * 2.0 - p1 * 5.0 + p2 * 4.0 - p3) * a2
                + (p1 * 3.0 - p0 - p2 * 3.0 + p3) * a3)
                * 0.5
        };
        let p = cr(k0.p, k1.p, k2.p, k3.p);
        let e = cr(k0.ypr, k1.ypr, k2.ypr, k3.ypr);
        Se3::new(camera_rotation(e.x, e.y, e.z), p)
    }

    /// Sample at `rate` Hz for `frames` frames.
    pub fn sample(&self, rate: f64, frames: usize) -> PoseTrack {
        let times: Vec<f64> = (0..frames).map(|i| i as f64 / rate).collect();
        let poses = times.iter().map(|&t| self.pose_at(t)).collect();
        PoseTrack { times, poses }
    }
}

/// Kinds of procedural motion segment.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Segment {
    Forward,
    Sideways,
    Hover,
    LookDown,
    FastRotate,
    Free,
}

fn free_keys(rng: &mut Rng, extent: Vec3, speed: f64, duration: f64) -> Spline {
    let key_dt = rng.range(0.5, 1.0);
    let n = (duration / key_dt).ceil() as usize + 4;
    // per-trajectory scales: some episodes are slow and gentle, some hard
    let v_scale = speed * libm::exp(rng.range(-0.7, 0.5));
    let w_scale = libm::exp(rng.range(-0.5, 0.7));
    let half = extent * 0.5;
    let mut p = Vec3::new(
        rng.range(-0.3, 0.3) * half.x,
        rng.range(-0.3, 0.3) * half.y,
        rng.range(-0.2, 0.2) * half.z,
    );
    let mut ypr = Vec3::new(rng.range(-3.1, 3.1), rng.range(-0.2, 0.1), 0.0);
    let mut keys = vec![Key { p, ypr }];
    let mut seg = Segment::Hover;
    let mut seg_left = 0usize;
    let mut dir = Vec3::zeros();
    let mut yaw_rate = 0.0;
    let mut target_pitch = 0.0;
    while keys.len() < n {
        if seg_left == 0 {
            let r = rng.f64();
            seg = match r {
                _ if r < 0.28 => Segment::Forward,
                _ if r < 0.43 => Segment::Sideways,
                _ if r < 0.53 => Segment::Hover,
                _ if r < 0.63 => Segment::LookDown,
                _ if r < 0.75 => Segment::FastRotate,
                _ => Segment::Free,
            };
            seg_left = 1 + rng.below(4);
            let v = v_scale * rng.range(0.5, 1.5);
            let yaw = ypr.x;
            let fwd = Vec3::new(libm::cos(yaw), libm::sin(yaw), 0.0);
            let right = Vec3::new(libm::sin(yaw), -libm::cos(yaw), 0.0);
            let side = if rng.chance(0.5) { 1.0 } else { -1.0 };
            (dir, yaw_rate, target_pitch) = match seg {
                Segment::Forward => (
                    fwd * v,
                    w_scale * rng.range(-0.5, 0.5),
                    rng.range(-0.25, 0.15),
                ),
                Segment::Sideways => (
                    right * (v * side),
                    w_scale * rng.range(-0.15, 0.15),
                    rng.range(-0.2, 0.1),
                ),
                Segment::Hover => (Vec3::zeros(), w_scale * rng.range(-0.1, 0.1), ypr.y),
                Segment::LookDown => (
                    fwd * (0.4 * v),
                    w_scale * rng.range(-0.3, 0.3),
                    -rng.range(0.9, 1.45),
                ),
                Segment::FastRotate => (
                    fwd * (0.2 * v),
                    side * w_scale * rng.range(1.5, 3.5),
                    rng.range(-0.3, 0.2),
                ),
                Segment::Free => {
                    let d = Vec3::new(rng.normal(), rng.normal(), 0.5 * rng.normal());
                    (
                        d.normalize() * v,
                        w_scale * rng.range(-0.8, 0.8),
                        rng.range(-0.5, 0.4),
                    )
                }
            };
        }
        seg_left -= 1;
        // keep inside the region: turn the velocity toward the centre when
        // the next key would leave it
        let mut step = dir * key_dt;
        let next = p + step;
        if next.x.abs() > half.x || next.y.abs() > half.y || next.z.abs() > half.z {
            let to_centre = Vec3::new(-p.x, -p.y, -p.z);
            step = to_centre.normalize() * step.norm().max(0.05 * key_dt);
            if seg == Segment::Forward {
                ypr.x = libm::atan2(to_centre.y, to_centre.x);
            }
        }
        let jitter = if seg == Segment::Hover { 0.01 } else { 0.03 };
        p += step
            + Vec3::new(rng.normal(), rng.normal(), rng.normal()) * (jitter * v_scale.min(1.0));
        ypr.x += yaw_rate * key_dt + 0.05 * w_scale * rng.normal();
        ypr.y += (target_pitch - ypr.y) * 0.6 + 0.03 * w_scale * rng.normal();
        ypr.y = ypr.y.clamp(-1.5, 1.0);
        ypr.z = (ypr.z * 0.5 + 0.08 * w_scale * rng.normal()).clamp(-0.5, 0.5);
        keys.push(Key { p, ypr });
    }
    Spline { keys, key_dt }
}

fn car_keys(rng: &mut Rng, speed: f64, duration: f64) -> Spline {
    let key_dt = 0.5;
    let n = (duration / key_dt).ceil() as usize + 4;
    let cruise = speed * libm::exp(rng.range(-0.6, 0.3));
    let height = rng.range(1.4, 1.8);
    let mut p = Vec3::new(0.0, 0.0, height);
    let mut heading = rng.range(-3.1, 3.1);
    let mut v = cruise * rng.range(0.3, 1.0);
    let mut keys = Vec::with_capacity(n);
    let mut straight_left = rng.range(20.0, 120.0);
    let mut turn_left = 0.0f64;
    let mut turn_rate = 0.0;
    let mut stop_left = 0.0f64;
    let mut look = 0.0f64;
    while keys.len() < n {
        let ypr = Vec3::new(
            heading + look,
            0.02 * rng.normal() - 0.01,
            0.01 * rng.normal(),
        );
        keys.push(Key { p, ypr });
        if stop_left > 0.0 {
            stop_left -= key_dt;
            v *= 0.3;
        } else {
            v += (cruise - v) * 0.3 + 0.3 * rng.normal();
            v = v.max(0.5);
        }
        let d = v * key_dt;
        if turn_left > 0.0 {
            let dh = turn_rate * key_dt;
            heading += dh;
            turn_left -= dh.abs();
        } else {
            straight_left -= d;
            if straight_left <= 0.0 {
                // a 90-degree turn at an intersection, slower than cruise
                turn_left = core::f64::consts::FRAC_PI_2 * rng.range(0.6, 1.0);
                let radius = rng.range(8.0, 16.0);
                turn_rate = (v.min(6.0) / radius) * if rng.chance(0.5) { 1.0 } else { -1.0 };
                straight_left = rng.range(30.0, 150.0);
                v = v.min(6.0);
            } else if rng.chance(0.02) {
                stop_left = rng.range(1.0, 4.0);
            }
        }
        look = (look * 0.8 + 0.02 * rng.normal()).clamp(-0.15, 0.15);
        p += Vec3::new(libm::cos(heading), libm::sin(heading), 0.0) * d;
    }
    Spline { keys, key_dt }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn camera_rotation_axes_follow_the_convention() {
        let r = camera_rotation(0.0, 0.0, 0.0);
        // camera z (forward) along world +x, y (down) along world -z
        assert!((r.act(&Vec3::z()) - Vec3::x()).norm() < 1e-12);
        assert!((r.act(&Vec3::y()) + Vec3::z()).norm() < 1e-12);
        let down = camera_rotation(0.3, -core::f64::consts::FRAC_PI_2 + 1e-3, 0.0);
        assert!(down.act(&Vec3::z()).z < -0.99);
    }

    #[test]
    fn splines_are_smooth_bounded_and_deterministic() {
        let extent = Vec3::new(4.0, 3.0, 1.0);
        let style = MotionStyle::Free { extent, speed: 1.0 };
        let a = Spline::random(style, 30.0, 5).sample(20.0, 600);
        let b = Spline::random(style, 30.0, 5).sample(20.0, 600);
        assert_eq!(a.poses, b.poses);
        for w in a.poses.windows(2) {
            let dt = (w[0].inverse() * w[1]).log();
            // at 20 Hz: well under 0.5 m and 0.6 rad between frames
            assert!(dt.fixed_rows::<3>(0).norm() < 0.5, "{dt:?}");
            assert!(dt.fixed_rows::<3>(3).norm() < 0.6, "{dt:?}");
        }
        for p in &a.poses {
            let t = p.translation;
            assert!(
                t.x.abs() < 4.0 && t.y.abs() < 3.5 && t.z.abs() < 2.0,
                "{t:?}"
            );
        }
        let car = Spline::random(MotionStyle::Car { speed: 10.0 }, 20.0, 1).sample(10.0, 200);
        let dist: f64 = car
            .poses
            .windows(2)
            .map(|w| (w[1].translation - w[0].translation).norm())
            .sum();
        assert!(dist > 30.0, "car moved {dist} m");
    }

    #[test]
    fn pose_track_interpolates_between_samples() {
        let track = PoseTrack {
            times: vec![0.0, 1.0],
            poses: vec![
                Se3::identity(),
                Se3::new(
                    So3::exp(&Vec3::new(0.0, 0.0, 1.0)),
                    Vec3::new(2.0, 0.0, 0.0),
                ),
            ],
        };
        let mid = track.pose_at(0.5);
        assert!((mid.translation.x - 1.0).abs() < 1e-12);
        assert!((mid.rotation.angle() - 0.5).abs() < 1e-9);
        assert_eq!(track.pose_at(-1.0), track.poses[0]);
    }
}
