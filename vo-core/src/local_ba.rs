//! Windowed bundle adjustment: the poses of the last few keyframes and the
//! points they observe, refined together on a robust (Huber) reprojection
//! cost by Levenberg-Marquardt with the points eliminated (Schur
//! complement), so the normal equations are `6 * BA_MAX_FREE` wide however
//! many points there are.
//!
//! Structure-only refinement moves each point against poses it must take
//! as exact; under fast forward motion the poses are pixels off and the
//! points inherit that error. Adjusting both (as ORB-SLAM's local mapping
//! and DSO's window do) is what keeps a driving map consistent.
//!
//! No point data is stored: every pass recomputes a point's block from its
//! observations (at most [`MAX_OBS`]), so the working memory is the reduced
//! system alone.

use heapless::Vec as HVec;

use crate::camera::Camera;
use crate::capacity::MAX_OBS;
use crate::geometry::{Se3, Vec2, Vec3, Vec6};
use crate::linalg::solve_spd;
use crate::optimize::{huber, pose_jacobian_row};

pub use crate::capacity::{BA_MAX_FREE, BA_MAX_POSES};
/// Width of the reduced (camera) system.
const NC: usize = 6 * BA_MAX_FREE;

/// The points and observations a bundle adjustment refines.
pub trait BaStructure {
    /// Number of points.
    fn points(&self) -> usize;
    /// Point `i` (world frame).
    fn point(&self, i: usize) -> Vec3;
    /// Replace point `i`.
    fn set_point(&mut self, i: usize, p: Vec3);
    /// Observations of point `i`: `(pose slot, pixel)`; slots outside the
    /// window are skipped by the caller of this trait.
    fn observations(&self, i: usize, out: &mut HVec<(usize, Vec2), MAX_OBS>);
}

/// Settings of [`bundle_adjust`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BaSettings {
    /// Levenberg-Marquardt iterations.
    pub iterations: u32,
    /// Huber threshold (pixels).
    pub huber_px: f64,
    /// Residuals above this (pixels) are left out (outliers).
    pub cut_px: f64,
    /// The first `fixed` poses are held (the gauge); at least 1.
    pub fixed: usize,
}

/// What [`bundle_adjust`] did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BaSummary {
    /// Robust cost before.
    pub cost_before: f64,
    /// Robust cost after.
    pub cost_after: f64,
    /// Accepted steps.
    pub steps: u32,
    /// Points with at least two usable observations.
    pub points: usize,
}

/// One point's part of the normal equations at the current estimate.
struct PointBlock {
    hpp: [[f64; 3]; 3],
    bp: [f64; 3],
    /// `(free slot, Hcp (6x3))` of each usable observation in a free pose.
    hcp: HVec<(usize, [[f64; 3]; 6]), MAX_OBS>,
    used: usize,
}

/// Robust cost of one point over its observations.
fn point_cost(
    cam: &Camera,
    poses: &[Se3],
    p: &Vec3,
    obs: &[(usize, Vec2)],
    k: f64,
    cut: f64,
) -> f64 {
    let mut c = 0.0;
    for (s, uv) in obs {
        let Some(t) = poses.get(*s) else { continue };
        let r = match cam.project(&t.transform(p)) {
            Some(q) => (uv - q).norm(),
            None => cut,
        };
        c += huber(r.min(cut), k).0;
    }
    c
}

#[allow(clippy::too_many_arguments)]
fn linearise(
    cam: &Camera,
    poses: &[Se3],
    fixed: usize,
    p: &Vec3,
    obs: &[(usize, Vec2)],
    k: f64,
    cut: f64,
    hc: Option<(&mut [[f64; NC]; NC], &mut [f64; NC])>,
) -> PointBlock {
    let mut b = PointBlock {
        hpp: [[0.0; 3]; 3],
        bp: [0.0; 3],
        hcp: HVec::new(),
        used: 0,
    };
    let mut hc = hc;
    for (s, uv) in obs {
        let Some(t) = poses.get(*s) else { continue };
        let pc = t.transform(p);
        let Some((q, jp)) = cam.project_with_jacobian(&pc) else {
            continue;
        };
        let r = uv - q;
        let rn = r.norm();
        if !(rn <= cut) {
            continue;
        }
        let w = huber(rn, k).1;
        let jr = jp * t.rotation.matrix();
        let mut jc = [[0.0f64; 6]; 2];
        let mut jx = [[0.0f64; 3]; 2];
        for row in 0..2 {
            // d r / d p = -d q / d p; the pose row is already d r / d xi
            jx[row] = [-jr[(row, 0)], -jr[(row, 1)], -jr[(row, 2)]];
            jc[row] = pose_jacobian_row(jp[(row, 0)], jp[(row, 1)], jp[(row, 2)], &pc);
        }
        for row in 0..2 {
            for a in 0..3 {
                b.bp[a] += w * jx[row][a] * r[row];
                for c in 0..3 {
                    b.hpp[a][c] += w * jx[row][a] * jx[row][c];
                }
            }
        }
        b.used += 1;
        if *s < fixed {
            continue;
        }
        let fs = *s - fixed;
        let mut hcp = [[0.0f64; 3]; 6];
        for row in 0..2 {
            for a in 0..6 {
                for c in 0..3 {
                    hcp[a][c] += w * jc[row][a] * jx[row][c];
                }
            }
        }
        if let Some((h, g)) = hc.as_mut() {
            for row in 0..2 {
                for a in 0..6 {
                    let ia = 6 * fs + a;
                    if ia >= NC {
                        continue;
                    }
                    g[ia] += w * jc[row][a] * r[row];
                    for c in 0..6 {
                        let ic = 6 * fs + c;
                        if ic < NC {
                            h[ia][ic] += w * jc[row][a] * jc[row][c];
                        }
                    }
                }
            }
        }
        let _ = b.hcp.push((fs, hcp));
    }
    b
}

/// `hpp` damped by `lambda` on its diagonal, inverted (closed form: the
/// adjugate over the determinant); `None` unless positive definite.
fn damped_inverse(hpp: &[[f64; 3]; 3], lambda: f64) -> Option<[[f64; 3]; 3]> {
    let d = |k: usize| hpp[k][k] * (1.0 + lambda) + 1e-9;
    let (a, b, c) = (d(0), d(1), d(2));
    let (x, y, z) = (hpp[0][1], hpp[0][2], hpp[1][2]);
    // cofactors of the symmetric matrix [[a x y] [x b z] [y z c]]
    let c00 = b * c - z * z;
    let c01 = y * z - x * c;
    let c02 = x * z - b * y;
    let det = a * c00 + x * c01 + y * c02;
    // Sylvester's criterion: leading minors positive
    if !(a > 0.0 && a * b - x * x > 0.0 && det > 1e-18 * (a * b * c).abs()) {
        return None;
    }
    let c11 = a * c - y * y;
    let c12 = x * y - a * z;
    let c22 = a * b - x * x;
    let i = 1.0 / det;
    let inv = [
        [c00 * i, c01 * i, c02 * i],
        [c01 * i, c11 * i, c12 * i],
        [c02 * i, c12 * i, c22 * i],
    ];
    inv.iter().flatten().all(|v| v.is_finite()).then_some(inv)
}

fn mat3_vec(m: &[[f64; 3]; 3], v: &[f64; 3]) -> [f64; 3] {
    [
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    ]
}

/// The point step `dp = Hpp^-1 (-bp - Hpc dxc)` for the camera step `dxc`.
fn point_step(b: &PointBlock, hinv: &[[f64; 3]; 3], dxc: &[f64; NC]) -> Vec3 {
    let mut rhs = [-b.bp[0], -b.bp[1], -b.bp[2]];
    for (fs, hcp) in b.hcp.iter() {
        for a in 0..6 {
            let d = dxc.get(6 * fs + a).copied().unwrap_or(0.0);
            for (c, r) in rhs.iter_mut().enumerate() {
                *r -= hcp[a][c] * d;
            }
        }
    }
    let x = mat3_vec(hinv, &rhs);
    Vec3::new(x[0], x[1], x[2])
}

/// Refine `poses` (`T_cam_world`, the first `settings.fixed` held) and the
/// points of `structure` together; `scratch` (at least one slot per point)
/// holds the stepped points while a step is tried. Points with fewer than
/// two usable observations keep their value. Returns `None`, changing
/// nothing, when the window is empty, too large, the scratch too short, or
/// the system is degenerate on the first step.
pub fn bundle_adjust<S: BaStructure>(
    cam: &Camera,
    poses: &mut [Se3],
    structure: &mut S,
    settings: &BaSettings,
    scratch: &mut [Vec3],
) -> Option<BaSummary> {
    let n = poses.len();
    let fixed = settings.fixed.max(1);
    if n > BA_MAX_POSES
        || n <= fixed
        || n - fixed > BA_MAX_FREE
        || scratch.len() < structure.points()
    {
        return None;
    }
    let (k, cut) = (settings.huber_px, settings.cut_px.max(settings.huber_px));
    let mut obs: HVec<(usize, Vec2), MAX_OBS> = HVec::new();
    let total_cost = |poses: &[Se3], st: &S, obs: &mut HVec<(usize, Vec2), MAX_OBS>| {
        let mut c = 0.0;
        for i in 0..st.points() {
            obs.clear();
            st.observations(i, obs);
            c += point_cost(cam, poses, &st.point(i), obs, k, cut);
        }
        c
    };
    let cost_before = total_cost(poses, structure, &mut obs);
    let mut cost = cost_before;
    let mut steps = 0u32;
    let mut points = 0usize;
    let mut lambda = 1e-4;
    let free = n - fixed;
    for it in 0..settings.iterations {
        let mut accepted = false;
        for _ in 0..6 {
            // reduced system S dxc = -g_c + sum Hcp Hpp^-1 bp
            let mut h = [[0.0f64; NC]; NC];
            let mut g = [0.0f64; NC];
            let mut used_points = 0usize;
            for i in 0..structure.points() {
                obs.clear();
                structure.observations(i, &mut obs);
                let p = structure.point(i);
                let b = linearise(cam, poses, fixed, &p, &obs, k, cut, Some((&mut h, &mut g)));
                if b.used < 2 {
                    continue;
                }
                let Some(hinv) = damped_inverse(&b.hpp, lambda) else {
                    continue;
                };
                used_points += 1;
                let hb = mat3_vec(&hinv, &b.bp);
                for (si, hi) in b.hcp.iter() {
                    // hi * Hpp^-1 (6x3)
                    let mut hm = [[0.0f64; 3]; 6];
                    for a in 0..6 {
                        for c in 0..3 {
                            hm[a][c] = hi[a][0] * hinv[0][c]
                                + hi[a][1] * hinv[1][c]
                                + hi[a][2] * hinv[2][c];
                        }
                        let ia = 6 * si + a;
                        if let Some(v) = g.get_mut(ia) {
                            *v -= hi[a][0] * hb[0] + hi[a][1] * hb[1] + hi[a][2] * hb[2];
                        }
                    }
                    for (sj, hj) in b.hcp.iter() {
                        for a in 0..6 {
                            for c in 0..6 {
                                let (ia, ic) = (6 * si + a, 6 * sj + c);
                                if ia < NC && ic < NC {
                                    h[ia][ic] -= hm[a][0] * hj[c][0]
                                        + hm[a][1] * hj[c][1]
                                        + hm[a][2] * hj[c][2];
                                }
                            }
                        }
                    }
                }
            }
            if it == 0 && used_points < 3 {
                return None;
            }
            points = used_points;
            // damp the diagonal of the reduced camera system (the points'
            // blocks were damped before the elimination); slots beyond the
            // window are identity
            for (a, row) in h.iter_mut().enumerate() {
                if a >= 6 * free {
                    row[a] = 1.0;
                } else {
                    row[a] = row[a] * (1.0 + lambda) + 1e-9;
                }
            }
            for v in g.iter_mut().skip(6 * free) {
                *v = 0.0;
            }
            let neg_g = g.map(|v| -v);
            let Some(dxc) = solve_spd(&h, &neg_g) else {
                lambda *= 10.0;
                continue;
            };
            let mut cand: [Se3; BA_MAX_POSES] = [Se3::identity(); BA_MAX_POSES];
            for (s, c) in cand.iter_mut().enumerate().take(n) {
                *c = poses[s];
                if s >= fixed {
                    let o = 6 * (s - fixed);
                    let xi = Vec6::from_column_slice(&dxc[o..o + 6]);
                    *c = Se3::exp(&xi) * poses[s];
                }
            }
            // the candidate's cost, each point stepped on the fly and kept
            // in `scratch` for the accepted step
            let mut c_new = 0.0;
            for i in 0..structure.points() {
                obs.clear();
                structure.observations(i, &mut obs);
                let p = structure.point(i);
                let b = linearise(cam, poses, fixed, &p, &obs, k, cut, None);
                let q = match (b.used >= 2, damped_inverse(&b.hpp, lambda)) {
                    (true, Some(hinv)) => p + point_step(&b, &hinv, &dxc),
                    _ => p,
                };
                c_new += point_cost(cam, &cand[..n], &q, &obs, k, cut);
                if let Some(slot) = scratch.get_mut(i) {
                    *slot = q;
                }
            }
            if !(c_new <= cost) {
                lambda *= 10.0;
                continue;
            }
            for (i, q) in scratch.iter().enumerate().take(structure.points()) {
                if q.iter().all(|v| v.is_finite()) {
                    structure.set_point(i, *q);
                }
            }
            poses.copy_from_slice(&cand[..n]);
            let step2: f64 = dxc.iter().map(|v| v * v).sum();
            // converged: the step no longer lowers the cost measurably
            let done = step2 < 1e-18 || cost - c_new <= 1e-4 * cost;
            cost = c_new;
            steps += 1;
            lambda = (lambda * 0.1).max(1e-7);
            accepted = true;
            if done {
                return Some(BaSummary {
                    cost_before,
                    cost_after: cost,
                    steps,
                    points,
                });
            }
            break;
        }
        if !accepted {
            break;
        }
    }
    Some(BaSummary {
        cost_before,
        cost_after: cost,
        steps,
        points,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::So3;
    use crate::rng::Rng;

    struct Pts {
        p: std::vec::Vec<Vec3>,
        obs: std::vec::Vec<std::vec::Vec<(usize, Vec2)>>,
    }

    impl BaStructure for Pts {
        fn points(&self) -> usize {
            self.p.len()
        }
        fn point(&self, i: usize) -> Vec3 {
            self.p[i]
        }
        fn set_point(&mut self, i: usize, p: Vec3) {
            self.p[i] = p;
        }
        fn observations(&self, i: usize, out: &mut HVec<(usize, Vec2), MAX_OBS>) {
            for o in &self.obs[i] {
                let _ = out.push(*o);
            }
        }
    }

    /// Five poses driving forward 1 m a frame past 150 points, the truth
    /// and an estimate with pose and point errors.
    fn scene(rng: &mut Rng) -> (Camera, std::vec::Vec<Se3>, Pts, Pts, std::vec::Vec<Se3>) {
        let cam = Camera::pinhole(640, 480, 600.0, 600.0, 320.0, 240.0);
        let truth: std::vec::Vec<Se3> = (0..5)
            .map(|k| {
                let t_w_c = Se3::new(
                    So3::exp(&Vec3::new(0.0, 0.02 * k as f64, 0.0)),
                    Vec3::new(0.05 * k as f64, 0.0, k as f64),
                );
                t_w_c.inverse()
            })
            .collect();
        let mut p = std::vec::Vec::new();
        let mut obs = std::vec::Vec::new();
        while p.len() < 150 {
            let x = Vec3::new(
                rng.uniform_range(-8.0, 8.0),
                rng.uniform_range(-3.0, 3.0),
                rng.uniform_range(8.0, 30.0),
            );
            let o: std::vec::Vec<(usize, Vec2)> = truth
                .iter()
                .enumerate()
                .filter_map(|(s, t)| {
                    let q = cam.project(&t.transform(&x))?;
                    cam.is_in_image(&q, 0.0).then_some((s, q))
                })
                .collect();
            if o.len() >= 3 {
                p.push(x);
                // the newest observations, as a landmark keeps them
                obs.push(o[o.len().saturating_sub(MAX_OBS)..].to_vec());
            }
        }
        let truth_pts = Pts {
            p: p.clone(),
            obs: obs.clone(),
        };
        let est_p = p
            .iter()
            .map(|x| x * (1.0 + rng.uniform_range(-0.08, 0.08)))
            .collect();
        let est = Pts { p: est_p, obs };
        let mut poses = truth.clone();
        for t in poses.iter_mut().skip(3) {
            let d = Vec6::new(
                rng.uniform_range(-0.05, 0.05),
                rng.uniform_range(-0.05, 0.05),
                rng.uniform_range(-0.1, 0.1),
                rng.uniform_range(-0.005, 0.005),
                rng.uniform_range(-0.005, 0.005),
                rng.uniform_range(-0.005, 0.005),
            );
            *t = Se3::exp(&d) * *t;
        }
        (cam, truth, truth_pts, est, poses)
    }

    fn rms(cam: &Camera, poses: &[Se3], s: &Pts) -> f64 {
        let (mut e, mut n) = (0.0, 0usize);
        for i in 0..s.points() {
            for (k, uv) in &s.obs[i] {
                if let Some(q) = cam.project(&poses[*k].transform(&s.p[i])) {
                    e += (uv - q).norm_squared();
                    n += 1;
                }
            }
        }
        libm::sqrt(e / n.max(1) as f64)
    }

    #[test]
    fn refines_poses_and_points_to_the_observations() {
        let mut rng = Rng::new(7);
        let (cam, truth, truth_pts, mut est, mut poses) = scene(&mut rng);
        assert!(rms(&cam, &truth, &truth_pts) < 1e-9);
        let before = rms(&cam, &poses, &est);
        assert!(before > 1.0, "{before}");
        let s = BaSettings {
            iterations: 30,
            huber_px: 1.5,
            cut_px: 1e9,
            fixed: 3,
        };
        let sum = bundle_adjust(&cam, &mut poses, &mut est, &s, &mut [Vec3::zeros(); 200]).unwrap();
        let after = rms(&cam, &poses, &est);
        assert!(after < 0.05, "rms {before} -> {after}, {sum:?}");
        assert!(sum.cost_after < 1e-3 * sum.cost_before);
        assert_eq!(sum.points, 150);
        // with three poses held the gauge (and the scale) is fixed: the
        // truth is recovered
        for (a, b) in poses.iter().zip(truth.iter()) {
            let d = (a.inverse().translation - b.inverse().translation).norm();
            assert!(d < 0.01, "{d} {sum:?}");
        }
    }

    #[test]
    fn an_outlier_does_not_move_the_window_and_the_run_is_deterministic() {
        let mut rng = Rng::new(11);
        let (cam, truth, _, mut est, mut poses) = scene(&mut rng);
        // one gross mismatch
        est.obs[3][1].1 += Vec2::new(80.0, -60.0);
        let s = BaSettings {
            iterations: 10,
            huber_px: 1.5,
            cut_px: 5.0,
            fixed: 3,
        };
        let mut est2 = Pts {
            p: est.p.clone(),
            obs: est.obs.clone(),
        };
        let mut poses2 = poses.clone();
        let a = bundle_adjust(&cam, &mut poses, &mut est, &s, &mut [Vec3::zeros(); 200]).unwrap();
        let b = bundle_adjust(&cam, &mut poses2, &mut est2, &s, &mut [Vec3::zeros(); 200]).unwrap();
        assert_eq!(a, b);
        assert_eq!(est.p, est2.p);
        for (p, t) in poses.iter().zip(truth.iter()) {
            let d = (p.inverse().translation - t.inverse().translation).norm();
            assert!(d < 0.05, "{d}");
        }
    }

    #[test]
    fn refuses_windows_it_cannot_hold() {
        let mut rng = Rng::new(3);
        let (cam, _, _, mut est, poses) = scene(&mut rng);
        let s = BaSettings {
            iterations: 3,
            huber_px: 1.5,
            cut_px: 5.0,
            fixed: 1,
        };
        let mut one = [poses[0]];
        assert!(bundle_adjust(&cam, &mut one, &mut est, &s, &mut [Vec3::zeros(); 200]).is_none());
        let mut six = [poses[0]; 6];
        assert!(bundle_adjust(&cam, &mut six, &mut est, &s, &mut [Vec3::zeros(); 200]).is_none());
    }
}
