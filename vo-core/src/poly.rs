//! Real roots of small polynomials, without complex arithmetic: the roots of
//! the derivative split the real line into monotone pieces, each holding at
//! most one root, found by safeguarded Newton-bisection. Deterministic and
//! allocation-free; used by the P3P solver (a quartic).

/// Highest degree supported.
pub const MAX_DEGREE: usize = 8;

/// Value of `sum c[i] x^i` (Horner).
pub fn eval(c: &[f64], x: f64) -> f64 {
    c.iter().rev().fold(0.0, |acc, &ci| acc * x + ci)
}

/// The real roots of `sum coeffs[i] x^i` (ascending order of powers, at most
/// [`MAX_DEGREE`] + 1 coefficients), sorted ascending, into `out`; returns
/// how many were written. Leading coefficients that are (relatively) zero
/// lower the degree; non-finite coefficients give no roots. Double roots
/// that only touch zero are reported once, from the derivative's roots.
pub fn real_roots(coeffs: &[f64], out: &mut [f64; MAX_DEGREE]) -> usize {
    if coeffs.len() > MAX_DEGREE + 1 || coeffs.iter().any(|c| !c.is_finite()) {
        return 0;
    }
    let scale = coeffs.iter().fold(0.0f64, |m, c| m.max(c.abs()));
    if !(scale > 0.0) {
        return 0;
    }
    let mut c = [0.0; MAX_DEGREE + 1];
    for (d, s) in c.iter_mut().zip(coeffs.iter()) {
        *d = s / scale;
    }
    let mut deg = coeffs.len().saturating_sub(1);
    while deg > 0 && c[deg].abs() <= 1e-14 {
        deg -= 1;
    }
    roots_of_degree(&c, deg, out)
}

fn roots_of_degree(c: &[f64; MAX_DEGREE + 1], deg: usize, out: &mut [f64; MAX_DEGREE]) -> usize {
    match deg {
        0 => 0,
        1 => {
            out[0] = -c[0] / c[1];
            usize::from(out[0].is_finite())
        }
        2 => quadratic(c[2], c[1], c[0], out),
        _ => {
            // roots of the derivative bracket the roots of c
            let mut d = [0.0; MAX_DEGREE + 1];
            for i in 1..=deg {
                d[i - 1] = c[i] * i as f64;
            }
            let mut crit = [0.0; MAX_DEGREE];
            let nc = roots_of_degree(&d, deg - 1, &mut crit);
            let lead = c[deg];
            // Cauchy bound: every root lies in [-bound, bound]
            let bound = 1.0 + (0..deg).fold(0.0f64, |m, i| m.max((c[i] / lead).abs()));
            let p = &c[..=deg];
            let mut n = 0;
            let mut push = |x: f64, n: &mut usize| {
                if *n < MAX_DEGREE && (*n == 0 || (x - out[*n - 1]).abs() > 1e-12 * bound) {
                    out[*n] = x;
                    *n += 1;
                }
            };
            let tol = 1e-12 * p.iter().fold(0.0f64, |m, ci| m.max(ci.abs()));
            let mut lo = -bound;
            // the pieces between consecutive critical points, then the last
            for x in crit
                .iter()
                .take(nc)
                .copied()
                .map(Some)
                .chain(core::iter::once(None))
            {
                let hi = x.map_or(bound, |x| x.clamp(-bound, bound));
                if hi > lo {
                    if let Some(r) = bracketed_root(p, &d[..deg], lo, hi) {
                        push(r, &mut n);
                    }
                }
                // a critical point where the polynomial only touches zero
                if let Some(x) = x {
                    if eval(p, x).abs() <= tol {
                        push(x, &mut n);
                    }
                    lo = hi;
                }
            }
            n
        }
    }
}

/// Real roots of `a x^2 + b x + c` (a != 0), ascending, cancellation-free.
fn quadratic(a: f64, b: f64, c: f64, out: &mut [f64; MAX_DEGREE]) -> usize {
    let disc = b * b - 4.0 * a * c;
    if !(disc >= 0.0) {
        return 0;
    }
    let sq = libm::sqrt(disc);
    let q = -0.5 * (b + if b >= 0.0 { sq } else { -sq });
    if q == 0.0 {
        out[0] = 0.0;
        return 1;
    }
    let (r1, r2) = (q / a, c / q);
    let (lo, hi) = if r1 <= r2 { (r1, r2) } else { (r2, r1) };
    out[0] = lo;
    out[1] = hi;
    if disc == 0.0 {
        1
    } else {
        2
    }
}

/// The root of `p` in `[lo, hi]` where `p` is monotone, if `p` changes sign.
fn bracketed_root(p: &[f64], dp: &[f64], mut lo: f64, mut hi: f64) -> Option<f64> {
    let mut flo = eval(p, lo);
    let fhi = eval(p, hi);
    if flo == 0.0 {
        return Some(lo);
    }
    if fhi == 0.0 {
        return Some(hi);
    }
    if (flo > 0.0) == (fhi > 0.0) {
        return None;
    }
    let mut x = 0.5 * (lo + hi);
    for _ in 0..100 {
        let fx = eval(p, x);
        if fx == 0.0 {
            return Some(x);
        }
        if (fx > 0.0) == (flo > 0.0) {
            lo = x;
            flo = fx;
        } else {
            hi = x;
        }
        // Newton step if it stays inside the bracket, bisection otherwise
        let d = eval(dp, x);
        let newton = x - fx / d;
        let next = if d != 0.0 && newton > lo && newton < hi {
            newton
        } else {
            0.5 * (lo + hi)
        };
        if (next - x).abs() <= 1e-15 * (1.0 + x.abs()) || hi - lo <= 1e-15 * (1.0 + x.abs()) {
            return Some(next);
        }
        x = next;
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn roots(c: &[f64]) -> heapless::Vec<f64, MAX_DEGREE> {
        let mut out = [0.0; MAX_DEGREE];
        let n = real_roots(c, &mut out);
        out[..n].iter().copied().collect()
    }

    #[test]
    fn known_roots() {
        // (x - 1)(x + 2)(x - 3)(x - 0.5) = x^4 - 2.5x^3 - 4x^2 + 8.5x - 3
        let r = roots(&[-3.0, 8.5, -4.0, -2.5, 1.0]);
        let expect = [-2.0, 0.5, 1.0, 3.0];
        assert_eq!(r.len(), 4);
        for (a, b) in r.iter().zip(expect.iter()) {
            assert!((a - b).abs() < 1e-12, "{r:?}");
        }
        // x^2 + 1: none; x^3 - x: -1, 0, 1
        assert!(roots(&[1.0, 0.0, 1.0]).is_empty());
        let r = roots(&[0.0, -1.0, 0.0, 1.0]);
        assert_eq!(r.len(), 3);
        assert!((r[0] + 1.0).abs() < 1e-12 && r[1].abs() < 1e-12 && (r[2] - 1.0).abs() < 1e-12);
        // double root (x - 2)^2 (x + 1) = x^3 - 3x^2 + 4: touches at 2
        let r = roots(&[4.0, 0.0, -3.0, 1.0]);
        assert!(r.iter().any(|x| (x + 1.0).abs() < 1e-9), "{r:?}");
        assert!(r.iter().any(|x| (x - 2.0).abs() < 1e-6), "{r:?}");
        // vanishing leading coefficient: linear 2x - 1
        let r = roots(&[-1.0, 2.0, 0.0, 0.0]);
        assert_eq!(r.len(), 1);
        assert!((r[0] - 0.5).abs() < 1e-15);
        assert!(roots(&[f64::NAN, 1.0]).is_empty());
        assert!(roots(&[0.0, 0.0]).is_empty());
        assert!(roots(&[1.0; 12]).is_empty());
    }

    #[test]
    fn random_quartics_match_their_roots() {
        let mut rng = crate::Rng::new(4);
        for _ in 0..200 {
            let rs: [f64; 4] = core::array::from_fn(|_| rng.uniform_range(-5.0, 5.0));
            // expand prod (x - r_i)
            let mut c = [1.0, 0.0, 0.0, 0.0, 0.0];
            for (k, r) in rs.iter().enumerate() {
                for i in (0..=k + 1).rev() {
                    let lower = if i > 0 { c[i - 1] } else { 0.0 };
                    c[i] = lower - r * c[i];
                }
            }
            // c now holds ascending coefficients of the monic quartic
            let found = roots(&c);
            for r in rs {
                let close = found.iter().any(|f| (f - r).abs() < 1e-6 * (1.0 + r.abs()));
                assert!(close, "{r} not in {found:?}");
            }
        }
    }
}
