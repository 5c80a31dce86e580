//! Z-buffered scanline rasteriser for textured quads (pinhole cameras).
//!
//! Pixel centres sit at integer coordinates, as in `vo_core::Camera`. Every
//! covered pixel is shaded from the exact ray-plane intersection of its
//! centre ray (`1/z` and `u/z` are affine in pixel coordinates), so the
//! surface point seen at a pixel is the one `Camera::project` maps there, up
//! to floating-point rounding. Polygons are clipped in the camera frame
//! against the near plane and the (guard-banded) side planes first, so screen
//! coordinates stay small and exact.

use vo_core::{Camera, Se3, Vec3};

use super::scene::{Quad, Scene};
use super::texture::{fixed8, LOG2_SIZE};

/// Nearest depth rendered (metres).
pub const NEAR: f64 = 0.05;
/// Extra pixels outside the image the side clip planes leave.
const GUARD: f64 = 2.0;
/// Most vertices a quad can have after clipping by five planes.
const MAX_VERTS: usize = 9;

/// A radiance and depth buffer of one pinhole view.
#[derive(Clone, Debug, Default)]
pub struct RenderTarget {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Linear radiance per pixel (nominally 0..255 before exposure).
    pub radiance: Vec<f32>,
    /// Camera-frame z of the visible surface; `f32::INFINITY` where none.
    pub depth: Vec<f32>,
    /// Scratch: visible polygons of the current frame.
    polys: Vec<ClippedQuad>,
    /// Scratch: `1/z` of the nearest surface so far (0: none).
    inv_depth: Vec<f32>,
    /// Scratch: index into `shaders` of the nearest surface (`u32::MAX`: none).
    ids: Vec<u32>,
    /// Scratch: per visible quad, its pixel -> texel mapping.
    shaders: Vec<Shader>,
}

impl RenderTarget {
    /// Resize (keeping allocations) for a `width x height` view.
    pub fn resize(&mut self, width: usize, height: usize) {
        self.width = width;
        self.height = height;
        self.radiance.resize(width * height, 0.0);
        self.depth.resize(width * height, f32::INFINITY);
        self.inv_depth.resize(width * height, 0.0);
        self.ids.resize(width * height, u32::MAX);
    }
}

#[derive(Clone, Copy, Debug)]
struct ClippedQuad {
    quad: usize,
    zmin: f64,
    n: usize,
    xs: [f64; MAX_VERTS],
    ys: [f64; MAX_VERTS],
}

/// A convex polygon in the camera frame.
#[derive(Clone, Copy)]
struct Poly {
    n: usize,
    v: [Vec3; MAX_VERTS],
}

impl Poly {
    /// Keep the part where `a . p + b >= 0`.
    fn clip(&self, a: &Vec3, b: f64) -> Poly {
        let mut out = Poly {
            n: 0,
            v: [Vec3::zeros(); MAX_VERTS],
        };
        for k in 0..self.n {
            let p = self.v[k];
            let q = self.v[(k + 1) % self.n];
            let fp = a.dot(&p) + b;
            let fq = a.dot(&q) + b;
            if fp >= 0.0 && out.n < MAX_VERTS {
                out.v[out.n] = p;
                out.n += 1;
            }
            if (fp >= 0.0) != (fq >= 0.0) && out.n < MAX_VERTS {
                let t = fp / (fp - fq);
                out.v[out.n] = p + (q - p) * t;
                out.n += 1;
            }
        }
        out
    }
}

/// Render `scene` seen by the pinhole part of `camera` (distortion ignored)
/// from `t_cam_world` into `target` (resized to the camera).
pub fn render(scene: &Scene, camera: &Camera, t_cam_world: &Se3, target: &mut RenderTarget) {
    let (w, h) = (camera.width as usize, camera.height as usize);
    target.resize(w, h);
    let mut polys = std::mem::take(&mut target.polys);
    polys.clear();
    let (fx, fy, cx, cy) = (camera.fx, camera.fy, camera.cx, camera.cy);
    // side planes through the camera centre, guard band outside the image
    let xmin = (-0.5 - GUARD - cx) / fx;
    let xmax = (w as f64 - 0.5 + GUARD - cx) / fx;
    let ymin = (-0.5 - GUARD - cy) / fy;
    let ymax = (h as f64 - 0.5 + GUARD - cy) / fy;
    let planes = [
        (Vec3::new(0.0, 0.0, 1.0), -NEAR),
        (Vec3::new(1.0, 0.0, -xmin), 0.0),
        (Vec3::new(-1.0, 0.0, xmax), 0.0),
        (Vec3::new(0.0, 1.0, -ymin), 0.0),
        (Vec3::new(0.0, -1.0, ymax), 0.0),
    ];
    for (k, quad) in scene.quads.iter().enumerate() {
        let o = t_cam_world.transform(&quad.origin);
        let n = t_cam_world.rotation.act(&quad.normal);
        let c = n.dot(&o);
        if c.abs() < 1e-12 || (!quad.two_sided && c >= 0.0) {
            continue;
        }
        let eu = t_cam_world.rotation.act(&quad.edge_u);
        let ev = t_cam_world.rotation.act(&quad.edge_v);
        let mut poly = Poly {
            n: 4,
            v: [Vec3::zeros(); MAX_VERTS],
        };
        poly.v[0] = o;
        poly.v[1] = o + eu;
        poly.v[2] = o + eu + ev;
        poly.v[3] = o + ev;
        for (a, b) in &planes {
            poly = poly.clip(a, *b);
            if poly.n < 3 {
                break;
            }
        }
        if poly.n < 3 {
            continue;
        }
        let mut cq = ClippedQuad {
            quad: k,
            zmin: f64::INFINITY,
            n: poly.n,
            xs: [0.0; MAX_VERTS],
            ys: [0.0; MAX_VERTS],
        };
        for i in 0..poly.n {
            let p = poly.v[i];
            cq.xs[i] = fx * p.x / p.z + cx;
            cq.ys[i] = fy * p.y / p.z + cy;
            cq.zmin = cq.zmin.min(p.z);
        }
        polys.push(cq);
    }
    // two passes: visibility (1/z and surface id per pixel, front to back
    // so later quads mostly fail early), then shade every pixel once
    polys.sort_unstable_by(|a, b| a.zmin.total_cmp(&b.zmin));
    target.inv_depth.fill(0.0);
    target.ids.fill(u32::MAX);
    let mut shaders = std::mem::take(&mut target.shaders);
    shaders.clear();
    for cq in &polys {
        let shader = Shader::new(&scene.quads[cq.quad], camera, t_cam_world);
        let id = shaders.len() as u32;
        visibility(cq, &shader, id, target);
        shaders.push(shader);
    }
    shade(&shaders, scene.background, target);
    target.polys = polys;
    target.shaders = shaders;
}

/// How a visible quad maps pixels to depth and texels: `1/z`, `z * u'` and
/// `z * v'` are affine in pixel coordinates.
#[derive(Clone, Copy, Debug)]
struct Shader {
    w: [f64; 3],
    u: [f64; 3],
    v: [f64; 3],
    cu: f64,
    cv: f64,
    texture: &'static super::texture::Texture,
    gain: f32,
    bias: f32,
}

impl Shader {
    fn new(quad: &Quad, cam: &Camera, t_cw: &Se3) -> Self {
        let (fx, fy, cx, cy) = (cam.fx, cam.fy, cam.cx, cam.cy);
        let r = &t_cw.rotation;
        let o = t_cw.transform(&quad.origin);
        let n = r.act(&quad.normal);
        let c = n.dot(&o);
        let du = r.act(&quad.dual_u);
        let dv = r.act(&quad.dual_v);
        // ray of pixel (i, j): d = ((i - cx) / fx, (j - cy) / fy, 1), so a
        // linear function f . d is affine in (i, j)
        let affine = |f: &Vec3, k: f64| -> [f64; 3] {
            [
                f.x / fx * k,
                f.y / fy * k,
                (f.z - f.x * cx / fx - f.y * cy / fy) * k,
            ]
        };
        Self {
            w: affine(&n, 1.0 / c),
            u: affine(&du, quad.u_texels),
            v: affine(&dv, quad.v_texels),
            cu: o.dot(&du) * quad.u_texels - quad.u_offset,
            cv: o.dot(&dv) * quad.v_texels - quad.v_offset,
            texture: quad.texture,
            gain: quad.gain,
            bias: quad.bias,
        }
    }
}

/// Pixels per chunk of the span loops: short enough for stack scratch, long
/// enough for the fixed-trip-count inner loops to vectorise.
pub(crate) const CHUNK: usize = 32;

/// `0.0, 1.0, ..., CHUNK - 1` as `f64`: pixel columns as `base + LANE[k]`
/// (exact), so the loops need no integer-to-float conversion per pixel.
const LANE: [f64; CHUNK] = {
    let mut l = [0.0; CHUNK];
    let mut k = 0;
    while k < CHUNK {
        l[k] = k as f64;
        k += 1;
    }
    l
};

/// Depth-test the pixels a clipped quad covers, keeping the nearest id.
#[inline(never)]
fn visibility(cq: &ClippedQuad, sh: &Shader, id: u32, tgt: &mut RenderTarget) {
    let (w, h) = (tgt.width, tgt.height);
    let mut ylo = f64::INFINITY;
    let mut yhi = f64::NEG_INFINITY;
    for k in 0..cq.n {
        ylo = ylo.min(cq.ys[k]);
        yhi = yhi.max(cq.ys[k]);
    }
    let j0 = ylo.ceil().max(0.0) as usize;
    let j1 = (yhi.ceil() as i64).min(h as i64);
    for j in j0..j1.max(0) as usize {
        let jf = j as f64;
        let mut xl = f64::INFINITY;
        let mut xr = f64::NEG_INFINITY;
        for k in 0..cq.n {
            let (ax, ay) = (cq.xs[k], cq.ys[k]);
            let kn = if k + 1 == cq.n { 0 } else { k + 1 };
            let (bx, by) = (cq.xs[kn], cq.ys[kn]);
            if (ay <= jf && jf < by) || (by <= jf && jf < ay) {
                let x = ax + (jf - ay) * (bx - ax) / (by - ay);
                xl = xl.min(x);
                xr = xr.max(x);
            }
        }
        if xl.partial_cmp(&xr) != Some(core::cmp::Ordering::Less) {
            continue;
        }
        let i0 = xl.ceil().max(0.0) as usize;
        let i1 = (xr.ceil() as i64).min(w as i64);
        if i1 <= i0 as i64 {
            continue;
        }
        let row = j * w;
        let wrow = sh.w[1] * jf + sh.w[2];
        let span = row + i0..row + i1 as usize;
        let inv = &mut tgt.inv_depth[span.clone()];
        let ids = &mut tgt.ids[span];
        let mut winv = [0f32; CHUNK];
        for (c, (inv, ids)) in inv.chunks_mut(CHUNK).zip(ids.chunks_mut(CHUNK)).enumerate() {
            let base = (i0 + c * CHUNK) as f64;
            for (wv, lane) in winv.iter_mut().zip(LANE) {
                *wv = (sh.w[0] * (base + lane) + wrow) as f32;
            }
            // selects, not branches: the loop vectorises
            for ((ip, idp), &wv) in inv.iter_mut().zip(ids.iter_mut()).zip(&winv) {
                let nearer = wv > *ip;
                *ip = if nearer { wv } else { *ip };
                *idp = if nearer { id } else { *idp };
            }
        }
    }
}

/// Shade every pixel from its visible surface (texture with per-pixel mip
/// level), `background` (and infinite depth) elsewhere; write camera z.
#[inline(never)]
fn shade(shaders: &[Shader], background: f32, tgt: &mut RenderTarget) {
    let w = tgt.width;
    for (j, ((ids, rad), depth)) in tgt
        .ids
        .chunks_exact(w)
        .zip(tgt.radiance.chunks_exact_mut(w))
        .zip(tgt.depth.chunks_exact_mut(w))
        .enumerate()
    {
        let jf = j as f64;
        let mut a = 0;
        // runs of pixels that see the same surface share its row terms
        while a < w {
            let id = ids[a];
            let b = ids[a..].iter().position(|&x| x != id).map_or(w, |n| a + n);
            let (rad, depth) = (&mut rad[a..b], &mut depth[a..b]);
            match shaders.get(id as usize) {
                Some(sh) => shade_run(sh, jf, a, background, rad, depth),
                None => {
                    rad.fill(background);
                    depth.fill(f32::INFINITY);
                }
            }
            a = b;
        }
    }
}

/// Shade the run of pixels `a..a + rad.len()` of row `jf` that all see
/// `sh`. Per chunk, a vectorisable pass computes each pixel's exact
/// ray-plane intersection (one divide), fixed-point texel coordinates and
/// mip level; a second pass samples the texture. The arithmetic is the
/// per-pixel formula's, operation for operation, so the result is
/// bit-identical to it (test `chunked_shading_is_bit_identical_to_per_pixel`).
#[inline(always)]
fn shade_run(sh: &Shader, jf: f64, a: usize, background: f32, rad: &mut [f32], depth: &mut [f32]) {
    let wrow = sh.w[1] * jf + sh.w[2];
    let urow = sh.u[1] * jf + sh.u[2];
    let vrow = sh.v[1] * jf + sh.v[2];
    let mut fu = [0i32; CHUNK];
    let mut fv = [0i32; CHUNK];
    let mut level = [0u32; CHUNK];
    let mut zs32 = [0f32; CHUNK];
    // all ones where the pixel sees the surface (in front of the camera)
    let mut ok = [0u32; CHUNK];
    for (c, (rad, depth)) in rad
        .chunks_mut(CHUNK)
        .zip(depth.chunks_mut(CHUNK))
        .enumerate()
    {
        let base = (a + c * CHUNK) as f64;
        for k in 0..CHUNK {
            let i = base + LANE[k];
            let winv = sh.w[0] * i + wrow;
            let z = 1.0 / winv;
            let su = sh.u[0] * i + urow;
            let sv = sh.v[0] * i + vrow;
            let tu = su * z - sh.cu;
            let tv = sv * z - sh.cv;
            // screen-space texel footprint: d(tu)/di = z (u_i - z su w_i), ...
            let zs = z * z;
            let dui = z * sh.u[0] - zs * su * sh.w[0];
            let dvi = z * sh.v[0] - zs * sv * sh.w[0];
            let duj = z * sh.u[1] - zs * su * sh.w[1];
            let dvj = z * sh.v[1] - zs * sv * sh.w[1];
            let rho2 = (dui * dui + dvi * dvi).max(duj * duj + dvj * dvj);
            fu[k] = fixed8(tu);
            fv[k] = fixed8(tv);
            level[k] = mip_level(rho2);
            zs32[k] = z as f32;
            ok[k] = if winv > 0.0 { u32::MAX } else { 0 };
        }
        let l = level[0];
        let values = if level.iter().all(|&x| x == l) {
            // the common case: one mip level for the whole chunk, so the
            // texel addressing vectorises too
            sh.texture.sample_chunk(&fu, &fv, l)
        } else {
            let mut v = [0f32; CHUNK];
            for (k, v) in v.iter_mut().enumerate() {
                *v = sh.texture.sample_fixed(fu[k], fv[k], level[k]);
            }
            v
        };
        // not ok: behind the camera or NaN (degenerate plane), nothing
        // seen; bit selects so the loop vectorises
        let (inf, bg) = (f32::INFINITY.to_bits(), background.to_bits());
        for (k, (rp, dp)) in rad.iter_mut().zip(depth.iter_mut()).enumerate() {
            let m = ok[k];
            let v = values[k] * sh.gain + sh.bias;
            *dp = f32::from_bits((zs32[k].to_bits() & m) | (inf & !m));
            *rp = f32::from_bits((v.to_bits() & m) | (bg & !m));
        }
    }
}

/// The mip level for a squared texel footprint `rho2`: `round(log2(rho))`
/// clamped to the coarsest level, exactly, from the exponent bits alone
/// (`rho2 = m 2^e`, `m` in `[1, 2)`); 0 for `rho2 <= 1` and NaN. Written
/// with 32-bit integer selects so it vectorises.
#[inline(always)]
fn mip_level(rho2: f64) -> u32 {
    let biased = ((rho2.to_bits() >> 52) & 0x7ff) as u32;
    // rho2 > 1 means biased >= 1023, so this never wraps where it is used
    let l = (biased.wrapping_sub(1022) >> 1).min(LOG2_SIZE);
    if rho2 > 1.0 {
        l
    } else {
        0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::{SynthSequence, SynthSpec, WorldFamily};

    /// The straightforward per-pixel shader the chunked one replaced.
    fn shade_per_pixel(shaders: &[Shader], background: f32, tgt: &mut RenderTarget) {
        let w = tgt.width;
        for j in 0..tgt.height {
            for i in 0..w {
                let p = j * w + i;
                let Some(sh) = tgt.ids.get(p).and_then(|&id| shaders.get(id as usize)) else {
                    tgt.radiance[p] = background;
                    tgt.depth[p] = f32::INFINITY;
                    continue;
                };
                let (i, jf) = (i as f64, j as f64);
                let winv = sh.w[0] * i + (sh.w[1] * jf + sh.w[2]);
                if winv.is_nan() || winv <= 0.0 {
                    tgt.radiance[p] = background;
                    tgt.depth[p] = f32::INFINITY;
                    continue;
                }
                let z = 1.0 / winv;
                let su = sh.u[0] * i + (sh.u[1] * jf + sh.u[2]);
                let sv = sh.v[0] * i + (sh.v[1] * jf + sh.v[2]);
                let (tu, tv) = (su * z - sh.cu, sv * z - sh.cv);
                let zs = z * z;
                let dui = z * sh.u[0] - zs * su * sh.w[0];
                let dvi = z * sh.v[0] - zs * sv * sh.w[0];
                let duj = z * sh.u[1] - zs * su * sh.w[1];
                let dvj = z * sh.v[1] - zs * sv * sh.w[1];
                let rho2 = (dui * dui + dvi * dvi).max(duj * duj + dvj * dvj);
                let level = if rho2.is_nan() || rho2 <= 1.0 {
                    0
                } else {
                    let e = ((rho2.to_bits() >> 52) & 0x7ff) as i64 - 1023;
                    ((e + 1) >> 1) as usize
                };
                tgt.depth[p] = z as f32;
                tgt.radiance[p] = sh.texture.sample(tu, tv, level) * sh.gain + sh.bias;
            }
        }
    }

    #[test]
    fn chunked_shading_is_bit_identical_to_per_pixel() {
        let mut target = RenderTarget::default();
        for world in WorldFamily::ALL {
            let seq = SynthSequence::new(SynthSpec::new(world, 11).with_frames(40)).unwrap();
            for i in [0, 17, 39] {
                let pose = seq.poses()[i].inverse();
                render(seq.scene(), seq.camera(), &pose, &mut target);
                let (rad, depth) = (target.radiance.clone(), target.depth.clone());
                let shaders = target.shaders.clone();
                shade_per_pixel(&shaders, seq.scene().background, &mut target);
                assert!(
                    rad.iter()
                        .zip(&target.radiance)
                        .all(|(a, b)| a.to_bits() == b.to_bits()),
                    "{world} frame {i}: radiance differs"
                );
                assert!(
                    depth
                        .iter()
                        .zip(&target.depth)
                        .all(|(a, b)| a.to_bits() == b.to_bits()),
                    "{world} frame {i}: depth differs"
                );
            }
        }
    }
}
