//! Gauss-Newton refinement: motion-only pose optimisation with a robust
//! (Huber) reprojection cost, and structure-only point refinement.

use crate::camera::Camera;
use crate::geometry::{Se3, Vec2, Vec3, Vec6};
use crate::linalg::{accumulate, solve_spd, symmetrize};

/// Huber cost and IRLS weight of a residual of norm `r` for threshold `k`
/// (shared by the pose optimisation and the window bundle adjustment).
#[inline]
pub(crate) fn huber(r: f64, k: f64) -> (f64, f64) {
    if r <= k {
        (0.5 * r * r, 1.0)
    } else {
        (k * (r - 0.5 * k), k / r)
    }
}

/// Robust cost of the pose `t_c_w` over the correspondences.
fn pose_cost(cam: &Camera, t_c_w: &Se3, points: &[Vec3], pixels: &[Vec2], k: f64, cut: f64) -> f64 {
    let mut cost = 0.0;
    for (p, uv) in points.iter().zip(pixels.iter()) {
        let r = match cam.project(&t_c_w.transform(p)) {
            Some(q) => (uv - q).norm(),
            None => cut,
        };
        cost += huber(r.min(cut), k).0;
    }
    cost
}

/// Motion-only optimisation of `T_cam_world` minimising the Huber cost of the
/// reprojection errors of world `points` observed at `pixels`, then the same
/// with residuals above `outlier_px` switched off (Huber alone stays biased by
/// gross outliers). Returns `None` when the system is degenerate (fewer than 3
/// usable points) or non-finite.
pub fn optimize_pose(
    cam: &Camera,
    t_c_w: &Se3,
    points: &[Vec3],
    pixels: &[Vec2],
    huber_px: f64,
    outlier_px: f64,
    iterations: u32,
) -> Option<Se3> {
    two_passes::<6, FullPose>(cam, t_c_w, points, pixels, huber_px, outlier_px, iterations)
}

/// The two passes of [`optimize_pose`] and [`optimize_rotation`]: Huber
/// over every residual, then again with those above `outlier_px` off.
fn two_passes<const N: usize, B: PoseBlock<N>>(
    cam: &Camera,
    t_c_w: &Se3,
    points: &[Vec3],
    pixels: &[Vec2],
    huber_px: f64,
    outlier_px: f64,
    iterations: u32,
) -> Option<Se3> {
    let t = lm_pass::<N, B>(
        cam,
        t_c_w,
        points,
        pixels,
        huber_px,
        f64::INFINITY,
        iterations,
    )?;
    let cut = outlier_px.max(huber_px);
    lm_pass::<N, B>(cam, &t, points, pixels, huber_px, cut, iterations)
}

/// The parameter block a Levenberg-Marquardt pass optimises: the
/// left perturbation `exp(xi) * T_cam_world` restricted to `N` of its six
/// coordinates. One loop serves the full pose and the rotation alone.
trait PoseBlock<const N: usize> {
    /// Jacobian row of one residual coordinate with respect to the block,
    /// given that row `(a, b, c)` of the projection Jacobian at the camera
    /// point `pc`.
    fn row(a: f64, b: f64, c: f64, pc: &Vec3) -> [f64; N];
    /// The twist (translation, rotation) of a step of the block.
    fn twist(dx: &[f64; N]) -> Vec6;
}

/// The full pose: translation and rotation.
struct FullPose;

impl PoseBlock<6> for FullPose {
    #[inline]
    fn row(a: f64, b: f64, c: f64, pc: &Vec3) -> [f64; 6] {
        // d(pc)/d(xi) = [I | -hat(pc)] for the left perturbation exp(xi) * T
        [
            -a,
            -b,
            -c,
            -(b * -pc.z + c * pc.y),
            -(a * pc.z + c * -pc.x),
            -(a * -pc.y + b * pc.x),
        ]
    }
    #[inline]
    fn twist(dx: &[f64; 6]) -> Vec6 {
        Vec6::from_column_slice(dx)
    }
}

/// Jacobian (with respect to the left perturbation `exp(xi) * T_cam_world`,
/// translation first) of one residual coordinate `uv - project(pc)`, given
/// row `(a, b, c)` of the projection Jacobian at the camera point `pc`:
/// the pose block of the windowed bundle adjustment.
#[inline]
pub fn pose_jacobian_row(a: f64, b: f64, c: f64, pc: &Vec3) -> [f64; 6] {
    FullPose::row(a, b, c, pc)
}

/// The rotation about the camera centre.
struct RotationOnly;

impl PoseBlock<3> for RotationOnly {
    #[inline]
    fn row(a: f64, b: f64, c: f64, pc: &Vec3) -> [f64; 3] {
        // d(pc)/d(w) = -hat(pc) for the left rotation exp(w) * T
        [
            -(b * -pc.z + c * pc.y),
            -(a * pc.z + c * -pc.x),
            -(a * -pc.y + b * pc.x),
        ]
    }
    #[inline]
    fn twist(dw: &[f64; 3]) -> Vec6 {
        Vec6::new(0.0, 0.0, 0.0, dw[0], dw[1], dw[2])
    }
}

/// One robust Levenberg-Marquardt pass over the block `B` of the pose:
/// residuals above `cut` switched off, the diagonal damped until the step
/// lowers the cost. `None` when fewer than 3 points are usable or the
/// system is singular or non-finite.
fn lm_pass<const N: usize, B: PoseBlock<N>>(
    cam: &Camera,
    t_c_w: &Se3,
    points: &[Vec3],
    pixels: &[Vec2],
    huber_px: f64,
    cut: f64,
    iterations: u32,
) -> Option<Se3> {
    let mut t = *t_c_w;
    let mut cost = pose_cost(cam, &t, points, pixels, huber_px, cut);
    for _ in 0..iterations {
        let mut h = [[0.0f64; N]; N];
        let mut g = [0.0f64; N];
        let mut used = 0usize;
        for (p, uv) in points.iter().zip(pixels.iter()) {
            let pc = t.transform(p);
            let Some((q, jp)) = cam.project_with_jacobian(&pc) else {
                continue;
            };
            let r = uv - q;
            let rn = r.norm();
            if rn > cut {
                continue;
            }
            let w = huber(rn, huber_px).1;
            for row in 0..2 {
                let j = B::row(jp[(row, 0)], jp[(row, 1)], jp[(row, 2)], &pc);
                accumulate(&mut h, &mut g, &j, r[row], w);
            }
            used += 1;
        }
        if used < 3 {
            return None;
        }
        symmetrize(&mut h);
        let neg_g = g.map(|v| -v);
        // Levenberg-Marquardt: damp the diagonal until the step lowers the cost
        let mut accepted = None;
        let mut lambda = 1e-4;
        for _ in 0..6 {
            let mut hd = h;
            for (k, row) in hd.iter_mut().enumerate() {
                row[k] *= 1.0 + lambda;
            }
            let dx = solve_spd(&hd, &neg_g)?;
            let xi = B::twist(&dx);
            let cand = Se3::exp(&xi) * t;
            let c_new = pose_cost(cam, &cand, points, pixels, huber_px, cut);
            if c_new <= cost {
                accepted = Some((cand, c_new, xi));
                break;
            }
            lambda *= 10.0;
        }
        let Some((cand, c_new, xi)) = accepted else {
            break;
        };
        t = cand;
        cost = c_new;
        if xi.norm_squared() < 1e-18 {
            break;
        }
    }
    t.is_finite().then_some(t)
}

/// Rotation-only optimisation of `T_cam_world` about the camera centre (the
/// centre stays where `t_c_w` puts it), same robust cost and two passes as
/// [`optimize_pose`]. Under rotation-dominant motion the points' depths
/// barely matter, so points with only a depth prior still fix the rotation.
pub fn optimize_rotation(
    cam: &Camera,
    t_c_w: &Se3,
    points: &[Vec3],
    pixels: &[Vec2],
    huber_px: f64,
    outlier_px: f64,
    iterations: u32,
) -> Option<Se3> {
    two_passes::<3, RotationOnly>(cam, t_c_w, points, pixels, huber_px, outlier_px, iterations)
}

/// Reprojection error (pixels) of world point `p` seen at `uv` from `t_c_w`.
pub fn reprojection_error(cam: &Camera, t_c_w: &Se3, p: &Vec3, uv: &Vec2) -> Option<f64> {
    cam.project(&t_c_w.transform(p)).map(|q| (uv - q).norm())
}

/// Structure-only refinement of a world point from its observations
/// `(T_cam_world, pixel)`. `None` when degenerate (the point keeps its value).
pub fn refine_point(
    cam: &Camera,
    obs: &[(Se3, Vec2)],
    point: &Vec3,
    iterations: u32,
) -> Option<Vec3> {
    if obs.len() < 2 {
        return None;
    }
    let cost = |p: &Vec3| -> f64 {
        obs.iter()
            .map(|(t, uv)| match cam.project(&t.transform(p)) {
                Some(q) => (uv - q).norm_squared(),
                None => 1e6,
            })
            .sum()
    };
    let mut p = *point;
    let mut c = cost(&p);
    for _ in 0..iterations {
        let mut h = [[0.0f64; 3]; 3];
        let mut g = [0.0f64; 3];
        for (t, uv) in obs {
            let pc = t.transform(&p);
            let (q, jp) = cam.project_with_jacobian(&pc)?;
            let r = uv - q;
            let jr = jp * t.rotation.matrix();
            for row in 0..2 {
                let j = [-jr[(row, 0)], -jr[(row, 1)], -jr[(row, 2)]];
                accumulate(&mut h, &mut g, &j, r[row], 1.0);
            }
        }
        symmetrize(&mut h);
        let dx = solve_spd(&h, &g.map(|v| -v))?;
        let cand = p + Vec3::new(dx[0], dx[1], dx[2]);
        let cn = cost(&cand);
        if !(cn <= c) {
            break;
        }
        p = cand;
        c = cn;
        if dx.iter().map(|v| v * v).sum::<f64>() < 1e-20 {
            break;
        }
    }
    p.iter().all(|v| v.is_finite()).then_some(p)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::So3;

    fn scene() -> (Camera, std::vec::Vec<Vec3>) {
        let cam = Camera::pinhole(640, 480, 400.0, 400.0, 320.0, 240.0);
        let mut pts = std::vec::Vec::new();
        let mut s = 12345u32;
        for _ in 0..80 {
            let mut r = || {
                s ^= s << 13;
                s ^= s >> 17;
                s ^= s << 5;
                (s as f64 / u32::MAX as f64) - 0.5
            };
            pts.push(Vec3::new(3.0 * r(), 2.0 * r(), 4.0 + 2.0 * r()));
        }
        (cam, pts)
    }

    /// The pose `(rotation vector, translation)` and the exact pixels of
    /// `pts` seen from it.
    fn observed(
        cam: &Camera,
        pts: &[Vec3],
        rot: [f64; 3],
        trans: [f64; 3],
    ) -> (Se3, std::vec::Vec<Vec2>) {
        let truth = Se3::new(So3::exp(&Vec3::from(rot)), Vec3::from(trans));
        let px = pts
            .iter()
            .map(|p| cam.project(&truth.transform(p)).unwrap())
            .collect();
        (truth, px)
    }

    #[test]
    fn pose_optimisation_recovers_pose_despite_outliers() {
        let (cam, pts) = scene();
        let (truth, mut px) = observed(&cam, &pts, [0.02, -0.05, 0.01], [0.1, -0.05, 0.2]);
        for k in 0..8 {
            px[k * 9] += Vec2::new(25.0, -30.0);
        }
        let init = Se3::identity();
        let est = optimize_pose(&cam, &init, &pts, &px, 1.5, 3.0, 30).unwrap();
        let err = (est.inverse() * truth).log();
        assert!(err.norm() < 1e-6, "{err:?}");
        // outliers are clearly separable
        let bad = reprojection_error(&cam, &est, &pts[0], &px[0]).unwrap();
        let good = reprojection_error(&cam, &est, &pts[1], &px[1]).unwrap();
        assert!(bad > 20.0 && good < 0.05, "{bad} {good}");
        assert!(optimize_pose(&cam, &init, &pts[..2], &px[..2], 1.5, 3.0, 5).is_none());
    }

    const FORMER_SIX_DOF_LOOP: u64 = 0x10b7_159f_0af1_9e70;

    #[test]
    fn generic_loop_is_bit_identical_to_the_six_dof_loop() {
        let (cam, pts) = scene();
        let (truth, mut px) = observed(&cam, &pts, [0.03, -0.04, 0.02], [0.15, -0.08, 0.25]);
        // sub-pixel noise, a few gross outliers, then starts near and far
        for (k, q) in px.iter_mut().enumerate() {
            let s = (k as f64 * 0.7).sin();
            *q += Vec2::new(0.4 * s, -0.3 * (k as f64 * 1.3).cos());
            if k % 11 == 0 {
                *q += Vec2::new(18.0, -22.0 * s);
            }
        }
        let starts = [
            Se3::identity(),
            Se3::new(
                So3::exp(&Vec3::new(0.0, 0.1, 0.0)),
                Vec3::new(0.3, 0.0, 0.0),
            ),
            truth,
        ];
        // FNV-1a over the bits of the 12 results (None hashes as a marker)
        let mut hash = 0xcbf2_9ce4_8422_2325u64;
        let mut eat = |v: u64| {
            for byte in v.to_le_bytes() {
                hash = (hash ^ u64::from(byte)).wrapping_mul(0x0100_0000_01b3);
            }
        };
        let mut solved = 0;
        for start in starts.iter() {
            for (cut, iters) in [(f64::INFINITY, 10), (5.0, 10), (3.0, 2), (1.0, 30)] {
                match lm_pass::<6, FullPose>(&cam, start, &pts, &px, 1.5, cut, iters) {
                    Some(t) => {
                        solved += 1;
                        t.to_array7().iter().for_each(|v| eat(v.to_bits()));
                    }
                    None => eat(u64::MAX),
                }
            }
        }
        // not vacuous: at least every start with the wide cuts converges
        assert!(solved >= 6, "{solved}");
        // the fingerprint of the former dedicated 6-DoF loop on the same
        // 12 cases (recorded when the loops were merged; a change of the
        // full-pose results shows here)
        assert_eq!(hash, FORMER_SIX_DOF_LOOP, "{hash:#018x}");
        // degenerate input: gives up
        assert!(lm_pass::<6, FullPose>(&cam, &truth, &pts[..2], &px[..2], 1.5, 5.0, 5).is_none());
    }

    #[test]
    fn rotation_only_recovers_a_rotation_about_the_centre() {
        let (cam, pts) = scene();
        let centre = Se3::new(So3::identity(), Vec3::new(0.1, 0.0, -0.2));
        let turn = Se3::new(So3::exp(&Vec3::new(0.02, 0.06, -0.01)), Vec3::zeros());
        let truth = turn * centre;
        let px: std::vec::Vec<Vec2> = pts
            .iter()
            .map(|p| cam.project(&truth.transform(p)).unwrap())
            .collect();
        let est = optimize_rotation(&cam, &centre, &pts, &px, 1.5, 3.0, 20).unwrap();
        let err = (est.inverse() * truth).log();
        assert!(err.norm() < 1e-6, "{err:?}");
        // the camera centre stays where the start put it
        let c_est = est.inverse().translation;
        let c0 = centre.inverse().translation;
        assert!((c_est - c0).norm() < 1e-9);
    }

    #[test]
    fn point_refinement_converges() {
        let (cam, _) = scene();
        let p = Vec3::new(0.3, -0.2, 3.0);
        let poses = [
            Se3::identity(),
            Se3::new(
                So3::exp(&Vec3::new(0.0, 0.03, 0.0)),
                Vec3::new(-0.3, 0.0, 0.0),
            ),
            Se3::new(So3::identity(), Vec3::new(0.2, 0.1, 0.0)),
        ];
        let obs: std::vec::Vec<(Se3, Vec2)> = poses
            .iter()
            .map(|t| (*t, cam.project(&t.transform(&p)).unwrap()))
            .collect();
        let r = refine_point(&cam, &obs, &Vec3::new(0.25, -0.1, 3.6), 10).unwrap();
        assert!((r - p).norm() < 1e-6, "{r:?}");
        assert!(refine_point(&cam, &obs[..1], &p, 10).is_none());
    }
}
