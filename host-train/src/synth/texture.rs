//! Procedural textures baked into mipmapped greyscale maps.
//!
//! Every texture is generated once per process from a fixed seed and kept in
//! a shared bank ([`texture`]), so building a world per RL episode costs
//! nothing here. Textures are square, power-of-two and tileable (except
//! posters, which are mapped once). Minification samples a box-filtered mip
//! level chosen per pixel, so fine detail does not alias into flickering
//! corners when the camera moves.

use std::sync::OnceLock;

use super::rng::Rng;

/// Side of every texture in the bank, texels.
pub const TEXTURE_SIZE: usize = 512;
/// `log2(TEXTURE_SIZE)`: also the coarsest (1x1) mip level.
pub(crate) const LOG2_SIZE: u32 = 9;
/// Variants baked per [`TextureKind`].
pub const VARIANTS: usize = 8;
/// Pixels per chunk of the rasteriser's span loops and of the chunked
/// sampler: short enough for stack scratch, long enough for the
/// fixed-trip-count inner loops to vectorise.
pub(crate) const CHUNK: usize = 32;

/// What a texture looks like; decides how well a VO can track on it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TextureKind {
    /// Multi-octave value noise, high contrast (rich, easy to track).
    Noise,
    /// Very smooth, low-contrast noise (painted plaster: hard to track).
    LowTexture,
    /// Bricks in running bond with mortar lines.
    Bricks,
    /// Square tiles with grout, shaded per tile.
    Tiles,
    /// Posters: rectangles, blobs and text-like strokes (fine detail).
    Poster,
    /// Building facade: wall with a grid of windows.
    Facade,
    /// Concrete / asphalt: fine grain with stains and specks.
    Concrete,
    /// Brushed metal with streaks and rivets (machine hall).
    Metal,
}

impl TextureKind {
    /// All kinds, in bank order.
    pub const ALL: [TextureKind; 8] = [
        TextureKind::Noise,
        TextureKind::LowTexture,
        TextureKind::Bricks,
        TextureKind::Tiles,
        TextureKind::Poster,
        TextureKind::Facade,
        TextureKind::Concrete,
        TextureKind::Metal,
    ];

    fn index(self) -> usize {
        self as usize
    }
}

/// Storage of one texture: every mip level, each stored with one extra
/// (wrapped) column and row, padded to a power of two, so a texel index
/// masked by `DATA_LEN - 1` is provably in bounds (the compiler drops the
/// per-sample bounds checks) and a bilinear sample reads two adjacent
/// texel pairs, never wrapping inside a pair.
const DATA_LEN: usize = 1 << (2 * LOG2_SIZE + 1);

/// A square greyscale texture with its full mip chain.
#[derive(Clone, Debug)]
pub struct Texture {
    /// All levels back to back, level 0 first, each `(size + 1)^2` texels
    /// (row `size` repeats row 0, column `size` column 0), zero padded to
    /// `DATA_LEN + 1` (the pair at the last masked index is in bounds).
    data: Box<[u8; DATA_LEN + 1]>,
    /// Start of each level in `data`.
    offsets: [usize; LOG2_SIZE as usize + 1],
}

/// Per-chunk arrays of [`Texture::sample_chunk`], kept across calls so
/// that no call initialises them.
#[derive(Clone, Debug, Default)]
pub(crate) struct SampleScratch {
    ax: [f32; CHUNK],
    ay: [f32; CHUNK],
    idx: [u32; CHUNK],
    top: [u32; CHUNK],
    bot: [u32; CHUNK],
}

/// `1.5 * 2^23`: adding it to an `f32` of magnitude below `2^22` leaves
/// `round(x)` in the low mantissa bits.
const MAGIC: f32 = 12_582_912.0;

/// `round(x)` for `|x| < 2^22` (anything else gives some integer, never
/// a failure): the rounding trick, which vectorises on baseline SSE2
/// where a saturating `as i32` does not.
#[inline(always)]
pub(crate) fn round_small(x: f32) -> i32 {
    ((x + MAGIC).to_bits() as i32).wrapping_sub(MAGIC.to_bits() as i32)
}

impl Texture {
    /// Bake a texture from `TEXTURE_SIZE^2` level-0 values in `[0, 1]`
    /// (row-major); missing values read as 0.
    pub fn from_values(values: &[f32]) -> Self {
        let mut level: Vec<u8> = values
            .iter()
            .take(TEXTURE_SIZE * TEXTURE_SIZE)
            .map(|v| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8)
            .collect();
        level.resize(TEXTURE_SIZE * TEXTURE_SIZE, 0);
        let mut data = Vec::with_capacity(DATA_LEN + 1);
        let mut offsets = [0usize; LOG2_SIZE as usize + 1];
        let mut size = TEXTURE_SIZE;
        for (l, offset) in offsets.iter_mut().enumerate() {
            *offset = data.len();
            for y in 0..=size {
                let row = &level[(y % size) * size..][..size];
                data.extend_from_slice(row);
                data.push(row[0]);
            }
            if l == LOG2_SIZE as usize {
                break;
            }
            let half = size / 2;
            let mut next = Vec::with_capacity(half * half);
            for y in 0..half {
                for x in 0..half {
                    let p = 2 * y * size + 2 * x;
                    let s = level[p] as u32
                        + level[p + 1] as u32
                        + level[p + size] as u32
                        + level[p + size + 1] as u32;
                    next.push(((s + 2) / 4) as u8);
                }
            }
            level = next;
            size = half;
        }
        data.resize(DATA_LEN + 1, 0);
        // the padded levels fill about 1.34 x level 0 < DATA_LEN, so the
        // length is exact
        let data = data
            .into_boxed_slice()
            .try_into()
            .expect("texture storage resized to DATA_LEN + 1");
        Self { data, offsets }
    }

    /// Number of mip levels.
    pub fn levels(&self) -> usize {
        self.offsets.len()
    }

    /// Bilinear sample at level-0 texel coordinates `(u, v)` (texel centres
    /// at `+0.5`) from mip `level`, wrapping around the edges; weights are
    /// quantised to 1/256 of a texel.
    pub fn sample(&self, u: f64, v: f64, level: usize) -> f32 {
        let fixed = |x: f64| ((x * 256.0).round() as i64) as i32;
        self.sample_fixed(fixed(u), fixed(v), level.min(LOG2_SIZE as usize) as u32)
    }

    /// [`Texture::sample`] at fixed-point coordinates `round(256 u)`,
    /// `round(256 v)`.
    pub fn sample_fixed(&self, fu: i32, fv: i32, level: u32) -> f32 {
        let mut out = [0f32; CHUNK];
        let mut scratch = SampleScratch::default();
        self.sample_chunk(&[fu; CHUNK], &[fv; CHUNK], level, &mut out, &mut scratch);
        out[0]
    }

    /// [`Texture::sample_fixed`] of `CHUNK` pixels that share one mip level,
    /// in passes that vectorise (addressing, then the loads, then the
    /// lerps), into `out`; `s` is scratch space.
    #[inline(always)]
    pub(crate) fn sample_chunk(
        &self,
        fu: &[i32; CHUNK],
        fv: &[i32; CHUNK],
        level: u32,
        out: &mut [f32; CHUNK],
        s: &mut SampleScratch,
    ) {
        // 32-bit addressing (DATA_LEN < 2^32): four lanes per SSE register;
        // shifts, not multiplies (SSE2 has no 32-bit vector multiply)
        let level = level.min(LOG2_SIZE);
        let log2 = LOG2_SIZE - level;
        let mask = (1u32 << log2) - 1;
        let base = self.offsets[level as usize] as u32;
        let wrap = DATA_LEN as u32 - 1;
        for k in 0..CHUNK {
            // the arithmetic shift floors negative coordinates too and
            // masking wraps, so even far-off coordinates index safely
            let x = (fu[k] >> level).wrapping_sub(128);
            let y = (fv[k] >> level).wrapping_sub(128);
            s.ax[k] = (x & 255) as f32 * (1.0 / 256.0);
            s.ay[k] = (y & 255) as f32 * (1.0 / 256.0);
            let x0 = (x >> 8) as u32 & mask;
            let y0 = (y >> 8) as u32 & mask;
            // row stride is size + 1
            s.idx[k] = (base + (y0 << log2) + y0 + x0) & wrap;
        }
        let stride = (1usize << log2) + 1;
        let d = &*self.data;
        // one 16-bit load per texel pair
        for k in 0..CHUNK {
            let p0 = s.idx[k] as usize & (DATA_LEN - 1);
            let p1 = (p0 + stride) & (DATA_LEN - 1);
            s.top[k] = u16::from_le_bytes([d[p0], d[p0 + 1]]) as u32;
            s.bot[k] = u16::from_le_bytes([d[p1], d[p1 + 1]]) as u32;
        }
        for (k, out) in out.iter_mut().enumerate() {
            let (t00, t10) = ((s.top[k] & 255) as f32, (s.top[k] >> 8) as f32);
            let (t01, t11) = ((s.bot[k] & 255) as f32, (s.bot[k] >> 8) as f32);
            let top = t00 + (t10 - t00) * s.ax[k];
            let bot = t01 + (t11 - t01) * s.ax[k];
            *out = top + (bot - top) * s.ay[k];
        }
    }

    /// The texel `(x, y)` of level 0 (wrapping).
    pub fn texel(&self, x: i64, y: i64) -> u8 {
        let m = TEXTURE_SIZE as i64 - 1;
        self.data[((y & m) as usize) * (TEXTURE_SIZE + 1) + (x & m) as usize]
    }

    /// Mean of the texture (its 1x1 mip level).
    pub fn mean(&self) -> f32 {
        self.data[self.offsets[LOG2_SIZE as usize]] as f32
    }
}

static BANK: [OnceLock<Texture>; TextureKind::ALL.len() * VARIANTS] =
    [const { OnceLock::new() }; TextureKind::ALL.len() * VARIANTS];

/// The shared texture `variant` (taken modulo [`VARIANTS`]) of `kind`,
/// baked on first use.
pub fn texture(kind: TextureKind, variant: usize) -> &'static Texture {
    let variant = variant % VARIANTS;
    let slot = kind.index() * VARIANTS + variant;
    BANK[slot].get_or_init(|| bake(kind, variant as u64))
}

/// Bake every texture of the bank now, in parallel, so that later frames
/// (e.g. the first episodes of RL envs) never pay for baking.
pub fn bake_all() {
    use rayon::prelude::*;
    (0..TextureKind::ALL.len() * VARIANTS)
        .into_par_iter()
        .for_each(|slot| {
            texture(TextureKind::ALL[slot / VARIANTS], slot % VARIANTS);
        });
}

/// Generate a texture of `kind` for `variant` (deterministic).
pub fn bake(kind: TextureKind, variant: u64) -> Texture {
    let mut rng = Rng::derive(0x7E47_0000 + kind.index() as u64, variant);
    let mut canvas = Canvas::new(TEXTURE_SIZE);
    match kind {
        TextureKind::Noise => noise_texture(&mut canvas, &mut rng),
        TextureKind::LowTexture => low_texture(&mut canvas, &mut rng),
        TextureKind::Bricks => bricks(&mut canvas, &mut rng),
        TextureKind::Tiles => tiles(&mut canvas, &mut rng),
        TextureKind::Poster => poster(&mut canvas, &mut rng),
        TextureKind::Facade => facade(&mut canvas, &mut rng),
        TextureKind::Concrete => concrete(&mut canvas, &mut rng),
        TextureKind::Metal => metal(&mut canvas, &mut rng),
    }
    Texture::from_values(&canvas.v)
}

/// A float drawing surface, values nominally in `[0, 1]`.
struct Canvas {
    n: usize,
    v: Vec<f32>,
}

impl Canvas {
    fn new(n: usize) -> Self {
        Self {
            n,
            v: vec![0.0; n * n],
        }
    }

    fn fill(&mut self, value: f32) {
        self.v.iter_mut().for_each(|p| *p = value);
    }

    /// Filled axis-aligned rectangle (wrapping coordinates).
    fn rect(&mut self, x0: i64, y0: i64, w: i64, h: i64, value: f32) {
        let m = self.n as i64 - 1;
        for y in y0..y0 + h.max(0) {
            for x in x0..x0 + w.max(0) {
                self.v[((y & m) as usize) * self.n + (x & m) as usize] = value;
            }
        }
    }

    /// Filled ellipse (wrapping coordinates).
    fn ellipse(&mut self, cx: f64, cy: f64, rx: f64, ry: f64, value: f32) {
        let m = self.n as i64 - 1;
        let (rx, ry) = (rx.max(0.5), ry.max(0.5));
        for y in (cy - ry).floor() as i64..=(cy + ry).ceil() as i64 {
            for x in (cx - rx).floor() as i64..=(cx + rx).ceil() as i64 {
                let dx = (x as f64 + 0.5 - cx) / rx;
                let dy = (y as f64 + 0.5 - cy) / ry;
                if dx * dx + dy * dy <= 1.0 {
                    self.v[((y & m) as usize) * self.n + (x & m) as usize] = value;
                }
            }
        }
    }

    /// Add `amp * fbm` (tileable value noise) to the canvas.
    fn add_noise(&mut self, rng: &mut Rng, period: usize, octaves: usize, gain: f32, amp: f32) {
        let mut period = period.clamp(2, self.n);
        let mut a = amp;
        for _ in 0..octaves {
            let lattice = Lattice::new(rng, self.n / period);
            for y in 0..self.n {
                for x in 0..self.n {
                    let v = lattice.at(
                        (x as f32 + 0.5) / period as f32,
                        (y as f32 + 0.5) / period as f32,
                    );
                    self.v[y * self.n + x] += a * (v - 0.5);
                }
            }
            if period <= 2 {
                break;
            }
            period /= 2;
            a *= gain;
        }
    }

    /// Stretch values linearly so the 1st..99th percentiles map to `[lo, hi]`.
    fn normalise(&mut self, lo: f32, hi: f32) {
        let mut sorted = self.v.clone();
        sorted.sort_unstable_by(|a, b| a.total_cmp(b));
        let p_lo = sorted[sorted.len() / 100];
        let p_hi = sorted[sorted.len() - 1 - sorted.len() / 100];
        let span = (p_hi - p_lo).max(1e-6);
        for p in &mut self.v {
            *p = lo + (hi - lo) * (*p - p_lo) / span;
        }
    }
}

/// A periodic grid of random values with smooth interpolation.
struct Lattice {
    cells: usize,
    values: Vec<f32>,
}

impl Lattice {
    fn new(rng: &mut Rng, cells: usize) -> Self {
        let cells = cells.max(1);
        let values = (0..cells * cells).map(|_| rng.f64() as f32).collect();
        Self { cells, values }
    }

    fn at(&self, x: f32, y: f32) -> f32 {
        let (xf, yf) = (x.floor(), y.floor());
        let (fx, fy) = (x - xf, y - yf);
        let sx = fx * fx * (3.0 - 2.0 * fx);
        let sy = fy * fy * (3.0 - 2.0 * fy);
        let c = self.cells;
        let x0 = (xf as usize) % c;
        let y0 = (yf as usize) % c;
        let (x1, y1) = ((x0 + 1) % c, (y0 + 1) % c);
        let v = |x: usize, y: usize| self.values[y * c + x];
        let top = v(x0, y0) + (v(x1, y0) - v(x0, y0)) * sx;
        let bot = v(x0, y1) + (v(x1, y1) - v(x0, y1)) * sx;
        top + (bot - top) * sy
    }
}

fn noise_texture(c: &mut Canvas, rng: &mut Rng) {
    let period = [16, 32, 64, 128][rng.below(4)];
    let gain = rng.range(0.45, 0.7) as f32;
    c.add_noise(rng, period, 6, gain, 1.0);
    let lo = rng.range(0.0, 0.2) as f32;
    c.normalise(lo, lo + rng.range(0.6, 0.8) as f32);
}

fn low_texture(c: &mut Canvas, rng: &mut Rng) {
    c.fill(0.0);
    c.add_noise(rng, 256, 3, 0.4, 1.0);
    let mid = rng.range(0.45, 0.8) as f32;
    let half = rng.range(0.01, 0.04) as f32;
    c.normalise(mid - half, mid + half);
}

fn bricks(c: &mut Canvas, rng: &mut Rng) {
    let n = c.n as i64;
    let rows = [8, 16, 16, 32][rng.below(4)] as i64;
    let bh = n / rows;
    let bw = bh * 2;
    let mortar = (bh / 8).max(1);
    let mortar_v = rng.range(0.6, 0.85) as f32;
    let base = rng.range(0.25, 0.5);
    c.fill(mortar_v);
    for r in 0..rows {
        let shift = if r % 2 == 0 { 0 } else { bw / 2 };
        for k in 0..n / bw {
            let v = (base + rng.range(-0.12, 0.12)) as f32;
            c.rect(k * bw + shift, r * bh, bw - mortar, bh - mortar, v);
        }
    }
    c.add_noise(rng, 16, 3, 0.5, 0.12);
}

fn tiles(c: &mut Canvas, rng: &mut Rng) {
    let n = c.n as i64;
    let count = [4, 8, 8, 16][rng.below(4)] as i64;
    let tile = n / count;
    let grout = (tile / 16).max(1);
    let checker = rng.chance(0.4);
    let (a, b) = (rng.range(0.2, 0.45) as f32, rng.range(0.55, 0.85) as f32);
    c.fill(rng.range(0.3, 0.6) as f32);
    for ty in 0..count {
        for tx in 0..count {
            let base = if checker && (tx + ty) % 2 == 1 { a } else { b };
            let v = base + rng.range(-0.05, 0.05) as f32;
            c.rect(
                tx * tile + grout,
                ty * tile + grout,
                tile - grout,
                tile - grout,
                v,
            );
        }
    }
    c.add_noise(rng, 32, 3, 0.5, 0.06);
}

fn poster(c: &mut Canvas, rng: &mut Rng) {
    let n = c.n as f64;
    c.fill(rng.range(0.55, 0.95) as f32);
    c.add_noise(rng, 128, 2, 0.5, 0.1);
    // shapes: rectangles and blobs of random shade
    for _ in 0..rng.below(12) + 4 {
        let v = rng.range(0.0, 1.0) as f32;
        if rng.chance(0.5) {
            let (w, h) = (rng.range(0.05, 0.4) * n, rng.range(0.05, 0.3) * n);
            c.rect(
                rng.range(0.0, n - w) as i64,
                rng.range(0.0, n - h) as i64,
                w as i64,
                h as i64,
                v,
            );
        } else {
            let r = rng.range(0.02, 0.15) * n;
            c.ellipse(
                rng.range(r, n - r),
                rng.range(r, n - r),
                r,
                r * rng.range(0.5, 1.5),
                v,
            );
        }
    }
    // lines of text-like strokes
    let ink = rng.range(0.0, 0.2) as f32;
    let lines = rng.below(14) + 4;
    let mut y = rng.range(0.05, 0.3) * n;
    for _ in 0..lines {
        let h = rng.range(6.0, 16.0);
        if y + h > n - 8.0 {
            break;
        }
        let mut x = rng.range(8.0, 40.0);
        let right = n - rng.range(8.0, 60.0);
        while x < right {
            let word = rng.below(7) + 2;
            for _ in 0..word {
                let w = h * rng.range(0.45, 0.7);
                let t = (h / 6.0).max(1.0) as i64;
                for _ in 0..rng.below(3) + 1 {
                    match rng.below(3) {
                        0 => c.rect(
                            (x + rng.range(0.0, w - t as f64)) as i64,
                            y as i64,
                            t,
                            h as i64,
                            ink,
                        ),
                        1 => c.rect(
                            x as i64,
                            (y + rng.range(0.0, h - t as f64)) as i64,
                            w as i64,
                            t,
                            ink,
                        ),
                        _ => c.ellipse(x + w * 0.5, y + h * 0.5, w * 0.4, h * 0.4, ink),
                    }
                }
                x += w * 1.25;
            }
            x += h;
        }
        y += h * rng.range(1.4, 2.2);
    }
    // a frame around the poster
    let f = rng.range(3.0, 12.0) as i64;
    let fv = rng.range(0.0, 0.3) as f32;
    let ni = n as i64;
    c.rect(0, 0, ni, f, fv);
    c.rect(0, ni - f, ni, f, fv);
    c.rect(0, 0, f, ni, fv);
    c.rect(ni - f, 0, f, ni, fv);
}

fn facade(c: &mut Canvas, rng: &mut Rng) {
    let n = c.n as i64;
    c.fill(0.0);
    c.add_noise(rng, 64, 4, 0.5, 0.3);
    let base = rng.range(0.35, 0.75) as f32;
    c.v.iter_mut().for_each(|p| *p += base);
    let floors = [2, 4][rng.below(2)] as i64;
    let cols = [2, 4, 4, 8][rng.below(4)] as i64;
    let (fh, cw) = (n / floors, n / cols);
    let ww = (cw as f64 * rng.range(0.35, 0.7)) as i64;
    let wh = (fh as f64 * rng.range(0.35, 0.6)) as i64;
    let frame = rng.range(0.75, 0.95) as f32;
    for fy in 0..floors {
        for fx in 0..cols {
            let x0 = fx * cw + (cw - ww) / 2;
            let y0 = fy * fh + (fh - wh) / 2;
            c.rect(x0 - 3, y0 - 3, ww + 6, wh + 6, frame);
            let glass = if rng.chance(0.15) {
                rng.range(0.7, 0.9)
            } else {
                rng.range(0.05, 0.3)
            } as f32;
            c.rect(x0, y0, ww, wh, glass);
            // mullion
            c.rect(x0 + ww / 2 - 1, y0, 3, wh, frame);
        }
    }
}

fn concrete(c: &mut Canvas, rng: &mut Rng) {
    c.fill(0.0);
    c.add_noise(rng, 4, 2, 0.6, 0.5);
    c.add_noise(rng, 128, 3, 0.5, 0.6);
    for _ in 0..rng.below(200) + 100 {
        let v = rng.range(0.0, 1.0) as f32 - 0.5;
        let r = rng.range(0.7, 3.0);
        c.ellipse(
            rng.range(0.0, c.n as f64),
            rng.range(0.0, c.n as f64),
            r,
            r,
            v,
        );
    }
    let mid = rng.range(0.3, 0.6) as f32;
    let half = rng.range(0.12, 0.25) as f32;
    c.normalise(mid - half, mid + half);
}

fn metal(c: &mut Canvas, rng: &mut Rng) {
    let n = c.n;
    c.fill(0.0);
    // streaks: noise varying fast across, slow along
    let lattice = Lattice::new(rng, 128);
    for y in 0..n {
        for x in 0..n {
            let v = lattice.at(x as f32 / 4.0, y as f32 / 128.0);
            c.v[y * n + x] = 0.3 * v;
        }
    }
    c.add_noise(rng, 128, 2, 0.5, 0.4);
    let pitch = [32, 64, 128][rng.below(3)] as i64;
    let panels = rng.chance(0.6);
    let ni = n as i64;
    for y in (pitch / 2..ni).step_by(pitch as usize) {
        for x in (pitch / 2..ni).step_by(pitch as usize) {
            c.ellipse(x as f64, y as f64, 3.0, 3.0, 0.6);
        }
    }
    if panels {
        for k in (0..ni).step_by((pitch * 2) as usize) {
            c.rect(k, 0, 2, ni, -0.4);
            c.rect(0, k, ni, 2, -0.4);
        }
    }
    let mid = rng.range(0.35, 0.6) as f32;
    c.normalise(mid - 0.25, mid + 0.25);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn textures_are_deterministic_and_have_the_intended_contrast() {
        let a = bake(TextureKind::Noise, 3);
        let b = bake(TextureKind::Noise, 3);
        assert_eq!(a.data, b.data);
        let level0 = |t: &Texture| -> Vec<u8> {
            (0..TEXTURE_SIZE as i64 * TEXTURE_SIZE as i64)
                .map(|p| t.texel(p % TEXTURE_SIZE as i64, p / TEXTURE_SIZE as i64))
                .collect()
        };
        let std = |t: &Texture| {
            let l0 = &level0(t);
            let m = l0.iter().map(|&v| v as f64).sum::<f64>() / l0.len() as f64;
            (l0.iter().map(|&v| (v as f64 - m).powi(2)).sum::<f64>() / l0.len() as f64).sqrt()
        };
        let rich = std(&a);
        let low = std(&bake(TextureKind::LowTexture, 3));
        assert!(rich > 30.0, "noise std {rich}");
        assert!(low < 8.0, "low-texture std {low}");
    }

    #[test]
    fn mip_levels_average_and_sampling_hits_texel_centres() {
        let t = texture(TextureKind::Tiles, 1);
        let level0 = |t: &Texture| -> Vec<u8> {
            (0..TEXTURE_SIZE as i64 * TEXTURE_SIZE as i64)
                .map(|p| t.texel(p % TEXTURE_SIZE as i64, p / TEXTURE_SIZE as i64))
                .collect()
        };
        assert_eq!(t.levels(), 10);
        // at a texel centre, bilinear sampling returns the texel itself
        for (x, y) in [(0i64, 0i64), (17, 300), (511, 511)] {
            let s = t.sample(x as f64 + 0.5, y as f64 + 0.5, 0);
            assert_eq!(s, t.texel(x, y) as f32);
        }
        // the coarsest level is the mean of level 0 (up to rounding)
        let l0 = &level0(t);
        let mean = l0.iter().map(|&v| v as f64).sum::<f64>() / l0.len() as f64;
        assert!((t.mean() as f64 - mean).abs() < 2.0);
    }
}
