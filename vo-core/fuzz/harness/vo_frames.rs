//! The `vo_frames` fuzz harness, shared by the cargo-fuzz target
//! (`fuzz_targets/vo_frames.rs`) and the seed-corpus test
//! (`vo-core/tests/fuzz_seeds.rs`): a short sequence of small frames whose
//! size, camera, configuration, motion, decisions and pixels all come from
//! the input. The VO must return (a report or a typed error) on every input:
//! no panic, no hang, no allocation.

use vo_core::{
    storage_bytes, Camera, Config, Decisions, Distortion, ImageView, InitMode, KeyframeHeuristic,
    Se3, So3, Vec3, Vo, GRID_CELL_SIZES,
};

/// Smallest side the harness generates (below the VO's minimum of 96 only
/// by a few pixels, to cover the size check).
pub const MIN_SIDE: usize = 92;
/// Largest side the harness generates ("small images": fast executions).
pub const MAX_SIDE: usize = 111;
/// Most frames per input.
pub const MAX_FRAMES: usize = 3;

/// Input bytes, read front to back; zeros once they run out.
struct Input<'a>(&'a [u8]);

impl Input<'_> {
    fn u8(&mut self) -> u8 {
        match self.0.split_first() {
            Some((&b, rest)) => {
                self.0 = rest;
                b
            }
            None => 0,
        }
    }
    fn i8(&mut self) -> i8 {
        self.u8() as i8
    }
    fn u16(&mut self) -> u16 {
        u16::from_le_bytes([self.u8(), self.u8()])
    }
    fn f64(&mut self) -> f64 {
        let mut b = [0u8; 8];
        for v in &mut b {
            *v = self.u8();
        }
        f64::from_le_bytes(b)
    }
}

/// The camera: mostly plausible (so the VO gets past validation), at times
/// raw bit patterns (NaN, infinities, negative focal lengths).
fn camera(inp: &mut Input, w: usize, h: usize) -> Camera {
    let mode = inp.u8();
    let (fx, fy, cx, cy) = if mode & 0x80 != 0 {
        (inp.f64(), inp.f64(), inp.f64(), inp.f64())
    } else {
        let f = 30.0 + f64::from(inp.u8()) * 2.0;
        let fy = f * (1.0 + f64::from(inp.i8()) / 512.0);
        let cx = w as f64 / 2.0 + f64::from(inp.i8()) / 8.0;
        let cy = h as f64 / 2.0 + f64::from(inp.i8()) / 8.0;
        (f, fy, cx, cy)
    };
    let mut c = Camera::pinhole(w as u32, h as u32, fx, fy, cx, cy);
    let k = |inp: &mut Input| f64::from(inp.i8()) / 256.0;
    c.distortion = match mode % 4 {
        1 => Distortion::RadTan {
            k1: k(inp),
            k2: k(inp),
            p1: k(inp) / 16.0,
            p2: k(inp) / 16.0,
            k3: k(inp),
        },
        2 => Distortion::Equidistant {
            k1: k(inp),
            k2: k(inp),
            k3: k(inp),
            k4: k(inp),
        },
        3 => Distortion::RadTan {
            k1: inp.f64(),
            k2: 0.0,
            p1: 0.0,
            p2: 0.0,
            k3: 0.0,
        },
        _ => Distortion::None,
    };
    c
}

/// The configuration: defaults with a few fields from the input, and one
/// field set by name to an arbitrary value (which `Config::set` may refuse).
fn config(inp: &mut Input) -> Config {
    let mut cfg = Config::default();
    let b = inp.u8();
    cfg.init = if b & 1 == 0 {
        InitMode::GroundTruth
    } else {
        InitMode::TwoView
    };
    cfg.heuristic = if b & 2 == 0 {
        KeyframeHeuristic::Svo
    } else {
        KeyframeHeuristic::Dso
    };
    cfg.motion_prior = b & 4 != 0;
    cfg.grid_cell_px = GRID_CELL_SIZES[usize::from(inp.u8()) % GRID_CELL_SIZES.len()];
    cfg.fast_threshold = inp.u8();
    cfg.init_max_frames = u16::from(inp.u8() % 8);
    let field = usize::from(inp.u8());
    let value = if field & 0x80 != 0 {
        inp.f64()
    } else {
        f64::from(inp.i8())
    };
    if let Some(name) = Config::FIELDS.get(field % Config::FIELDS.len()) {
        // a refused value leaves `cfg` as it was, or re-validation fails
        // and `Vo::new` refuses it: both are fine
        let _ = cfg.set(name, value);
    }
    cfg
}

/// Run the VO over the frames described by `data`.
pub fn run(data: &[u8]) {
    let mut inp = Input(data);
    let span = MAX_SIDE - MIN_SIDE + 1;
    let w = MIN_SIDE + usize::from(inp.u8()) % span;
    let h = MIN_SIDE + usize::from(inp.u8()) % span;
    let frames = 1 + usize::from(inp.u8()) % MAX_FRAMES;
    let cam = camera(&mut inp, w, h);
    let cfg = config(&mut inp);
    // per frame: shift (dx, dy), gain, decisions, ground-truth step
    let mut motion = [[0u8; 6]; MAX_FRAMES];
    for m in motion.iter_mut().take(frames) {
        for v in m.iter_mut() {
            *v = inp.u8();
        }
    }
    let raw_grid = inp.u16();
    // the rest is the texture, tiled over the frame (a constant grey when empty)
    let texture = inp.0;
    let mut storage = std::vec![0u8; storage_bytes(MAX_SIDE, MAX_SIDE)];
    let Ok(mut vo) = Vo::<_>::new(cam, cfg, &mut storage[..]) else {
        return;
    };
    let mut pixels = std::vec![0u8; w * h];
    let (mut ox, mut oy) = (0i64, 0i64);
    for (k, m) in motion.iter().take(frames).enumerate() {
        ox += i64::from(m[0] as i8 / 8);
        oy += i64::from(m[1] as i8 / 8);
        let gain = 0.75 + f32::from(m[2]) / 512.0;
        for y in 0..h {
            for x in 0..w {
                let v = if texture.is_empty() {
                    128
                } else {
                    let (tx, ty) = (x as i64 + ox, y as i64 + oy);
                    // 2x2 blocks of texels so KLT has gradients to follow
                    let idx =
                        (ty.div_euclid(2) * 64 + tx.div_euclid(2)).rem_euclid(texture.len() as i64);
                    texture[idx as usize]
                };
                pixels[y * w + x] = (f32::from(v) * gain).min(255.0) as u8;
            }
        }
        let Ok(img) = ImageView::new(&pixels, w, h) else {
            return;
        };
        let gt = Se3::new(
            So3::exp(&Vec3::new(
                0.0,
                f64::from(m[3] as i8) * 1e-3 * k as f64,
                0.0,
            )),
            Vec3::new(
                -0.01 * ox as f64,
                -0.01 * oy as f64,
                f64::from(m[4] as i8) * 1e-3,
            ),
        );
        let gt = (m[5] & 1 == 0).then_some(gt);
        let decisions = Decisions {
            keyframe: match m[5] >> 1 & 3 {
                0 => None,
                1 => Some(true),
                _ => Some(false),
            },
            grid_cell_px: match m[5] >> 3 & 3 {
                0 => None,
                1 => Some(raw_grid),
                _ => Some(GRID_CELL_SIZES[usize::from(m[5] >> 5) % GRID_CELL_SIZES.len()]),
            },
        };
        let t = 0.05 * k as f64;
        let result = if m[5] & 0x80 != 0 {
            vo.track(img, t, gt.as_ref())
                .map(|_| ())
                .and_then(|()| vo.decide(decisions).map(|_| ()))
        } else {
            vo.process(img, t, decisions, gt.as_ref()).map(|_| ())
        };
        if result.is_err() && m[4] & 1 == 0 {
            return;
        }
    }
}
