//! The continuous algebraic Riccati equation and LQR.
//!
//! `A^T S + S A - S B R^-1 B^T S + Q = 0` is solved by the matrix sign
//! function of the Hamiltonian `[[A, -B R^-1 B^T], [-Q, -A^T]]` (Newton
//! iteration with determinant scaling, Byers 1987), S from the stable
//! invariant subspace by least squares, then refined by Newton-Kleinman
//! (each step a Lyapunov equation solved through its Kronecker form, fine
//! for these small n). All of it runs on the deterministic kernels of
//! [`dense`](super::dense), so the LQR gain is bit-reproducible.
//!
//! The relative residual `||Res||_F / (||Q||_F + ||A^T S + S A||_F + ||S B
//! R^-1 B^T S||_F)` is reported; on the reference axes it is ~1e-16.

use super::dense::{Lu, Mat, inverse, kron, lstsq, solve};

/// A solution of the CARE.
#[derive(Clone, Debug)]
pub struct CareSolution {
    /// The stabilizing solution S (symmetric).
    pub s: Mat,
    /// The LQR gain `K = R^-1 B^T S`.
    pub k: Mat,
    /// Relative residual (see the module docs).
    pub residual: f64,
    /// Sign-function iterations used.
    pub sign_iterations: usize,
    /// Newton-Kleinman refinement steps used.
    pub newton_iterations: usize,
}

/// Why the CARE has no (computable) stabilizing solution.
#[derive(Clone, Debug, PartialEq)]
pub enum CareError {
    /// Dimensions do not fit.
    Dimensions,
    /// R is not positive definite (here: not invertible).
    SingularR,
    /// The Hamiltonian has eigenvalues on (or numerically at) the imaginary
    /// axis: (A, B) not stabilizable or (Q, A) not detectable.
    NoStabilizingSolution,
}

impl std::fmt::Display for CareError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CareError::Dimensions => write!(f, "matrix dimensions do not fit"),
            CareError::SingularR => write!(f, "r must be positive"),
            CareError::NoStabilizingSolution => write!(
                f,
                "the riccati equation has no stabilizing solution: (A, B) must be stabilizable and (Q, A) detectable (give a positive weight on the position q)"
            ),
        }
    }
}

/// Solves the CARE for the stabilizing solution and returns it with the
/// LQR gain.
pub fn solve_care(a: &Mat, b: &Mat, q: &Mat, r: &Mat) -> Result<CareSolution, CareError> {
    let n = a.rows();
    let m = b.cols();
    if a.cols() != n
        || b.rows() != n
        || q.rows() != n
        || q.cols() != n
        || r.rows() != m
        || r.cols() != m
    {
        return Err(CareError::Dimensions);
    }
    let rinv = inverse(r).ok_or(CareError::SingularR)?;
    let g = b.mul(&rinv).mul(&b.t());
    // Hamiltonian.
    let ham = Mat::blocks(&[
        &[Some(a), Some(&g.scale(-1.0))],
        &[Some(&q.scale(-1.0)), Some(&a.t().scale(-1.0))],
    ]);
    let (sign, sign_iterations) = matrix_sign(&ham).ok_or(CareError::NoStabilizingSolution)?;
    let w11 = sign.block(0, 0, n, n);
    let w12 = sign.block(0, n, n, n);
    let w21 = sign.block(n, 0, n, n);
    let w22 = sign.block(n, n, n, n);
    let id = Mat::identity(n);
    let lhs = Mat::blocks(&[&[Some(&w12)], &[Some(&w22.add(&id))]]);
    let rhs = Mat::blocks(&[&[Some(&w11.add(&id))], &[Some(&w21)]]).scale(-1.0);
    let s0 = lstsq(&lhs, &rhs).ok_or(CareError::NoStabilizingSolution)?;
    let mut s = symmetrize(&s0);
    let mut best = (care_residual(a, &g, q, &s), s.clone());
    // Newton-Kleinman refinement.
    let mut newton_iterations = 0;
    for _ in 0..8 {
        let k = rinv.mul(&b.t()).mul(&s);
        let ak = a.sub(&b.mul(&k));
        let rhs = q.add(&k.t().mul(r).mul(&k));
        let Some(next) = solve_lyapunov(&ak, &rhs) else {
            break;
        };
        let next = symmetrize(&next);
        newton_iterations += 1;
        let change = next.sub(&s).norm_fro();
        s = next;
        let res = care_residual(a, &g, q, &s);
        if res < best.0 {
            best = (res, s.clone());
        }
        if change <= 1e-15 * s.norm_fro() {
            break;
        }
    }
    let (residual, s) = best;
    if !(s.is_finite() && residual.is_finite()) {
        return Err(CareError::NoStabilizingSolution);
    }
    let k = rinv.mul(&b.t()).mul(&s);
    Ok(CareSolution {
        s,
        k,
        residual,
        sign_iterations,
        newton_iterations,
    })
}

fn symmetrize(s: &Mat) -> Mat {
    s.add(&s.t()).scale(0.5)
}

/// Relative CARE residual with `G = B R^-1 B^T`.
pub fn care_residual(a: &Mat, g: &Mat, q: &Mat, s: &Mat) -> f64 {
    let ats = a.t().mul(s);
    let lin = ats.add(&ats.t());
    let quad = s.mul(g).mul(s);
    let res = lin.sub(&quad).add(q);
    res.norm_fro() / (q.norm_fro() + lin.norm_fro() + quad.norm_fro()).max(f64::MIN_POSITIVE)
}

/// Matrix sign function by the scaled Newton iteration
/// `Z <- (Z/c + c Z^-1)/2`, `c = |det Z|^(1/N)`; `None` when an iterate is
/// singular or it does not converge in 100 steps (eigenvalues on the
/// imaginary axis).
pub fn matrix_sign(h: &Mat) -> Option<(Mat, usize)> {
    let dim = h.rows() as f64;
    let mut z = h.clone();
    let mut scaling = true;
    for it in 1..=100 {
        let lu = Lu::new(&z);
        if lu.is_singular() {
            return None;
        }
        let zinv = lu.solve(&Mat::identity(h.rows()));
        let c = if scaling {
            libm::exp(lu.log_abs_det() / dim)
        } else {
            1.0
        };
        if !(c.is_finite() && c > 0.0) {
            return None;
        }
        let next = z.scale(0.5 / c).add(&zinv.scale(0.5 * c));
        let change = next.sub(&z).norm1();
        let size = next.norm1();
        z = next;
        if !z.is_finite() {
            return None;
        }
        if change <= 1e-2 * size {
            scaling = false;
        }
        if change <= 1e-13 * size {
            return Some((z, it));
        }
    }
    None
}

/// Solves the Lyapunov equation `A^T X + X A + Q = 0` through its
/// Kronecker form `(I ⊗ A^T + A^T ⊗ I) vec X = -vec Q` (row-major vec);
/// `None` when A has eigenvalues `l_i + l_j = 0`.
pub fn solve_lyapunov(a: &Mat, q: &Mat) -> Option<Mat> {
    let n = a.rows();
    let id = Mat::identity(n);
    let at = a.t();
    // Row-major vec: vec(A^T X) = (A^T ⊗ I) vec X, vec(X A) = (I ⊗ A^T) vec X.
    let big = kron(&at, &id).add(&kron(&id, &at));
    let rhs = Mat::col(q.as_slice()).scale(-1.0);
    let x = solve(&big, &rhs)?;
    Some(Mat::from_fn(n, n, |i, j| x[(i * n + j, 0)]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scalar_care() {
        // a = 1, b = 1, q = 1, r = 1: 2 s - s^2 + 1 = 0, s = 1 + sqrt 2.
        let s = solve_care(
            &Mat::row(&[1.0]),
            &Mat::row(&[1.0]),
            &Mat::row(&[1.0]),
            &Mat::row(&[1.0]),
        )
        .unwrap();
        assert!((s.s[(0, 0)] - (1.0 + 2f64.sqrt())).abs() < 1e-14);
    }

    #[test]
    fn undetectable_has_no_solution() {
        // Double integrator without any state weight: the Hamiltonian has
        // eigenvalues at 0.
        let a = Mat::from_rows(&[[0.0, 1.0], [0.0, 0.0]]);
        let b = Mat::col(&[0.0, 1.0]);
        assert!(solve_care(&a, &b, &Mat::zeros(2, 2), &Mat::row(&[1.0])).is_err());
    }

    #[test]
    fn lyapunov_residual() {
        let a = Mat::from_rows(&[[-1.0, 2.0], [0.0, -3.0]]);
        let q = Mat::identity(2);
        let x = solve_lyapunov(&a, &q).unwrap();
        let res = a.t().mul(&x).add(&x.mul(&a)).add(&q);
        assert!(res.max_abs() < 1e-15);
    }
}
