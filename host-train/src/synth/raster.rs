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
        for (k, (ip, idp)) in inv.iter_mut().zip(ids.iter_mut()).enumerate() {
            let winv = (sh.w[0] * (i0 + k) as f64 + wrow) as f32;
            if winv > *ip {
                *ip = winv;
                *idp = id;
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
        for (i, ((&id, rp), dp)) in ids
            .iter()
            .zip(rad.iter_mut())
            .zip(depth.iter_mut())
            .enumerate()
        {
            let i = i as f64;
            let sh = shaders.get(id as usize);
            let winv = sh.map_or(0.0, |sh| sh.w[0] * i + sh.w[1] * jf + sh.w[2]);
            let Some(sh) = sh.filter(|_| winv > 0.0) else {
                *dp = f32::INFINITY;
                *rp = background;
                continue;
            };
            let z = 1.0 / winv;
            let su = sh.u[0] * i + sh.u[1] * jf + sh.u[2];
            let sv = sh.v[0] * i + sh.v[1] * jf + sh.v[2];
            let tu = su * z - sh.cu;
            let tv = sv * z - sh.cv;
            // screen-space texel footprint: d(tu)/di = z (u_i - z su w_i), ...
            let zs = z * z;
            let dui = z * sh.u[0] - zs * su * sh.w[0];
            let dvi = z * sh.v[0] - zs * sv * sh.w[0];
            let duj = z * sh.u[1] - zs * su * sh.w[1];
            let dvj = z * sh.v[1] - zs * sv * sh.w[1];
            let rho2 = (dui * dui + dvi * dvi).max(duj * duj + dvj * dvj);
            let level = mip_level(rho2);
            *dp = z as f32;
            *rp = sh.texture.sample(tu, tv, level) * sh.gain + sh.bias;
        }
    }
}

/// The mip level for a squared texel footprint `rho2`: `round(log2(rho))`,
/// exactly, from the exponent bits alone (`rho2 = m 2^e`, `m` in `[1, 2)`).
#[inline(always)]
fn mip_level(rho2: f64) -> usize {
    if rho2.is_nan() || rho2 <= 1.0 {
        return 0;
    }
    let e = ((rho2.to_bits() >> 52) & 0x7ff) as i64 - 1023;
    ((e + 1) >> 1) as usize
}
