//! Sparse image alignment (SVO's first tracking step): the relative pose of
//! the current frame from direct photometric alignment of small patches
//! around features of known depth in the previous frame.
//!
//! Inverse-compositional Gauss-Newton on SE(3), coarse to fine over the
//! pyramid. Each feature contributes a `SIDE x SIDE` patch around its pixel
//! in the previous frame, back-projected at its depth; the whole patch moves
//! with the feature's centre (the patch is small, so its own perspective
//! warp is negligible). Residuals are mean-free per patch, as in the KLT of
//! [`crate::patch`], so a brightness change between frames does not bias the
//! pose.
//!
//! Why before KLT: the constant-velocity prior is pixels (tens, at 10 Hz on
//! a car) off whenever the motion changes; KLT started that far off falls
//! into wrong minima or loses the feature. One joint alignment of all patches
//! is far better conditioned than each feature alone, and it uses the map's
//! depths, so its pose predicts every feature to within a pixel or two.
//!
//! Nothing is stored between calls and nothing large lives on the stack: the
//! reference patches are re-sampled at every iteration (cheap at 4x4), and the
//! normal equations are summed per feature as `A^T G A`, with `A` the 2x6
//! pixel Jacobian of the feature and `G` the 2x2 sum of its patch's gradient
//! outer products.

use crate::camera::Camera;
use crate::geometry::{Se3, Vec2, Vec3, Vec6};
use crate::linalg::{solve_spd, symmetrize};
use crate::pyramid::{to_level, Level, LEVELS};

/// Patch side in samples (at each level).
pub const SIDE: usize = 4;
/// Samples of one patch.
const N: usize = SIDE * SIDE;
/// Offset of the first sample from the centre: samples at `centre - 1.5 + i`
/// (symmetric about the feature's pixel, so the patch's own centre is it).
const FIRST: f32 = -1.5;
/// Huber threshold of the per-sample intensity residual (grey levels):
/// occlusions and specular changes give residuals of tens, noise a few.
const HUBER_GREY: f32 = 10.0;
/// Fewest usable patches for a level to be aligned at all: below this the
/// six pose parameters are poorly fixed by the photometry.
pub const MIN_PATCHES: usize = 10;
/// Convergence: squared norm of the twist update below this.
const MIN_UPDATE_SQ: f64 = 1e-12;

/// Settings of one alignment.
#[derive(Clone, Copy, Debug)]
pub struct AlignSettings {
    /// Coarsest pyramid level aligned (`< LEVELS`).
    pub top_level: usize,
    /// Finest pyramid level aligned (`<= top_level`).
    pub bottom_level: usize,
    /// Gauss-Newton iterations per level.
    pub max_iterations: u32,
}

/// What an alignment found.
#[derive(Clone, Copy, Debug)]
pub struct Aligned {
    /// `T_cur_ref`: the current camera from the reference camera.
    pub t_cur_ref: Se3,
    /// Patches used at the finest aligned level.
    pub patches: usize,
    /// Mean absolute residual per sample at the finest aligned level
    /// (grey levels).
    pub residual: f32,
}

/// Sum of one level's normal equations and cost at a pose.
struct System {
    h: [[f64; 6]; 6],
    g: [f64; 6],
    cost: f64,
    abs: f64,
    patches: usize,
}

impl System {
    /// Cost per patch (the patch set changes as patches leave the image).
    fn mean_cost(&self) -> f64 {
        self.cost / self.patches.max(1) as f64
    }
}

/// The mean-free reference patch of level `l` centred at `(x, y)` (level
/// pixels) with its mean-free gradients; `None` at the border.
fn reference(level: &Level, x: f32, y: f32) -> Option<([f32; N], [f32; N], [f32; N])> {
    let (mut r, mut gx, mut gy) = ([0.0f32; N], [0.0f32; N], [0.0f32; N]);
    for j in 0..SIDE {
        for i in 0..SIDE {
            let (u, v) = (x + FIRST + i as f32, y + FIRST + j as f32);
            let (c, dx, dy) = level.sample_with_gradient(u, v)?;
            let k = j * SIDE + i;
            r[k] = c;
            gx[k] = dx;
            gy[k] = dy;
        }
    }
    mean_free(&mut r);
    mean_free(&mut gx);
    mean_free(&mut gy);
    Some((r, gx, gy))
}

fn mean_free(v: &mut [f32; N]) {
    let m = v.iter().sum::<f32>() / N as f32;
    for x in v.iter_mut() {
        *x -= m;
    }
}

/// The current frame's mean-free patch centred at `(x, y)` of `level`.
fn current(level: &Level, x: f32, y: f32) -> Option<[f32; N]> {
    let mut c = [0.0f32; N];
    for j in 0..SIDE {
        for i in 0..SIDE {
            c[j * SIDE + i] = level.sample(x + FIRST + i as f32, y + FIRST + j as f32)?;
        }
    }
    mean_free(&mut c);
    Some(c)
}

/// `d(level pixel)/d(xi)` of the reference point `p` under the perturbation
/// `exp(xi) * p` (twist `[rho, phi]`), as two rows.
fn pixel_jacobian(cam: &Camera, p: &Vec3, scale: f64) -> Option<[[f64; 6]; 2]> {
    let (_, jp) = cam.project_with_jacobian(p)?;
    let mut a = [[0.0f64; 6]; 2];
    for (row, out) in a.iter_mut().enumerate() {
        let (x, y, z) = (jp[(row, 0)], jp[(row, 1)], jp[(row, 2)]);
        // (x y z) * [I | -hat(p)]
        *out = [
            x,
            y,
            z,
            -y * p.z + z * p.y,
            x * p.z - z * p.x,
            -x * p.y + y * p.x,
        ]
        .map(|v| v * scale);
    }
    Some(a)
}

/// Linearise level `l` at `t_cur_ref`: the inverse-compositional normal
/// equations (Jacobians at the reference) and the robust cost.
#[allow(clippy::too_many_arguments)]
fn linearise(
    cam: &Camera,
    prev: &Level,
    cur: &Level,
    l: usize,
    t_cur_ref: &Se3,
    pts_ref: &[Vec3],
    pxs_ref: &[Vec2],
) -> System {
    let scale = 1.0 / (1u32 << l) as f64;
    let mut s = System {
        h: [[0.0; 6]; 6],
        g: [0.0; 6],
        cost: 0.0,
        abs: 0.0,
        patches: 0,
    };
    for (p, px) in pts_ref.iter().zip(pxs_ref.iter()) {
        let (rx, ry) = (to_level(px.x as f32, l), to_level(px.y as f32, l));
        let Some((r, gx, gy)) = reference(prev, rx, ry) else {
            continue;
        };
        let Some(uv) = cam.project(&t_cur_ref.transform(p)) else {
            continue;
        };
        let (cx, cy) = (to_level(uv.x as f32, l), to_level(uv.y as f32, l));
        let Some(c) = current(cur, cx, cy) else {
            continue;
        };
        let Some(a) = pixel_jacobian(cam, p, scale) else {
            continue;
        };
        // per patch: G = sum w g g^T, b = sum w g e (image-gradient space)
        let (mut gxx, mut gxy, mut gyy, mut bx, mut by) = (0.0f64, 0.0, 0.0, 0.0, 0.0);
        for k in 0..N {
            let e = c[k] - r[k];
            let ae = e.abs();
            let w = if ae <= HUBER_GREY {
                1.0
            } else {
                HUBER_GREY / ae
            };
            s.cost += if ae <= HUBER_GREY {
                0.5 * (e * e) as f64
            } else {
                (HUBER_GREY * (ae - 0.5 * HUBER_GREY)) as f64
            };
            s.abs += ae as f64;
            let (w, e, x, y) = (w as f64, e as f64, gx[k] as f64, gy[k] as f64);
            gxx += w * x * x;
            gxy += w * x * y;
            gyy += w * y * y;
            bx += w * x * e;
            by += w * y * e;
        }
        // H += A^T G A, g += A^T b
        for i in 0..6 {
            let (a0, a1) = (a[0][i], a[1][i]);
            let (ga0, ga1) = (gxx * a0 + gxy * a1, gxy * a0 + gyy * a1);
            s.g[i] += a0 * bx + a1 * by;
            for j in 0..=i {
                s.h[i][j] += ga0 * a[0][j] + ga1 * a[1][j];
            }
        }
        s.patches += 1;
    }
    symmetrize(&mut s.h);
    s
}

/// Align the current frame to the reference frame: `pts_ref` are points in
/// the reference camera's frame, seen at `pxs_ref` (level-0 pixels) in
/// `prev`; `start` is the initial `T_cur_ref` (the motion prior).
///
/// Per level, Gauss-Newton steps `T <- T * exp(xi)^-1` while the mean cost
/// per patch does not rise (a rising step is undone and ends the level).
/// Levels with fewer than [`MIN_PATCHES`] usable patches are skipped.
/// `None` when no level could be aligned or the result is not finite; also
/// when, at the finest level, the aligned pose explains the patches worse
/// than `start` does (the alignment converged to a wrong minimum).
pub fn align_sparse(
    cam: &Camera,
    prev: &[Level; LEVELS],
    cur: &[Level; LEVELS],
    pts_ref: &[Vec3],
    pxs_ref: &[Vec2],
    start: &Se3,
    s: &AlignSettings,
) -> Option<Aligned> {
    let top = s.top_level.min(LEVELS - 1);
    let bottom = s.bottom_level.min(top);
    let mut t = *start;
    let mut done: Option<(usize, f32)> = None;
    for l in (bottom..=top).rev() {
        let (pl, cl) = (prev.get(l)?, cur.get(l)?);
        let mut sys = linearise(cam, pl, cl, l, &t, pts_ref, pxs_ref);
        if sys.patches < MIN_PATCHES {
            continue;
        }
        for _ in 0..s.max_iterations {
            let neg = sys.g.map(|v| -v);
            // a patch set without texture in some direction leaves H singular
            let Some(dx) = solve_spd(&sys.h, &neg) else {
                break;
            };
            // the IC step: the reference warped by exp(-dx) matches best, so
            // the pose composes with its inverse (sign folded into `neg`)
            let xi = Vec6::from_column_slice(&dx);
            let cand = t * Se3::exp(&xi);
            let next = linearise(cam, pl, cl, l, &cand, pts_ref, pxs_ref);
            if next.patches < MIN_PATCHES || !(next.mean_cost() <= sys.mean_cost()) {
                break;
            }
            t = cand;
            sys = next;
            if xi.norm_squared() < MIN_UPDATE_SQ {
                break;
            }
        }
        let n = sys.patches;
        done = Some((n, (sys.abs / (n * N) as f64) as f32));
        if l == bottom {
            // the prior's cost on the same level: a worse optimum is a wrong one
            let base = linearise(cam, pl, cl, l, start, pts_ref, pxs_ref);
            if base.patches >= MIN_PATCHES && base.mean_cost() < sys.mean_cost() {
                return None;
            }
        }
    }
    let (patches, residual) = done?;
    t.is_finite().then_some(Aligned {
        t_cur_ref: t,
        patches,
        residual,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::So3;
    use crate::image::ImageView;
    use crate::pyramid::{build_pyramid, levels, pyramid_bytes};
    use crate::testscene::{camera, pose, render, ROOM};

    /// Depth (camera z) of the test room seen at pixel `uv` from `t_w_c`.
    fn depth(cam: &Camera, t_w_c: &Se3, uv: &Vec2) -> Option<f64> {
        let d = t_w_c.rotation.act(&Vec3::new(
            (uv.x - cam.cx) / cam.fx,
            (uv.y - cam.cy) / cam.fy,
            1.0,
        ));
        let o = t_w_c.translation;
        ROOM.walls
            .iter()
            .filter_map(|w| {
                let s = (w.at - o[w.axis]) / d[w.axis];
                (d[w.axis].abs() > 1e-12 && s > 1e-6).then_some(s)
            })
            .min_by(|a, b| a.total_cmp(b))
    }

    fn pyramid(cam: &Camera, t_w_c: &Se3) -> std::vec::Vec<u8> {
        let (w, h) = (cam.width as usize, cam.height as usize);
        let img = render(cam, t_w_c);
        let mut buf = std::vec![0u8; pyramid_bytes(w, h)];
        build_pyramid(&ImageView::new(&img, w, h).unwrap(), &mut buf).unwrap();
        buf
    }

    /// A known relative pose is recovered from a start several pixels off
    /// (3 cm and 1.5 degrees), on a grid of patches of known depth.
    #[test]
    fn recovers_a_perturbed_pose_on_the_test_room() {
        let cam = camera();
        let (w, h) = (cam.width as usize, cam.height as usize);
        let t_w_ref = pose(10, 0.1);
        let t_w_cur = pose(12, 0.1);
        let (bp, bc) = (pyramid(&cam, &t_w_ref), pyramid(&cam, &t_w_cur));
        let (lp, lc) = (levels(&bp, w, h).unwrap(), levels(&bc, w, h).unwrap());
        let (mut pts, mut pxs) = (std::vec::Vec::new(), std::vec::Vec::new());
        for y in (20..h - 20).step_by(16) {
            for x in (20..w - 20).step_by(16) {
                let uv = Vec2::new(x as f64 + 0.3, y as f64 - 0.2);
                let z = depth(&cam, &t_w_ref, &uv).unwrap();
                let n = cam.unproject_normalized(&uv).unwrap();
                pts.push(Vec3::new(n.x * z, n.y * z, z));
                pxs.push(uv);
            }
        }
        let truth = t_w_cur.inverse() * t_w_ref;
        let off = Se3::new(
            So3::exp(&Vec3::new(0.01, -0.02, 0.01)),
            Vec3::new(0.02, -0.01, 0.02),
        );
        let start = off * truth;
        let s = AlignSettings {
            top_level: 3,
            bottom_level: 1,
            max_iterations: 30,
        };
        let a = align_sparse(&cam, &lp, &lc, &pts, &pxs, &start, &s).unwrap();
        let err = |t: &Se3| {
            let d = (*t * truth.inverse()).log();
            (
                Vec3::new(d[0], d[1], d[2]).norm(),
                Vec3::new(d[3], d[4], d[5]).norm().to_degrees(),
            )
        };
        let (e0, r0) = err(&start);
        let (e1, r1) = err(&a.t_cur_ref);
        assert!(a.patches >= 100, "{}", a.patches);
        assert!(
            e1 < 3e-3 && r1 < 0.1,
            "start {e0} m {r0} deg -> {e1} m {r1} deg"
        );
        // and the start was well outside that
        assert!(e0 > 0.02 && r0 > 1.0);
        // too few patches: no alignment
        assert!(align_sparse(&cam, &lp, &lc, &pts[..5], &pxs[..5], &start, &s).is_none());
    }
}
