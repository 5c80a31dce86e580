//! Small dense solvers for the normal equations of the optimisers.
//!
//! Hand-written (plain arithmetic plus `libm::sqrt`) so every target computes
//! bit-identical results and a singular system is an `Option`, never a panic.

/// Solve `A x = b` for a symmetric positive-definite `A` by Cholesky
/// decomposition; `None` when `A` is not (numerically) positive definite.
pub fn solve_spd<const N: usize>(a: &[[f64; N]; N], b: &[f64; N]) -> Option<[f64; N]> {
    let mut l = [[0.0f64; N]; N];
    for i in 0..N {
        for j in 0..=i {
            let mut sum = a[i][j];
            for k in 0..j {
                sum -= l[i][k] * l[j][k];
            }
            if i == j {
                if !(sum > 1e-12 * (1.0 + a[i][i].abs())) {
                    return None;
                }
                l[i][i] = libm::sqrt(sum);
            } else {
                l[i][j] = sum / l[j][j];
            }
        }
    }
    let mut y = [0.0f64; N];
    for i in 0..N {
        let mut sum = b[i];
        for k in 0..i {
            sum -= l[i][k] * y[k];
        }
        y[i] = sum / l[i][i];
    }
    let mut x = [0.0f64; N];
    for i in (0..N).rev() {
        let mut sum = y[i];
        for k in i + 1..N {
            sum -= l[k][i] * x[k];
        }
        x[i] = sum / l[i][i];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Add `w * j j^T` to `h` and `w * j * r` to `g` (one residual row).
pub fn accumulate<const N: usize>(
    h: &mut [[f64; N]; N],
    g: &mut [f64; N],
    j: &[f64; N],
    r: f64,
    w: f64,
) {
    for a in 0..N {
        let wa = w * j[a];
        g[a] += wa * r;
        for b in 0..=a {
            h[a][b] += wa * j[b];
        }
    }
}

/// Copy the lower triangle of `h` into the upper one.
pub fn symmetrize<const N: usize>(h: &mut [[f64; N]; N]) {
    for a in 0..N {
        for b in a + 1..N {
            h[a][b] = h[b][a];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_spd_and_rejects_singular() {
        let a = [[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 2.0]];
        let b = [1.0, 2.0, 3.0];
        let x = solve_spd(&a, &b).unwrap();
        for i in 0..3 {
            let r: f64 = (0..3).map(|k| a[i][k] * x[k]).sum::<f64>() - b[i];
            assert!(r.abs() < 1e-12);
        }
        let s = [[1.0, 1.0], [1.0, 1.0]];
        assert!(solve_spd(&s, &[1.0, 1.0]).is_none());
        assert!(solve_spd(&[[f64::NAN]], &[1.0]).is_none());
    }
}
