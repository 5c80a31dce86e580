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
use super::texture::{round_small, SampleScratch, CHUNK, LOG2_SIZE, TEXTURE_SIZE};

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

/// How a visible quad maps pixels to depth and texels: `1/z`, `z * u` and
/// `z * v` (texel coordinates times `1/z`) are affine in pixel coordinates,
/// so `u = (z u) / (1/z)` needs no subtraction per pixel (no cancellation
/// in `f32`).
#[derive(Clone, Copy, Debug)]
struct Shader {
    w: [f64; 3],
    u: [f64; 3],
    v: [f64; 3],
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
        let w = affine(&n, 1.0 / c);
        // texel u = z (du . d) u_texels - cu, and 1 = z (w . (i, j, 1)), so
        // u / z = (du . d) u_texels - cu w: affine too
        let cu = o.dot(&du) * quad.u_texels - quad.u_offset;
        let cv = o.dot(&dv) * quad.v_texels - quad.v_offset;
        let su = affine(&du, quad.u_texels);
        let sv = affine(&dv, quad.v_texels);
        Self {
            w,
            u: [0, 1, 2].map(|k| su[k] - cu * w[k]),
            v: [0, 1, 2].map(|k| sv[k] - cv * w[k]),
            texture: quad.texture,
            gain: quad.gain,
            bias: quad.bias,
        }
    }
}

/// `0.0, 1.0, ..., CHUNK - 1`: pixel columns relative to a chunk's first
/// pixel, so the loops need no integer-to-float conversion per pixel.
const LANE: [f32; CHUNK] = {
    let mut l = [0.0; CHUNK];
    let mut k = 0;
    while k < CHUNK {
        l[k] = k as f32;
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
        let w0 = sh.w[0] as f32;
        for (c, (inv, ids)) in inv.chunks_mut(CHUNK).zip(ids.chunks_mut(CHUNK)).enumerate() {
            // the chunk's first pixel in f64, the steps across it in f32
            // (4 lanes per register)
            let wb = (sh.w[0] * (i0 + c * CHUNK) as f64 + wrow) as f32;
            for (wv, lane) in winv.iter_mut().zip(LANE) {
                *wv = w0 * lane + wb;
            }
            match (
                <&mut [f32; CHUNK]>::try_from(&mut *inv),
                <&mut [u32; CHUNK]>::try_from(&mut *ids),
            ) {
                // full chunks: a fixed trip count, so the loop vectorises
                (Ok(inv), Ok(ids)) => depth_test(inv, ids, &winv, id),
                _ => depth_test(inv, ids, &winv, id),
            }
        }
    }
}

/// Keep `id` where `winv` is nearer than `inv`. Bit selects, stored
/// unconditionally: written as `if nearer { .. }`, LLVM turns the stores
/// into masked ones, which baseline SSE2 can only do lane by lane.
#[inline(always)]
fn depth_test(inv: &mut [f32], ids: &mut [u32], winv: &[f32], id: u32) {
    for ((ip, idp), &wv) in inv.iter_mut().zip(ids.iter_mut()).zip(winv) {
        let m = ((wv > *ip) as u32).wrapping_neg();
        *ip = f32::from_bits((wv.to_bits() & m) | (ip.to_bits() & !m));
        *idp = (id & m) | (*idp & !m);
    }
}

/// Shade every pixel from its visible surface (texture with per-pixel mip
/// level), `background` (and infinite depth) elsewhere; write camera z.
#[inline(never)]
fn shade(shaders: &[Shader], background: f32, tgt: &mut RenderTarget) {
    let w = tgt.width;
    let mut scratch = Scratch::default();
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
            let b = a + run_length(&ids[a..], id);
            let (rad, depth) = (&mut rad[a..b], &mut depth[a..b]);
            match shaders.get(id as usize) {
                Some(sh) => shade_run(sh, jf, a, background, rad, depth, &mut scratch),
                None => {
                    rad.fill(background);
                    depth.fill(f32::INFINITY);
                }
            }
            a = b;
        }
    }
}

/// Per-chunk arrays of [`shade_run`], initialised once per frame.
#[derive(Default)]
struct Scratch {
    fu: [i32; CHUNK],
    fv: [i32; CHUNK],
    z: [f32; CHUNK],
    /// All ones where the pixel sees the surface (in front of the camera).
    ok: [u32; CHUNK],
    values: [f32; CHUNK],
    sample: SampleScratch,
}

/// How many leading entries of `ids` equal `id`: 16 at a time with an OR
/// reduction (vectorises; runs are mostly long), then entry by entry.
#[inline(always)]
fn run_length(ids: &[u32], id: u32) -> usize {
    let mut n = 0;
    for block in ids.chunks_exact(16) {
        if block.iter().fold(0, |acc, &x| acc | (x ^ id)) != 0 {
            break;
        }
        n += 16;
    }
    n + ids[n..]
        .iter()
        .position(|&x| x != id)
        .unwrap_or(ids.len() - n)
}

/// Shade the run of pixels `a..a + rad.len()` of row `jf` that all see
/// `sh`. Per chunk, a vectorisable `f32` pass (4 lanes) computes each
/// pixel's ray-plane intersection (one divide) and fixed-point texel
/// coordinates from the chunk's first pixel's terms (in `f64`, shifted by
/// whole texture periods so the `f32` values stay small); the mip level is
/// chosen once per chunk from the texel footprint at its centre; then the
/// texture is sampled in vectorisable passes too.
#[inline(always)]
fn shade_run(
    sh: &Shader,
    jf: f64,
    a: usize,
    background: f32,
    rad: &mut [f32],
    depth: &mut [f32],
    s: &mut Scratch,
) {
    const PERIOD: f64 = TEXTURE_SIZE as f64;
    let wrow = sh.w[1] * jf + sh.w[2];
    let urow = sh.u[1] * jf + sh.u[2];
    let vrow = sh.v[1] * jf + sh.v[2];
    for (c, (rad, depth)) in rad
        .chunks_mut(CHUNK)
        .zip(depth.chunks_mut(CHUNK))
        .enumerate()
    {
        let base = (a + c * CHUNK) as f64;
        let wb = sh.w[0] * base + wrow;
        let ub = sh.u[0] * base + urow;
        let vb = sh.v[0] * base + vrow;
        // texels repeat every PERIOD (posters are mapped once, inside one
        // period), so subtract the whole periods of the chunk's first texel
        let (pu, pv) = if wb > 0.0 {
            (
                ((ub / wb) * (1.0 / PERIOD)) as i64 as f64 * PERIOD,
                ((vb / wb) * (1.0 / PERIOD)) as i64 as f64 * PERIOD,
            )
        } else {
            (0.0, 0.0)
        };
        // 256 x: 8 fractional bits of fixed point
        let u0 = ((sh.u[0] - pu * sh.w[0]) * 256.0) as f32;
        let v0 = ((sh.v[0] - pv * sh.w[0]) * 256.0) as f32;
        let ub = ((ub - pu * wb) * 256.0) as f32;
        let vb = ((vb - pv * wb) * 256.0) as f32;
        let (w0, wb) = (sh.w[0] as f32, wb as f32);
        for (k, &l) in LANE.iter().enumerate() {
            let winv = w0 * l + wb;
            let z = 1.0 / winv;
            s.fu[k] = round_small((u0 * l + ub) * z);
            s.fv[k] = round_small((v0 * l + vb) * z);
            s.z[k] = z;
            s.ok[k] = if winv > 0.0 { u32::MAX } else { 0 };
        }
        let centre = base + ((rad.len() - 1) / 2) as f64;
        let level = mip_level(footprint2(sh, centre, jf));
        sh.texture
            .sample_chunk(&s.fu, &s.fv, level, &mut s.values, &mut s.sample);
        // not ok: behind the camera or NaN (degenerate plane), nothing
        // seen
        match (
            <&mut [f32; CHUNK]>::try_from(&mut *rad),
            <&mut [f32; CHUNK]>::try_from(&mut *depth),
        ) {
            // full chunks: a fixed trip count, so the loop vectorises
            (Ok(rad), Ok(depth)) => write_chunk(s, sh, background, rad, depth),
            _ => write_chunk(s, sh, background, rad, depth),
        }
    }
}

/// Radiance (texture value times gain plus bias) and depth of a chunk,
/// background and infinity where the pixel sees nothing; bit selects.
#[inline(always)]
fn write_chunk(s: &Scratch, sh: &Shader, background: f32, rad: &mut [f32], depth: &mut [f32]) {
    let (inf, bg) = (f32::INFINITY.to_bits(), background.to_bits());
    for (k, (rp, dp)) in rad.iter_mut().zip(depth.iter_mut()).enumerate() {
        let m = s.ok[k];
        let v = s.values[k] * sh.gain + sh.bias;
        *dp = f32::from_bits((s.z[k].to_bits() & m) | (inf & !m));
        *rp = f32::from_bits((v.to_bits() & m) | (bg & !m));
    }
}

/// Squared screen-space texel footprint of `sh` at pixel `(i, j)`: the
/// larger of `|d(u, v)/di|^2` and `|d(u, v)/dj|^2` (NaN where the plane
/// is degenerate).
fn footprint2(sh: &Shader, i: f64, j: f64) -> f64 {
    let z = 1.0 / (sh.w[0] * i + sh.w[1] * j + sh.w[2]);
    let su = sh.u[0] * i + sh.u[1] * j + sh.u[2];
    let sv = sh.v[0] * i + sh.v[1] * j + sh.v[2];
    // d(su z)/di = z (u_i - z su w_i), ...
    let zs = z * z;
    let dui = z * sh.u[0] - zs * su * sh.w[0];
    let dvi = z * sh.v[0] - zs * sv * sh.w[0];
    let duj = z * sh.u[1] - zs * su * sh.w[1];
    let dvj = z * sh.v[1] - zs * sv * sh.w[1];
    (dui * dui + dvi * dvi).max(duj * duj + dvj * dvj)
}

/// The mip level for a squared texel footprint `rho2`: `round(log2(rho))`
/// clamped to the coarsest level, from the exponent bits alone
/// (`rho2 = m 2^e`, `m` in `[1, 2)`); 0 for `rho2 <= 1` and NaN.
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

    /// A straightforward per-pixel shader in `f64` (exact ray-plane
    /// intersection, texel coordinates rounded once), with the mip level
    /// the chunked shader picks for the pixel's chunk: the reference the
    /// `f32` chunked shader must match.
    fn shade_reference(shaders: &[Shader], background: f32, tgt: &RenderTarget) -> Vec<f32> {
        let w = tgt.width;
        let mut out = vec![background; w * tgt.height];
        for j in 0..tgt.height {
            let row = &tgt.ids[j * w..(j + 1) * w];
            let jf = j as f64;
            let mut a = 0;
            while a < w {
                let id = row[a];
                let b = row[a..].iter().position(|&x| x != id).map_or(w, |n| a + n);
                if let Some(sh) = shaders.get(id as usize) {
                    for i in a..b {
                        let c0 = a + (i - a) / CHUNK * CHUNK;
                        let len = (b - c0).min(CHUNK);
                        let centre = (c0 + (len - 1) / 2) as f64;
                        let level = mip_level(footprint2(sh, centre, jf));
                        let fi = i as f64;
                        let winv = sh.w[0] * fi + sh.w[1] * jf + sh.w[2];
                        if winv.is_nan() || winv <= 0.0 {
                            continue;
                        }
                        let tu = (sh.u[0] * fi + sh.u[1] * jf + sh.u[2]) / winv;
                        let tv = (sh.v[0] * fi + sh.v[1] * jf + sh.v[2]) / winv;
                        let t = sh.texture.sample(tu, tv, level as usize);
                        out[j * w + i] = t * sh.gain + sh.bias;
                    }
                }
                a = b;
            }
        }
        out
    }

    #[test]
    fn chunked_f32_shading_matches_the_f64_per_pixel_shader() {
        let mut target = RenderTarget::default();
        for world in WorldFamily::ALL {
            let seq = SynthSequence::new(SynthSpec::new(world, 11).with_frames(40)).unwrap();
            for i in [0, 17, 39] {
                let pose = seq.poses()[i].inverse();
                render(seq.scene(), seq.camera(), &pose, &mut target);
                let reference = shade_reference(&target.shaders, seq.scene().background, &target);
                // texel coordinates in f32 differ by far less than a texel,
                // so radiance differs by a small fraction of a grey level
                // (at most a few pixels on steep texture edges by more)
                let diffs: Vec<f32> = target
                    .radiance
                    .iter()
                    .zip(&reference)
                    .map(|(a, b)| (a - b).abs())
                    .collect();
                let mean = diffs.iter().sum::<f32>() / diffs.len() as f32;
                let over = diffs.iter().filter(|&&d| d > 1.0).count();
                eprintln!("{world} frame {i}: mean difference {mean:.4}, {over} over 1");
                assert!(mean < 0.005, "{world} frame {i}: mean difference {mean}");
                assert!(
                    over * 1000 < diffs.len(),
                    "{world} frame {i}: {over} pixels differ by more than 1"
                );
            }
        }
    }
}
