//! Scene geometry: textured planar quads (a box is six of them).

use vo_core::{Se3, So3, Vec3};

use super::texture::Texture;

/// A textured parallelogram `origin + s * edge_u + t * edge_v`, `s, t` in
/// `[0, 1]`. Its front side faces `edge_u x edge_v`.
#[derive(Clone, Copy, Debug)]
pub struct Quad {
    /// Corner at `s = t = 0` (world frame, metres).
    pub origin: Vec3,
    /// First edge (texture `u` direction).
    pub edge_u: Vec3,
    /// Second edge (texture `v` direction: "down" on walls).
    pub edge_v: Vec3,
    /// Unit normal of the front side.
    pub normal: Vec3,
    /// Dual basis: `s = (x - origin) . dual_u` for `x` on the plane.
    pub dual_u: Vec3,
    /// Dual basis: `t = (x - origin) . dual_v`.
    pub dual_v: Vec3,
    /// Texture of the quad (shared, baked once per process).
    pub texture: &'static Texture,
    /// Texels across `edge_u` (`s = 1` maps to `u_offset + u_texels`).
    pub u_texels: f64,
    /// Texels across `edge_v`.
    pub v_texels: f64,
    /// Texture offset in texels along `u`.
    pub u_offset: f64,
    /// Texture offset in texels along `v`.
    pub v_offset: f64,
    /// Radiance = texel * gain + bias (albedo and lighting folded in).
    pub gain: f32,
    /// See `gain`.
    pub bias: f32,
    /// Visible from both sides (free-standing panels); else back faces cull.
    pub two_sided: bool,
}

/// How a quad samples its texture.
#[derive(Clone, Copy, Debug)]
pub struct Material {
    /// The texture.
    pub texture: &'static Texture,
    /// Texels per metre on the surface (tiling density); `None` stretches
    /// the texture once over the quad (posters).
    pub texels_per_metre: Option<f64>,
    /// Texture offset in texels (decorrelates surfaces sharing a texture).
    pub offset: (f64, f64),
    /// Albedo-like multiplier of the texel value.
    pub gain: f32,
    /// Added to the radiance.
    pub bias: f32,
}

impl Quad {
    /// A quad from its corner and two edges.
    pub fn new(origin: Vec3, edge_u: Vec3, edge_v: Vec3, material: &Material) -> Self {
        let n = edge_u.cross(&edge_v);
        let normal = n.normalize();
        let bu = edge_v.cross(&n);
        let bv = n.cross(&edge_u);
        let dual_u = bu / edge_u.dot(&bu);
        let dual_v = bv / edge_v.dot(&bv);
        let (u_texels, v_texels) = match material.texels_per_metre {
            Some(d) => (edge_u.norm() * d, edge_v.norm() * d),
            None => (
                super::texture::TEXTURE_SIZE as f64,
                super::texture::TEXTURE_SIZE as f64,
            ),
        };
        Self {
            origin,
            edge_u,
            edge_v,
            normal,
            dual_u,
            dual_v,
            texture: material.texture,
            u_texels,
            v_texels,
            u_offset: material.offset.0,
            v_offset: material.offset.1,
            gain: material.gain,
            bias: material.bias,
            two_sided: false,
        }
    }

    /// A `width x height` rectangle centred at `centre` facing `normal`,
    /// with its texture "down" along `-up` projected onto the plane.
    pub fn facing(
        centre: Vec3,
        normal: Vec3,
        up: Vec3,
        width: f64,
        height: f64,
        material: &Material,
    ) -> Self {
        let n = normal.normalize();
        let mut down = -(up - n * up.dot(&n));
        if down.norm() < 1e-9 {
            // facing straight up or down: any in-plane direction will do
            let alt = if n.x.abs() < 0.9 {
                Vec3::x()
            } else {
                Vec3::y()
            };
            down = alt - n * alt.dot(&n);
        }
        let down = down.normalize();
        let right = down.cross(&n);
        let origin = centre - right * (0.5 * width) - down * (0.5 * height);
        Self::new(origin, right * width, down * height, material)
    }

    /// The four corners.
    pub fn corners(&self) -> [Vec3; 4] {
        let o = self.origin;
        [
            o,
            o + self.edge_u,
            o + self.edge_u + self.edge_v,
            o + self.edge_v,
        ]
    }

    /// Ray `p + t d` against this quad: `(t, s, t_param)` of the hit, if any,
    /// respecting back-face culling.
    pub fn intersect(&self, p: &Vec3, d: &Vec3) -> Option<(f64, f64, f64)> {
        let denom = self.normal.dot(d);
        if denom.abs() < 1e-12 {
            return None;
        }
        let side = self.normal.dot(&(p - self.origin));
        if !self.two_sided && side <= 0.0 {
            return None;
        }
        let t = self.normal.dot(&(self.origin - p)) / denom;
        if t <= 0.0 {
            return None;
        }
        let x = p + d * t - self.origin;
        let s = x.dot(&self.dual_u);
        let q = x.dot(&self.dual_v);
        ((0.0..=1.0).contains(&s) && (0.0..=1.0).contains(&q)).then_some((t, s, q))
    }

    /// Distance from point `p` to the quad (as a filled parallelogram).
    pub fn distance_to(&self, p: &Vec3) -> f64 {
        let x = p - self.origin;
        let s = x.dot(&self.dual_u).clamp(0.0, 1.0);
        let t = x.dot(&self.dual_v).clamp(0.0, 1.0);
        (self.origin + self.edge_u * s + self.edge_v * t - p).norm()
    }
}

/// An oriented box: centre, half extents along its axes, orientation.
#[derive(Clone, Copy, Debug)]
pub struct BoxShape {
    /// Centre (world).
    pub centre: Vec3,
    /// Half extents along the box's own x, y, z.
    pub half: Vec3,
    /// Orientation: box axes in the world.
    pub rotation: So3,
}

impl BoxShape {
    /// An axis-aligned box from its minimum and maximum corners.
    pub fn aabb(min: Vec3, max: Vec3) -> Self {
        Self {
            centre: (min + max) * 0.5,
            half: (max - min) * 0.5,
            rotation: So3::identity(),
        }
    }

    /// Distance from `p` to the (solid) box; 0 inside.
    pub fn distance_to(&self, p: &Vec3) -> f64 {
        let local = self.rotation.inverse().act(&(p - self.centre));
        let q = Vec3::new(
            (local.x.abs() - self.half.x).max(0.0),
            (local.y.abs() - self.half.y).max(0.0),
            (local.z.abs() - self.half.z).max(0.0),
        );
        q.norm()
    }

    /// The six outward-facing quads; `materials[k]` for the face along
    /// axis `k / 2` with sign `+` for even `k`. `up` orients side textures.
    pub fn faces(&self, materials: &[Material; 6], up: &Vec3) -> [Quad; 6] {
        let axes = [
            self.rotation.act(&Vec3::x()),
            self.rotation.act(&Vec3::y()),
            self.rotation.act(&Vec3::z()),
        ];
        let h = [self.half.x, self.half.y, self.half.z];
        core::array::from_fn(|k| {
            let a = k / 2;
            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
            let n = axes[a] * sign;
            let (b, c) = ((a + 1) % 3, (a + 2) % 3);
            // texture "down" along whichever face axis is closer to -up, so
            // side textures stand upright; `right = down x n` keeps the face
            // front side outward
            let (down_axis, across) = if axes[b].dot(up).abs() >= axes[c].dot(up).abs() {
                (b, c)
            } else {
                (c, b)
            };
            let mut down = axes[down_axis];
            if down.dot(up) > 0.0 {
                down = -down;
            }
            let right = down.cross(&n);
            let (w, hh) = (2.0 * h[across], 2.0 * h[down_axis]);
            let centre = self.centre + n * h[a];
            Quad::new(
                centre - right * (0.5 * w) - down * (0.5 * hh),
                right * w,
                down * hh,
                &materials[k],
            )
        })
    }
}

/// A world: quads plus the radiance where no surface is hit.
#[derive(Clone, Debug, Default)]
pub struct Scene {
    /// All surfaces.
    pub quads: Vec<Quad>,
    /// Radiance of empty directions (sky).
    pub background: f32,
}

/// The nearest surface along a ray.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter (distance for a unit direction).
    pub t: f64,
    /// Index of the quad.
    pub quad: usize,
    /// Position on the quad along `edge_u`, in `[0, 1]`.
    pub s: f64,
    /// Position on the quad along `edge_v`, in `[0, 1]`.
    pub q: f64,
}

impl Scene {
    /// Nearest hit of the ray `p + t d`, `t > 0`.
    pub fn raycast(&self, p: &Vec3, d: &Vec3) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        for (k, quad) in self.quads.iter().enumerate() {
            if let Some((t, s, q)) = quad.intersect(p, d) {
                if best.is_none_or(|b| t < b.t) {
                    best = Some(Hit { t, quad: k, s, q });
                }
            }
        }
        best
    }

    /// Depth (camera z) of the surface seen along the camera-frame
    /// `bearing_cam` from a camera at `t_world_cam`, by ray casting.
    pub fn depth_along(&self, t_world_cam: &Se3, bearing_cam: &Vec3) -> Option<f64> {
        let d = t_world_cam.rotation.act(bearing_cam);
        let hit = self.raycast(&t_world_cam.translation, &d)?;
        Some(hit.t * bearing_cam.z)
    }

    /// Distance from `p` to the nearest surface.
    pub fn clearance(&self, p: &Vec3) -> f64 {
        self.quads
            .iter()
            .map(|q| q.distance_to(p))
            .fold(f64::INFINITY, f64::min)
    }
}
