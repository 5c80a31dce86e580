//! World families, each built around the camera path it will be seen from.
//!
//! Builders work in a z-up frame. They first measure the path (its bounding
//! box and a densified point set), then place walls, floors, buildings and
//! objects so that every surface keeps a family-specific margin from the
//! path (the camera never passes through or grazes geometry) and the camera
//! always has something at a plausible depth in view: an enclosing room or
//! hall indoors, a ground plane and building rows in the street.

use std::fmt;
use std::str::FromStr;

use vo_core::{Se3, So3, Vec3};

use super::rng::Rng;
use super::scene::{BoxShape, Material, Quad, Scene};
use super::texture::{texture, TextureKind, VARIANTS};
use crate::error::Error;

/// The world families.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum WorldFamily {
    /// Indoor room / office (TUM fr1, EuRoC Vicon room): walls 1-6 m away,
    /// desks, shelves, posters, some low-texture walls.
    Office,
    /// Industrial hall (EuRoC Machine Hall): large, high ceiling, pillars,
    /// racks, machines, crates; depths 2-30 m.
    Hall,
    /// Street / urban canyon (KITTI): road, sidewalks, building rows, parked
    /// cars, poles; sky; depths up to about 80 m.
    Street,
    /// Cluttered abstract set (TartanAir hard): many randomly oriented boxes
    /// and panels with mixed textures inside an enclosure.
    Clutter,
}

impl WorldFamily {
    /// All families.
    pub const ALL: [WorldFamily; 4] = [
        WorldFamily::Office,
        WorldFamily::Hall,
        WorldFamily::Street,
        WorldFamily::Clutter,
    ];

    /// The CLI name.
    pub fn name(self) -> &'static str {
        match self {
            WorldFamily::Office => "office",
            WorldFamily::Hall => "hall",
            WorldFamily::Street => "street",
            WorldFamily::Clutter => "clutter",
        }
    }

    /// Least distance from the camera path to any surface (metres).
    pub fn margin(self) -> f64 {
        match self {
            WorldFamily::Office => 0.35,
            WorldFamily::Hall => 0.6,
            WorldFamily::Street => 1.5,
            WorldFamily::Clutter => 0.4,
        }
    }
}

impl fmt::Display for WorldFamily {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for WorldFamily {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self, Error> {
        WorldFamily::ALL
            .into_iter()
            .find(|w| w.name() == s)
            .ok_or_else(|| Error::InvalidArgument(format!("unknown {} `{}`", "world", s)))
    }
}

/// The camera path, densified, in the builder's z-up frame.
pub struct Path {
    points: Vec<Vec3>,
    lo: Vec3,
    hi: Vec3,
}

impl Path {
    /// From camera positions (already in the z-up frame), densified so
    /// consecutive points are at most 0.2 m apart.
    pub fn new(positions: &[Vec3]) -> Self {
        let mut points = Vec::with_capacity(positions.len() * 2);
        for (k, p) in positions.iter().enumerate() {
            if let Some(prev) = k.checked_sub(1).and_then(|j| positions.get(j)) {
                let steps = ((p - prev).norm() / 0.2).ceil() as usize;
                for s in 1..steps {
                    points.push(prev + (p - prev) * (s as f64 / steps as f64));
                }
            }
            points.push(*p);
        }
        let mut lo = Vec3::repeat(f64::INFINITY);
        let mut hi = Vec3::repeat(f64::NEG_INFINITY);
        for p in &points {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        if points.is_empty() {
            lo = Vec3::zeros();
            hi = Vec3::zeros();
        }
        Self { points, lo, hi }
    }

    /// True when every path point is more than `margin` from the box.
    pub fn clear_of(&self, shape: &BoxShape, margin: f64) -> bool {
        let r = shape.half.norm();
        self.points.iter().all(|p| {
            let d = (p - shape.centre).norm();
            d - r > margin || shape.distance_to(p) > margin
        })
    }

    /// True when every path point is more than `margin` from the quad.
    pub fn quad_clear(&self, quad: &Quad, margin: f64) -> bool {
        self.points.iter().all(|p| quad.distance_to(p) > margin)
    }
}

/// Shared state of a world builder: output quads, lighting, randomness.
struct Builder {
    rng: Rng,
    quads: Vec<Quad>,
    light: Vec3,
    ambient: f32,
}

const UP: Vec3 = Vec3::new(0.0, 0.0, 1.0);

impl Builder {
    fn new(seed: u64, family: WorldFamily) -> Self {
        let mut rng = Rng::derive(seed, 0x3010 + family as u64);
        let light = Vec3::new(rng.normal(), rng.normal(), rng.range(1.0, 3.0)).normalize();
        let ambient = rng.range(0.45, 0.7) as f32;
        Self {
            rng,
            quads: Vec::new(),
            light,
            ambient,
        }
    }

    /// A material of `kind`: random variant, offset and albedo; tiled at
    /// `density` texels per metre (`None`: stretched once).
    fn material(&mut self, kind: TextureKind, density: Option<(f64, f64)>) -> Material {
        let variant = self.rng.below(VARIANTS);
        Material {
            texture: texture(kind, variant),
            texels_per_metre: density.map(|(lo, hi)| self.rng.range(lo, hi)),
            offset: (self.rng.range(0.0, 512.0), self.rng.range(0.0, 512.0)),
            gain: self.rng.range(0.75, 1.15) as f32,
            bias: self.rng.range(0.0, 12.0) as f32,
        }
    }

    /// A random one of `kinds` (`fallback` when empty).
    fn pick_kind(&mut self, kinds: &[TextureKind], fallback: TextureKind) -> TextureKind {
        *self.rng.pick(kinds).unwrap_or(&fallback)
    }

    /// A material of `kind` tiled at `density`, except posters, which are
    /// stretched once over their quad.
    fn material_for(&mut self, kind: TextureKind, density: (f64, f64)) -> Material {
        if kind == TextureKind::Poster {
            self.material(kind, None)
        } else {
            self.material(kind, Some(density))
        }
    }

    /// Add a box with random materials of `kinds` if it keeps `margin`
    /// from the path; returns whether it was placed.
    #[allow(clippy::too_many_arguments)]
    fn place_box(
        &mut self,
        path: &Path,
        shape: &BoxShape,
        margin: f64,
        kinds: &[TextureKind],
        density: (f64, f64),
        bottom: bool,
    ) -> bool {
        if !path.clear_of(shape, margin) {
            return false;
        }
        let mats = self.box_materials(kinds, density);
        self.push_box(shape, &mats, bottom);
        true
    }

    /// Add a quad with Lambertian shading of its normal folded into its gain.
    fn push(&mut self, mut q: Quad) {
        let lambert = q.normal.dot(&self.light);
        let lambert = if q.two_sided {
            lambert.abs()
        } else {
            lambert.max(0.0)
        };
        q.gain *= self.ambient + (1.0 - self.ambient) * lambert as f32;
        self.quads.push(q);
    }

    /// Add the five visible faces of a box resting on something (or all six).
    fn push_box(&mut self, shape: &BoxShape, mats: &[Material; 6], bottom: bool) {
        for (k, q) in shape.faces(mats, &UP).into_iter().enumerate() {
            // face 5 is -z of an upright box: its underside
            if !bottom && k == 5 && shape.rotation.act(&Vec3::z()).z > 0.99 {
                continue;
            }
            self.push(q);
        }
    }

    fn box_materials(&mut self, kinds: &[TextureKind], density: (f64, f64)) -> [Material; 6] {
        let main = self.pick_kind(kinds, TextureKind::Noise);
        let m = self.material(main, Some(density));
        let mut mats = [m; 6];
        // some faces get their own texture (a poster, a different panel)
        for face in mats.iter_mut() {
            if self.rng.chance(0.3) {
                let k = self.pick_kind(kinds, TextureKind::Noise);
                *face = self.material_for(k, density);
            }
        }
        mats
    }

    /// Axis-aligned room shell from `lo` to `hi` with walls split into
    /// segments of different materials; normals point inward.
    fn room_shell(
        &mut self,
        lo: Vec3,
        hi: Vec3,
        walls: &[TextureKind],
        floor: &[TextureKind],
        ceiling: &[TextureKind],
        density: (f64, f64),
    ) {
        let c = (lo + hi) * 0.5;
        let size = hi - lo;
        let fk = self.pick_kind(floor, TextureKind::Tiles);
        let fm = self.material(fk, Some(density));
        self.push(Quad::facing(
            Vec3::new(c.x, c.y, lo.z),
            UP,
            UP,
            size.x,
            size.y,
            &fm,
        ));
        let ck = self.pick_kind(ceiling, TextureKind::LowTexture);
        let cm = self.material(ck, Some(density));
        self.push(Quad::facing(
            Vec3::new(c.x, c.y, hi.z),
            -UP,
            UP,
            size.x,
            size.y,
            &cm,
        ));
        // walls: (normal, centre of the wall, length along the wall)
        let walls_def = [
            (Vec3::x(), Vec3::new(lo.x, c.y, c.z), size.y),
            (-Vec3::x(), Vec3::new(hi.x, c.y, c.z), size.y),
            (Vec3::y(), Vec3::new(c.x, lo.y, c.z), size.x),
            (-Vec3::y(), Vec3::new(c.x, hi.y, c.z), size.x),
        ];
        for (n, centre, length) in walls_def {
            let along = n.cross(&UP);
            let segments = 1 + self.rng.below(3);
            let seg_len = length / segments as f64;
            for s in 0..segments {
                let k = self.pick_kind(walls, TextureKind::Noise);
                let m = self.material(k, Some(density));
                let off = (s as f64 + 0.5) * seg_len - 0.5 * length;
                self.push(Quad::facing(
                    centre + along * off,
                    n,
                    UP,
                    seg_len,
                    size.z,
                    &m,
                ));
            }
        }
    }

    /// Posters hung on the inner side of a room shell.
    fn posters(&mut self, lo: Vec3, hi: Vec3, count: usize, size: (f64, f64)) {
        for _ in 0..count {
            let wall = self.rng.below(4);
            let (w, h) = (
                self.rng.range(size.0, size.1),
                self.rng.range(size.0, size.1),
            );
            let z = self.rng.range(
                lo.z + 0.5 + h * 0.5,
                (hi.z - h * 0.5 - 0.1).max(lo.z + 0.6 + h * 0.5),
            );
            // walls 0/1 face +x/-x (the poster slides along y), 2/3 face
            // +y/-y (it slides along x)
            let (axis, lateral) = if wall < 2 { (0, 1) } else { (1, 0) };
            let mut n = Vec3::zeros();
            let mut centre = Vec3::new(0.0, 0.0, z);
            if wall.is_multiple_of(2) {
                n[axis] = 1.0;
                centre[axis] = lo[axis] + 0.01;
            } else {
                n[axis] = -1.0;
                centre[axis] = hi[axis] - 0.01;
            }
            centre[lateral] = self
                .rng
                .range(lo[lateral] + w, (hi[lateral] - w).max(lo[lateral] + w));
            let m = self.material(TextureKind::Poster, None);
            self.push(Quad::facing(centre, n, UP, w, h, &m));
        }
    }

    /// Try to place `count` upright boxes drawn by `make` inside `[lo, hi]`,
    /// clear of the path.
    #[allow(clippy::too_many_arguments)]
    fn scatter<F>(
        &mut self,
        path: &Path,
        margin: f64,
        count: usize,
        lo: Vec3,
        hi: Vec3,
        kinds: &[TextureKind],
        density: (f64, f64),
        mut make: F,
    ) where
        F: FnMut(&mut Rng) -> (Vec3, f64, f64),
    {
        let mut placed = 0;
        for _ in 0..count * 8 {
            if placed >= count {
                break;
            }
            let (half, yaw, lift) = make(&mut self.rng);
            let x = self
                .rng
                .range(lo.x + half.x, (hi.x - half.x).max(lo.x + half.x + 1e-3));
            let y = self
                .rng
                .range(lo.y + half.y, (hi.y - half.y).max(lo.y + half.y + 1e-3));
            let shape = BoxShape {
                centre: Vec3::new(x, y, lo.z + lift + half.z),
                half,
                rotation: So3::exp(&Vec3::new(0.0, 0.0, yaw)),
            };
            if self.place_box(path, &shape, margin, kinds, density, lift > 0.0) {
                placed += 1;
            }
        }
    }
}

/// Build a world of `family` for `seed` around camera positions given in a
/// z-up frame.
pub fn build(family: WorldFamily, seed: u64, positions: &[Vec3]) -> Scene {
    let path = Path::new(positions);
    let mut b = Builder::new(seed, family);
    let background = match family {
        WorldFamily::Office => office(&mut b, &path),
        WorldFamily::Hall => hall(&mut b, &path),
        WorldFamily::Street => street(&mut b, &path),
        WorldFamily::Clutter => clutter(&mut b, &path),
    };
    Scene {
        quads: b.quads,
        background,
    }
}

/// Build around a trajectory given in any world frame whose gravity "up" is
/// `up` (unit vector in that frame); the scene comes back in that frame.
pub fn build_around(family: WorldFamily, seed: u64, poses: &[Se3], up: &Vec3) -> Scene {
    let align = rotation_taking(up, &UP);
    let positions: Vec<Vec3> = poses.iter().map(|p| align.act(&p.translation)).collect();
    let mut scene = build(family, seed, &positions);
    let back = align.inverse();
    for q in &mut scene.quads {
        q.origin = back.act(&q.origin);
        q.edge_u = back.act(&q.edge_u);
        q.edge_v = back.act(&q.edge_v);
        q.normal = back.act(&q.normal);
        q.dual_u = back.act(&q.dual_u);
        q.dual_v = back.act(&q.dual_v);
    }
    scene
}

/// The smallest rotation taking unit vector `a` to unit vector `b`.
pub fn rotation_taking(a: &Vec3, b: &Vec3) -> So3 {
    let (a, b) = (a.normalize(), b.normalize());
    let axis = a.cross(&b);
    let s = axis.norm();
    let c = a.dot(&b);
    if s < 1e-12 {
        if c > 0.0 {
            return So3::identity();
        }
        let perp = if a.x.abs() < 0.9 {
            Vec3::x()
        } else {
            Vec3::y()
        };
        return So3::exp(&(a.cross(&perp).normalize() * core::f64::consts::PI));
    }
    So3::exp(&(axis / s * libm::atan2(s, c)))
}

/// Size of a room or hall around the path: horizontal padding, floor depth
/// below and ceiling height above the path (random ranges), and the least
/// width and height.
struct Enclosure {
    pad: (f64, f64),
    below: (f64, f64),
    above: (f64, f64),
    min_side: f64,
    min_height: f64,
}

impl Enclosure {
    /// The enclosure's corners around `path`.
    fn around(&self, rng: &mut Rng, path: &Path) -> (Vec3, Vec3) {
        let (p0, p1) = self.pad;
        let mut lo = path.lo - Vec3::new(rng.range(p0, p1), rng.range(p0, p1), 0.0);
        let mut hi = path.hi + Vec3::new(rng.range(p0, p1), rng.range(p0, p1), 0.0);
        lo.z = path.lo.z - rng.range(self.below.0, self.below.1);
        hi.z = (path.hi.z + rng.range(self.above.0, self.above.1)).max(lo.z + self.min_height);
        for k in 0..2 {
            let short = self.min_side - (hi[k] - lo[k]);
            if short > 0.0 {
                lo[k] -= short * 0.5;
                hi[k] += short * 0.5;
            }
        }
        (lo, hi)
    }
}

fn office(b: &mut Builder, path: &Path) -> f32 {
    let (lo, hi) = Enclosure {
        pad: (0.8, 2.5),
        below: (0.5, 1.4),
        above: (0.4, 1.2),
        min_side: 3.0,
        min_height: 2.4,
    }
    .around(&mut b.rng, path);
    use TextureKind::*;
    // no low-texture walls: a wall fills the whole view whenever the camera
    // faces it up close (long stretches with nothing to track, unlike the
    // Vicon room and offices this family stands for); low texture stays on
    // the ceiling and the furniture (six kinds, so the draws stay as before)
    b.room_shell(
        lo,
        hi,
        &[Noise, Concrete, Noise, Bricks, Tiles, Concrete],
        &[Tiles, Concrete, Noise, Metal],
        &[LowTexture, Tiles],
        (150.0, 400.0),
    );
    let n_posters = 3 + b.rng.below(8);
    b.posters(lo, hi, n_posters, (0.4, 1.4));
    let margin = WorldFamily::Office.margin();
    let kinds = [Noise, Poster, Metal, Tiles, LowTexture, Bricks];
    let n = 5 + b.rng.below(10);
    b.scatter(path, margin, n, lo, hi, &kinds, (200.0, 450.0), |r| {
        let yaw = if r.chance(0.7) {
            r.below(4) as f64 * core::f64::consts::FRAC_PI_2
        } else {
            r.range(0.0, 3.2)
        };
        let half = match r.below(4) {
            0 => Vec3::new(r.range(0.5, 0.9), r.range(0.3, 0.4), r.range(0.36, 0.4)), // desk
            1 => Vec3::new(r.range(0.15, 0.25), r.range(0.4, 1.0), r.range(0.8, 1.1)), // shelf
            2 => Vec3::new(r.range(0.2, 0.4), r.range(0.2, 0.4), r.range(0.3, 0.6)),  // cabinet
            _ => Vec3::new(r.range(0.1, 0.3), r.range(0.1, 0.3), r.range(0.1, 0.3)),  // box
        };
        (half, yaw, 0.0)
    });
    // things on desks and floating shelves
    let n = 2 + b.rng.below(6);
    b.scatter(path, margin, n, lo, hi, &kinds, (250.0, 450.0), |r| {
        (
            Vec3::new(r.range(0.1, 0.3), r.range(0.1, 0.3), r.range(0.05, 0.25)),
            r.range(0.0, 3.2),
            r.range(0.7, 1.6),
        )
    });
    0.0
}

fn hall(b: &mut Builder, path: &Path) -> f32 {
    let (lo, hi) = Enclosure {
        pad: (2.0, 6.0),
        below: (0.7, 1.5),
        above: (3.0, 8.0),
        min_side: 12.0,
        min_height: 6.0,
    }
    .around(&mut b.rng, path);
    use TextureKind::*;
    b.room_shell(
        lo,
        hi,
        &[Concrete, Metal, Bricks, LowTexture, Noise],
        &[Concrete, Concrete, Tiles],
        &[Metal, LowTexture, Concrete],
        (40.0, 150.0),
    );
    let n_posters = 2 + b.rng.below(6);
    b.posters(lo, hi, n_posters, (0.8, 2.5));
    let margin = WorldFamily::Hall.margin();
    // pillars on a grid
    let pitch = b.rng.range(5.0, 9.0);
    let side = b.rng.range(0.2, 0.4);
    let pillar_kinds = [Concrete, Metal, Noise];
    let mut x = lo.x + pitch * b.rng.range(0.3, 1.0);
    while x < hi.x - 1.0 {
        let mut y = lo.y + pitch * 0.5;
        while y < hi.y - 1.0 {
            let shape = BoxShape::aabb(
                Vec3::new(x - side, y - side, lo.z),
                Vec3::new(x + side, y + side, hi.z),
            );
            b.place_box(path, &shape, margin, &pillar_kinds, (80.0, 200.0), false);
            y += pitch;
        }
        x += pitch;
    }
    let kinds = [Metal, Noise, Poster, Concrete, Tiles, LowTexture];
    // racks, machines, crates
    let n = 3 + b.rng.below(6);
    b.scatter(path, margin, n, lo, hi, &kinds, (60.0, 200.0), |r| {
        (
            Vec3::new(r.range(0.4, 0.7), r.range(1.5, 4.0), r.range(1.2, 3.0)),
            r.below(2) as f64 * core::f64::consts::FRAC_PI_2,
            0.0,
        )
    });
    let n = 5 + b.rng.below(8);
    b.scatter(path, margin, n, lo, hi, &kinds, (100.0, 300.0), |r| {
        (
            Vec3::new(r.range(0.4, 1.5), r.range(0.4, 1.5), r.range(0.3, 1.5)),
            r.range(0.0, 3.2),
            0.0,
        )
    });
    let n = 10 + b.rng.below(20);
    b.scatter(path, margin, n, lo, hi, &kinds, (150.0, 400.0), |r| {
        let s = r.range(0.25, 0.6);
        (
            Vec3::new(s, s * r.range(0.8, 1.2), s * r.range(0.6, 1.0)),
            r.range(0.0, 3.2),
            0.0,
        )
    });
    // ceiling beams
    let mut x = lo.x + 2.0;
    let beam_z = hi.z - 0.4;
    while x < hi.x - 1.0 {
        let shape = BoxShape::aabb(
            Vec3::new(x - 0.15, lo.y, beam_z - 0.3),
            Vec3::new(x + 0.15, hi.y, beam_z),
        );
        b.place_box(path, &shape, margin, &[Metal], (80.0, 200.0), true);
        x += b.rng.range(3.0, 6.0);
    }
    0.0
}

fn street(b: &mut Builder, path: &Path) -> f32 {
    use TextureKind::*;
    let road_half = b.rng.range(3.5, 6.0);
    let walk = b.rng.range(2.0, 4.0);
    let margin = WorldFamily::Street.margin();
    let cam_height = b.rng.range(1.5, 1.75);
    // ground strips under the path, following its height
    let step = 8.0;
    let mut anchors: Vec<Vec3> = Vec::new();
    for p in &path.points {
        if anchors.last().is_none_or(|a| (p - a).norm() >= step) {
            anchors.push(*p);
        }
    }
    if let Some(last) = path.points.last() {
        if anchors.len() < 2 || anchors.last().is_some_and(|a| (a - last).norm() > 0.5) {
            anchors.push(*last);
        }
    }
    if anchors.len() == 1 {
        anchors.push(anchors[0] + Vec3::x() * 0.5);
    }
    // A forward camera sees tens of metres ahead: a street that ended at the
    // last pose left the final frames looking at empty ground and sky, which
    // no VO can track. The street goes on 64 m along the last heading.
    if let [.., a, c] = anchors.as_slice() {
        let (a, c) = (*a, *c);
        let mut d = c - a;
        d.z = 0.0;
        if d.norm() > 1e-6 {
            let d = d / d.norm();
            for i in 1..=8 {
                anchors.push(c + d * (step * f64::from(i)));
            }
        }
    }
    let road = b.material(Concrete, Some((60.0, 160.0)));
    let side_kind = b.pick_kind(&[Concrete, Tiles, LowTexture], Concrete);
    let side = b.material(side_kind, Some((60.0, 200.0)));
    let far = b.material(LowTexture, Some((20.0, 40.0)));
    for w in anchors.windows(2) {
        let (a, c) = (w[0], w[1]);
        let mut dir = c - a;
        dir.z = 0.0;
        let len = dir.norm();
        if len < 1e-6 {
            continue;
        }
        let dir = dir / len;
        let lat = UP.cross(&dir);
        let ga = a - UP * cam_height;
        let gc = c - UP * cam_height;
        // extend each strip a little so turns leave no gaps
        let (ga, gc) = (ga - dir * 2.0, gc + dir * 2.0);
        let strip = |b: &mut Builder, off0: f64, off1: f64, m: &Material, lift: f64| {
            let o = ga + lat * off1 + UP * lift;
            let q = Quad::new(o, gc - ga, lat * (off0 - off1), m);
            let q = if q.normal.z < 0.0 {
                Quad::new(o + (gc - ga), ga - gc, lat * (off0 - off1), m)
            } else {
                q
            };
            b.push(q);
        };
        strip(b, -road_half, road_half, &road, 0.0);
        strip(b, road_half, road_half + walk, &side, 0.12);
        strip(b, -road_half - walk, -road_half, &side, 0.12);
        strip(b, road_half + walk, road_half + walk + 40.0, &far, 0.0);
        strip(b, -road_half - walk - 40.0, -road_half - walk, &far, 0.0);
    }
    // building rows, parked cars and poles along both sides
    let mut k = 0;
    while k + 1 < anchors.len() {
        let (a, c) = (anchors[k], anchors[k + 1]);
        let mut dir = c - a;
        dir.z = 0.0;
        let len = dir.norm().max(1e-6);
        let dir = dir / len;
        let lat = UP.cross(&dir);
        let yaw = libm::atan2(dir.y, dir.x);
        let ground = a.z - cam_height;
        // an upright box standing on the ground, at a random point along
        // this road segment, `offset` to the side
        let roadside = |rng: &mut Rng, offset: f64, half: Vec3| {
            let c = a + dir * rng.range(0.0, len) + lat * offset;
            (Vec3::new(c.x, c.y, ground + half.z), half)
        };
        for sign in [1.0, -1.0] {
            // building
            if b.rng.chance(0.85) {
                let depth = b.rng.range(8.0, 20.0);
                let length = b.rng.range(6.0, 16.0);
                let height = b.rng.range(5.0, 25.0);
                let off = road_half + walk + b.rng.range(0.0, 3.0) + depth * 0.5;
                let (centre, half) = roadside(
                    &mut b.rng,
                    sign * off,
                    Vec3::new(length * 0.5, depth * 0.5, height * 0.5),
                );
                let shape = BoxShape {
                    centre,
                    half,
                    rotation: So3::exp(&Vec3::new(0.0, 0.0, yaw)),
                };
                if path.clear_of(&shape, road_half + 1.0) {
                    let main = b.pick_kind(&[Facade, Facade, Bricks, Concrete, Noise], Facade);
                    let m = if main == Facade {
                        b.material(main, Some((25.0, 45.0)))
                    } else {
                        b.material(main, Some((40.0, 150.0)))
                    };
                    let mut mats = [m; 6];
                    if b.rng.chance(0.4) {
                        // a shop front: a poster-like face on the street side
                        let p = b.material(Poster, None);
                        mats[if sign > 0.0 { 3 } else { 2 }] = p;
                    }
                    b.push_box(&shape, &mats, false);
                }
            }
            // parked car
            if b.rng.chance(0.45) {
                let half = Vec3::new(
                    b.rng.range(1.9, 2.4),
                    b.rng.range(0.85, 0.95),
                    b.rng.range(0.7, 0.8),
                );
                let (centre, half) = roadside(&mut b.rng, sign * (road_half - 1.1), half);
                let shape = BoxShape {
                    centre,
                    half,
                    rotation: So3::exp(&Vec3::new(0.0, 0.0, yaw + b.rng.range(-0.05, 0.05))),
                };
                let kinds = [Metal, Noise, LowTexture, Poster];
                b.place_box(path, &shape, margin, &kinds, (150.0, 300.0), false);
            }
            // pole or tree trunk
            if b.rng.chance(0.35) {
                let r = b.rng.range(0.1, 0.25);
                let h = b.rng.range(3.0, 7.0);
                let (centre, half) = roadside(
                    &mut b.rng,
                    sign * (road_half + 0.5),
                    Vec3::new(r, r, h * 0.5),
                );
                let shape = BoxShape {
                    centre,
                    half,
                    rotation: So3::exp(&Vec3::new(0.0, 0.0, yaw)),
                };
                let kinds = [Metal, Concrete, Noise];
                if b.place_box(path, &shape, margin, &kinds, (150.0, 300.0), false)
                    && b.rng.chance(0.5)
                {
                    let crown = BoxShape {
                        centre: shape.centre + UP * (h * 0.5 + 1.0),
                        half: Vec3::new(1.2, 1.2, 1.0),
                        rotation: shape.rotation,
                    };
                    b.place_box(path, &crown, margin, &[Noise], (80.0, 200.0), true);
                }
            }
        }
        k += 1;
    }
    b.rng.range(170.0, 235.0) as f32
}

fn clutter(b: &mut Builder, path: &Path) -> f32 {
    use TextureKind::*;
    let rng = &mut b.rng;
    let pad = rng.range(3.0, 10.0);
    let lo = path.lo - Vec3::new(pad, pad, rng.range(1.0, 4.0));
    let hi = path.hi + Vec3::new(pad, pad, rng.range(1.0, 5.0));
    let all = TextureKind::ALL;
    b.room_shell(lo, hi, &all, &all, &all, (40.0, 300.0));
    let margin = WorldFamily::Clutter.margin();
    let volume = (hi - lo).iter().product::<f64>();
    let n = ((volume / 6.0) as usize).clamp(40, 160);
    let mut placed = 0;
    for _ in 0..n * 6 {
        if placed >= n {
            break;
        }
        let c = Vec3::new(
            b.rng.range(lo.x, hi.x),
            b.rng.range(lo.y, hi.y),
            b.rng.range(lo.z, hi.z),
        );
        let rot = So3::exp(&(Vec3::new(b.rng.normal(), b.rng.normal(), b.rng.normal()) * 1.5));
        if b.rng.chance(0.35) {
            // a free-floating two-sided panel
            let kind = b.pick_kind(&all, Noise);
            let m = b.material_for(kind, (100.0, 400.0));
            let (w, h) = (b.rng.range(0.3, 2.5), b.rng.range(0.3, 2.5));
            let n_dir = rot.act(&Vec3::z());
            let mut q = Quad::facing(c, n_dir, rot.act(&Vec3::y()), w, h, &m);
            q.two_sided = true;
            if path.quad_clear(&q, margin) {
                b.push(q);
                placed += 1;
            }
        } else {
            let half = Vec3::new(
                b.rng.range(0.1, 1.5),
                b.rng.range(0.1, 1.5),
                b.rng.range(0.1, 1.5),
            );
            let shape = BoxShape {
                centre: c,
                half,
                rotation: rot,
            };
            if b.place_box(path, &shape, margin, &all, (100.0, 400.0), true) {
                placed += 1;
            }
        }
    }
    b.rng.range(0.0, 60.0) as f32
}
