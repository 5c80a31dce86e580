//! The one source of randomness in `vo-core`: a seeded PCG32 generator.
//!
//! Every random choice in the crate (RANSAC samples, any jitter) draws from a
//! [`Rng`] the caller owns and seeds, so the same input and seed give
//! bit-identical output on the host and on the firmware. PCG32 (O'Neill 2014,
//! `XSH RR 64/32` variant) is small (16 bytes of state), fast on 32-bit cores
//! and statistically far better than an LCG or plain xorshift.
//!
//! Usage: `let mut rng = Rng::new(seed);` once per VO instance, then pass
//! `&mut rng` wherever randomness is needed. Never create a fresh `Rng` per
//! frame from a constant seed unless identical draws are wanted.

/// Default stream selector (any odd increment gives an independent stream).
const DEFAULT_STREAM: u64 = 0x14057b7ef767814f;
/// The PCG multiplier (Knuth's MMIX LCG constant).
const MULTIPLIER: u64 = 6364136223846793005;

/// PCG32 pseudo-random generator: 64-bit state, 32-bit output.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rng {
    state: u64,
    inc: u64,
}

impl Default for Rng {
    fn default() -> Self {
        Self::new(0)
    }
}

impl Rng {
    /// Generator seeded with `seed` on the default stream.
    pub fn new(seed: u64) -> Self {
        Self::with_stream(seed, DEFAULT_STREAM)
    }

    /// Generator seeded with `seed` on stream `stream` (streams with different
    /// selectors produce unrelated sequences from the same seed).
    pub fn with_stream(seed: u64, stream: u64) -> Self {
        let mut rng = Self {
            state: 0,
            inc: (stream << 1) | 1,
        };
        rng.next_u32();
        rng.state = rng.state.wrapping_add(seed);
        rng.next_u32();
        rng
    }

    /// Next uniformly distributed 32-bit value.
    pub fn next_u32(&mut self) -> u32 {
        let old = self.state;
        self.state = old.wrapping_mul(MULTIPLIER).wrapping_add(self.inc);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        let rot = (old >> 59) as u32;
        xorshifted.rotate_right(rot)
    }

    /// Next uniformly distributed 64-bit value (two draws).
    pub fn next_u64(&mut self) -> u64 {
        let hi = u64::from(self.next_u32());
        let lo = u64::from(self.next_u32());
        (hi << 32) | lo
    }

    /// Uniform integer in `0..bound` without modulo bias (Lemire's method with
    /// rejection); returns 0 when `bound` is 0.
    pub fn below(&mut self, bound: u32) -> u32 {
        if bound == 0 {
            return 0;
        }
        // threshold = 2^32 mod bound: values of the low word below it are biased
        let threshold = bound.wrapping_neg() % bound;
        loop {
            let m = u64::from(self.next_u32()) * u64::from(bound);
            if (m as u32) >= threshold {
                return (m >> 32) as u32;
            }
        }
    }

    /// Uniform index in `0..len` (`len` saturates at `u32::MAX`); 0 when `len` is 0.
    pub fn index(&mut self, len: usize) -> usize {
        let bound = u32::try_from(len).unwrap_or(u32::MAX);
        self.below(bound) as usize
    }

    /// Uniform `f64` in `[0, 1)` with 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform `f64` in `[lo, hi)`.
    pub fn uniform_range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Standard normal sample (Box-Muller, one of the pair; `libm` maths).
    pub fn gaussian(&mut self) -> f64 {
        // 1 - u lies in (0, 1]: the logarithm stays finite
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        libm::sqrt(-2.0 * libm::log(u1)) * libm::cos(core::f64::consts::TAU * u2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_sequence_and_streams_differ() {
        let mut a = Rng::new(42);
        let mut b = Rng::new(42);
        let mut c = Rng::new(43);
        let mut d = Rng::with_stream(42, 7);
        let va: [u32; 8] = core::array::from_fn(|_| a.next_u32());
        let vb: [u32; 8] = core::array::from_fn(|_| b.next_u32());
        let vc: [u32; 8] = core::array::from_fn(|_| c.next_u32());
        let vd: [u32; 8] = core::array::from_fn(|_| d.next_u32());
        assert_eq!(va, vb);
        assert_ne!(va, vc);
        assert_ne!(va, vd);
    }

    #[test]
    fn pcg32_reference_values() {
        // pcg32_srandom(42, 54) from the reference implementation (pcg32-demo)
        let mut r = Rng::with_stream(42, 54);
        let expect = [
            0xa15c02b7u32,
            0x7b47f409,
            0xba1d3330,
            0x83d2f293,
            0xbfa4784b,
            0xcbed606e,
        ];
        for e in expect {
            assert_eq!(r.next_u32(), e);
        }
    }

    #[test]
    fn bounded_and_uniform_ranges() {
        let mut r = Rng::new(1);
        let mut counts = [0u32; 7];
        for _ in 0..70_000 {
            let i = r.below(7) as usize;
            counts[i] += 1;
        }
        for c in counts {
            assert!((9_000..11_000).contains(&c), "{counts:?}");
        }
        assert_eq!(r.below(0), 0);
        assert_eq!(r.index(0), 0);
        let mut mean = 0.0;
        for _ in 0..10_000 {
            let u = r.uniform();
            assert!((0.0..1.0).contains(&u));
            mean += u;
        }
        assert!((mean / 10_000.0 - 0.5).abs() < 0.02);
        let mut m2 = 0.0;
        for _ in 0..20_000 {
            let g = r.gaussian();
            assert!(g.is_finite());
            m2 += g * g;
        }
        assert!((m2 / 20_000.0 - 1.0).abs() < 0.05);
    }
}
