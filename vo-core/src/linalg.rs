//! Small dense solvers for the normal equations of the optimisers.
//!
//! Hand-written (plain arithmetic plus `libm::sqrt`) so every target computes
//! bit-identical results and a singular system is an `Option`, never a panic.
//! [`lm_step`] is the damping loop of the Levenberg-Marquardt refiners (on
//! nalgebra's Cholesky, as they always were).

use nalgebra::{SMatrix, SVector};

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

/// Outcome of one [`lm_step`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LmStep<M> {
    /// A damped step did not raise the cost.
    Accepted {
        /// The model after the step.
        model: M,
        /// Its cost.
        cost: f64,
        /// The decrease was negligible (relative 1e-14): stop iterating.
        converged: bool,
    },
    /// No damping (8 tried) gave a step that lowers the cost.
    Rejected,
    /// The solve gave a non-finite step.
    NonFinite,
}

impl<M> LmStep<M> {
    /// Applies an accepted step to `model` and `cost`: `Some(true)` to
    /// iterate again, `Some(false)` to stop (converged or rejected), `None`
    /// for a non-finite step.
    pub fn apply(self, model: &mut M, cost: &mut f64) -> Option<bool> {
        match self {
            LmStep::Accepted {
                model: m,
                cost: c,
                converged,
            } => {
                *model = m;
                *cost = c;
                Some(!converged)
            }
            LmStep::Rejected => Some(false),
            LmStep::NonFinite => None,
        }
    }
}

/// One Levenberg-Marquardt step on the normal equations `h delta = -g`
/// (the shared loop of the essential-matrix and absolute-pose refiners):
/// up to 8 dampings `h + lambda (diag h + 1e-12)` are tried, `lambda` times
/// 10 after each failure (system not positive definite, `candidate`
/// returning `None`, or a cost above `cost`) and times 0.1 (at least 1e-12)
/// after a success. `candidate(delta)` gives the model after the step and
/// its cost, or `None` for an unusable step.
pub fn lm_step<const N: usize, M>(
    h: &SMatrix<f64, N, N>,
    g: &SVector<f64, N>,
    lambda: &mut f64,
    cost: f64,
    mut candidate: impl FnMut(&SVector<f64, N>) -> Option<(M, f64)>,
) -> LmStep<M> {
    for _ in 0..8 {
        let mut hl = *h;
        for k in 0..N {
            hl[(k, k)] += *lambda * (h[(k, k)] + 1e-12);
        }
        let Some(delta) = hl.cholesky().map(|c| c.solve(&(-g))) else {
            *lambda *= 10.0;
            continue;
        };
        if !delta.iter().all(|v| v.is_finite()) {
            return LmStep::NonFinite;
        }
        if let Some((model, c)) = candidate(&delta) {
            if c <= cost {
                *lambda = (*lambda * 0.1).max(1e-12);
                return LmStep::Accepted {
                    model,
                    cost: c,
                    converged: cost - c <= 1e-14 * cost.max(1e-300),
                };
            }
        }
        *lambda *= 10.0;
    }
    LmStep::Rejected
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lm_step_accepts_rejects_and_flags_non_finite() {
        type M1 = SMatrix<f64, 1, 1>;
        type V1 = SVector<f64, 1>;
        // cost (x - 3)^2 at x = 0: h = 1, g = -3
        let (h, g) = (M1::new(1.0), V1::new(-3.0));
        let mut lambda = 1e-6;
        let step = lm_step(&h, &g, &mut lambda, 9.0, |d| {
            Some((d[0], (d[0] - 3.0) * (d[0] - 3.0)))
        });
        let (mut x, mut cost) = (0.0, 9.0);
        assert_eq!(step.apply(&mut x, &mut cost), Some(true));
        assert!((x - 3.0).abs() < 1e-5 && cost < 1e-10);
        assert_eq!(lambda, 1e-7);
        // every candidate unusable: 8 tries, lambda x 10 each
        let mut lambda = 1.0;
        let step = lm_step(&h, &g, &mut lambda, 9.0, |_| None::<(f64, f64)>);
        assert_eq!(step, LmStep::Rejected);
        assert_eq!(lambda, 1e8);
        let step = lm_step(&h, &V1::new(f64::INFINITY), &mut lambda, 9.0, |d| {
            Some((d[0], 0.0))
        });
        assert_eq!(step.apply(&mut x, &mut cost), None);
    }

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
