//! From logits to [`vo_core::Decisions`]: argmax per head, or sampling with
//! a caller-supplied random number generator. [`Action::decisions`] is the
//! one mapping from head indices to decisions (`vo-core` knows nothing of
//! agent heads).

use vo_core::Decisions;

use crate::dims::{N_GRID, N_KEYFRAME, N_LOGITS};

/// A source of uniform 32-bit random numbers supplied by the caller.
pub trait Rng {
    /// The next uniformly distributed `u32`.
    fn next_u32(&mut self) -> u32;

    /// A uniform float in `[0, 1)` with 24 random bits.
    fn next_f32(&mut self) -> f32 {
        (self.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
    }
}

/// PCG32 (XSH-RR, O'Neill 2014): vo-core's generator, so the VO's RANSAC
/// and the agent's sampling share one implementation.
pub type Pcg32 = vo_core::rng::Rng;

impl Rng for vo_core::rng::Rng {
    fn next_u32(&mut self) -> u32 {
        vo_core::rng::Rng::next_u32(self)
    }
}

/// Index of the largest value; the first on ties; NaN never wins (an
/// all-NaN slice gives 0).
pub fn argmax(values: &[f32]) -> usize {
    let mut best = 0;
    let mut best_v = f32::NEG_INFINITY;
    for (i, &v) in values.iter().enumerate() {
        if v > best_v {
            best = i;
            best_v = v;
        }
    }
    best
}

/// Samples an index from `softmax(logits)` with one uniform draw. Non-finite
/// logits get probability 0; if none is finite, returns [`argmax`].
pub fn sample_softmax<R: Rng + ?Sized>(logits: &[f32], rng: &mut R) -> usize {
    let max = logits
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(f32::NEG_INFINITY, f32::max);
    if !max.is_finite() {
        return argmax(logits);
    }
    let weight = |v: f32| {
        if v.is_finite() {
            libm::expf(v - max)
        } else {
            0.0
        }
    };
    let total: f32 = logits.iter().map(|&v| weight(v)).sum();
    let target = rng.next_f32() * total;
    let mut acc = 0.0f32;
    let mut last = 0;
    for (i, &v) in logits.iter().enumerate() {
        let w = weight(v);
        if w > 0.0 {
            last = i;
            acc += w;
            if target < acc {
                return i;
            }
        }
    }
    last
}

/// The two head indices of a logit vector (the default: no keyframe, the
/// first grid cell).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Action {
    /// Keyframe head: 0 = no keyframe, 1 = keyframe.
    pub keyframe: usize,
    /// Grid head: index into the blob's grid cell table.
    pub grid: usize,
}

impl Action {
    /// Deterministic action: argmax of each head.
    pub fn argmax(logits: &[f32; N_LOGITS]) -> Action {
        let (kf, grid) = logits.split_at(N_KEYFRAME);
        Action {
            keyframe: argmax(kf),
            grid: argmax(grid),
        }
    }

    /// Stochastic action: each head sampled from its softmax (keyframe head
    /// first, one draw per head).
    pub fn sample<R: Rng + ?Sized>(logits: &[f32; N_LOGITS], rng: &mut R) -> Action {
        let (kf, grid) = logits.split_at(N_KEYFRAME);
        let keyframe = sample_softmax(kf, rng);
        Action {
            keyframe,
            grid: sample_softmax(grid, rng),
        }
    }

    /// The VO decisions: keyframe head 0 = no, 1 = yes; grid head through
    /// `grid_cell_px` (the blob's table, by default
    /// `vo_core::GRID_CELL_SIZES`). Out-of-range indices leave that decision
    /// to the VO's heuristic.
    pub fn decisions(&self, grid_cell_px: &[u16; N_GRID]) -> Decisions {
        Decisions {
            keyframe: match self.keyframe {
                0 => Some(false),
                1 => Some(true),
                _ => None,
            },
            grid_cell_px: grid_cell_px.get(self.grid).copied(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn argmax_ties_and_nan() {
        assert_eq!(argmax(&[1.0, 3.0, 3.0]), 1);
        assert_eq!(argmax(&[f32::NAN, -1.0]), 1);
        assert_eq!(argmax(&[f32::NAN, f32::NAN]), 0);
        assert_eq!(argmax(&[]), 0);
    }

    #[test]
    fn decisions_map_both_heads() {
        let table = vo_core::GRID_CELL_SIZES;
        for kf in 0..3 {
            for g in 0..N_GRID + 1 {
                let d = Action {
                    keyframe: kf,
                    grid: g,
                }
                .decisions(&table);
                let want_kf = [Some(false), Some(true), None][kf];
                assert_eq!(d.keyframe, want_kf);
                assert_eq!(d.grid_cell_px, table.get(g).copied());
            }
        }
        let custom = [8, 16, 24, 32, 48];
        let d = Action {
            keyframe: 1,
            grid: 4,
        }
        .decisions(&custom);
        assert_eq!(
            d,
            Decisions {
                keyframe: Some(true),
                grid_cell_px: Some(48),
            }
        );
    }

    #[test]
    fn sampling_follows_softmax() {
        let mut rng = Pcg32::with_stream(7, 1);
        let logits = [0.0f32, 1.0, f32::NAN, -1.0];
        let mut counts = [0usize; 4];
        let n = 20_000;
        for _ in 0..n {
            counts[sample_softmax(&logits, &mut rng)] += 1;
        }
        let z = 1.0 + core::f32::consts::E + 1.0 / core::f32::consts::E;
        let expect = [
            1.0 / z,
            core::f32::consts::E / z,
            0.0,
            1.0 / core::f32::consts::E / z,
        ];
        for (c, e) in counts.iter().zip(expect) {
            let p = *c as f32 / n as f32;
            assert!((p - e).abs() < 0.015, "{p} vs {e}");
        }
        assert_eq!(counts[2], 0);
    }

    #[test]
    fn pcg_is_deterministic() {
        let mut a = Pcg32::with_stream(42, 54);
        let mut b = Pcg32::with_stream(42, 54);
        let xs: [u32; 4] = core::array::from_fn(|_| a.next_u32());
        let ys: [u32; 4] = core::array::from_fn(|_| b.next_u32());
        assert_eq!(xs, ys);
        assert_ne!(xs[0], xs[1]);
    }
}
