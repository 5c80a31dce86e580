//! A branch-free `exp` for the softmax of the fast paths.
//!
//! The fast paths evaluate 16 exponentials per keypoint (2,880 at 180
//! keypoints); `libm::expf` (scalar, about 5 ns each on the host) was
//! about half of the whole forward pass. [`exp_softmax`] uses only IEEE-754
//! additions and multiplications (Rust never contracts them into FMAs) and
//! integer bit operations, so like `libm` it gives the same bits on every
//! target, and it auto-vectorises over the 16 query-heads. Its relative
//! error is below 3e-7 on the softmax domain `[-87, 0]` (tested against
//! `libm::expf`). The unfolded reference path keeps `libm::expf`.

/// `exp(x)` for softmax arguments `x <= 0`: `2^n * p(f)` with
/// `x = n ln 2 + f`, `|f| <= ln 2 / 2`, `p` the degree-6 Taylor polynomial.
/// Inputs below -87 return about `exp(-87)` (a weight of ~1e-38, i.e. 0
/// next to the maximum's 1); inputs above 0 are clamped to 0; NaN gives NaN
/// or a finite value, never a panic.
#[inline(always)]
pub fn exp_softmax(x: f32) -> f32 {
    // 1.5 * 2^23: adding it rounds to an integer held in the low mantissa bits.
    const SHIFT: f32 = 12_582_912.0;
    let x = x.clamp(-87.0, 0.0);
    let r = x * core::f32::consts::LOG2_E + SHIFT;
    let n = r - SHIFT;
    let ni = (r.to_bits() as i32).wrapping_sub(0x4B40_0000);
    // ln 2 split in a high part exact in f32 and a low correction.
    let f = (x - n * 0.693_145_75) - n * 1.428_606_8e-6;
    let p = 1.0
        + f * (1.0
            + f * (0.5
                + f * (0.166_666_67
                    + f * (0.041_666_668 + f * (0.008_333_334 + f * 0.001_388_889)))));
    let scale = f32::from_bits((ni.wrapping_add(127) << 23) as u32);
    p * scale
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn close_to_libm_on_softmax_domain() {
        let mut worst = 0.0f64;
        for i in 0..=870_000 {
            let x = -(i as f32) * 1e-4;
            let a = f64::from(exp_softmax(x));
            let b = f64::from(libm::expf(x));
            if b > 1e-37 {
                worst = worst.max(((a - b) / b).abs());
            }
        }
        assert!(worst < 3e-7, "{worst}");
        assert_eq!(exp_softmax(0.0), 1.0);
        assert!(exp_softmax(-1000.0) < 1e-37);
        assert_eq!(exp_softmax(5.0), 1.0);
        let _ = exp_softmax(f32::NAN);
    }
}
