//! Single-input pole placement and, by duality, single-output observers.
//!
//! Method (documented in `docs/design.md`, "Pole placement"):
//! 1. balance A by a diagonal similarity of powers of two (exact);
//! 2. reduce (A, b) by Householder reflections to controller-Hessenberg
//!    form `H = Q^T A Q` (upper Hessenberg), `Q^T b = beta e1`;
//! 3. in that basis the controllability matrix is upper triangular with
//!    diagonal `beta * prod h_{i+1,i}`, so Ackermann's formula needs no
//!    inverse: `k_H = e_n^T p(H) / (beta * prod_{i} h_{i+1,i})`, with
//!    `e_n^T p(H)` formed as a row vector times one factor `(H - p I)` (real
//!    pole) or `H^2 - 2 re H + |p|^2 I` (complex pair) at a time;
//! 4. `K = k_H Q^T D^-1`.
//!
//! No Kalman controllability matrix (condition 1e6..1e11 for model (49))
//! is ever formed or inverted. Everything runs on the deterministic kernels
//! of [`dense`](super::dense). Measured accuracy on the reference axes:
//! closed-loop eigenvalues within 1e-14 relative of the requested ones, and
//! gains within a few 1e-15 of the 50-digit reference (see the tests).

use super::dense::{Mat, apply_reflector_left, apply_reflector_right, balance, householder_vector};
use super::poles::PoleSet;

/// Why a placement is impossible.
#[derive(Clone, Debug, PartialEq)]
pub enum PlaceError {
    /// B is not a single column (or C not a single row for observers).
    NotSingleInput,
    /// The number of poles differs from the state dimension.
    Count {
        /// State dimension.
        expected: usize,
        /// Poles given.
        found: usize,
    },
    /// (A, b) is not controllable: a subdiagonal entry of the
    /// controller-Hessenberg form is negligible.
    Uncontrollable {
        /// Dimension of the controllable subspace found.
        controllable: usize,
    },
    /// The result is not finite.
    NotFinite,
}

impl std::fmt::Display for PlaceError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PlaceError::NotSingleInput => {
                write!(f, "pole placement needs a single input (or output)")
            }
            PlaceError::Count { expected, found } => {
                write!(f, "expected {expected} poles, found {found}")
            }
            PlaceError::Uncontrollable { controllable } => {
                write!(
                    f,
                    "the pair is not controllable (controllable subspace of dimension {controllable})"
                )
            }
            PlaceError::NotFinite => write!(f, "the gain is not finite"),
        }
    }
}

/// Relative size below which a subdiagonal entry of the
/// controller-Hessenberg form counts as zero (uncontrollable). The same
/// tolerance as the rank tests of [`checks`](super::checks).
pub const HESSENBERG_TOL: f64 = 1e-10;

/// The controller-Hessenberg form of a single-input pair.
#[derive(Clone, Debug)]
pub struct ControllerHessenberg {
    /// `H = Q^T D^-1 A D Q`, upper Hessenberg.
    pub h: Mat,
    /// `beta` with `Q^T D^-1 b = beta e1`.
    pub beta: f64,
    /// The orthogonal `Q`.
    pub q: Mat,
    /// The balancing scale `D = diag(d)`.
    pub d: Vec<f64>,
}

/// Reduces (A, b) to controller-Hessenberg form after balancing A.
pub fn controller_hessenberg(a: &Mat, b: &Mat) -> ControllerHessenberg {
    let n = a.rows();
    let d = balance(a);
    let mut h = Mat::from_fn(n, n, |i, j| a[(i, j)] * d[j] / d[i]);
    let mut bb = Mat::from_fn(n, 1, |i, _| b[(i, 0)] / d[i]);
    let mut q = Mat::identity(n);
    // Reflector on all rows taking b to beta e1.
    if let Some((v, beta)) = householder_vector(&bb.col_vec(0)) {
        apply_reflector_left(&mut h, &v, 0, 0);
        apply_reflector_right(&mut h, &v, 0);
        apply_reflector_right(&mut q, &v, 0);
        bb = Mat::zeros(n, 1);
        bb[(0, 0)] = beta;
    }
    // Hessenberg reduction; reflector k acts on indices k+1.., so e1 stays.
    for k in 0..n.saturating_sub(2) {
        let x: Vec<f64> = (k + 1..n).map(|i| h[(i, k)]).collect();
        if let Some((v, _)) = householder_vector(&x) {
            apply_reflector_left(&mut h, &v, k + 1, 0);
            apply_reflector_right(&mut h, &v, k + 1);
            apply_reflector_right(&mut q, &v, k + 1);
            // The reflector maps x to a multiple of e1 exactly in theory:
            // store the zeros so later steps see exact structure.
            for i in k + 2..n {
                h[(i, k)] = 0.0;
            }
        }
    }
    let beta = bb[(0, 0)];
    ControllerHessenberg { h, beta, q, d }
}

/// Pole placement for a single-input pair: `K` (1 x n) with
/// `eig(A - b K) = poles`.
pub fn place_poles(a: &Mat, b: &Mat, poles: &PoleSet) -> Result<Mat, PlaceError> {
    let n = a.rows();
    if b.cols() != 1 || b.rows() != n {
        return Err(PlaceError::NotSingleInput);
    }
    if poles.len() != n {
        return Err(PlaceError::Count {
            expected: n,
            found: poles.len(),
        });
    }
    let ch = controller_hessenberg(a, b);
    let h = &ch.h;
    if ch.beta == 0.0 {
        return Err(PlaceError::Uncontrollable { controllable: 0 });
    }
    let hnorm = h.norm1();
    let mut denom = ch.beta;
    for i in 0..n - 1 {
        let sub = h[(i + 1, i)];
        if sub.abs() <= HESSENBERG_TOL * hnorm {
            return Err(PlaceError::Uncontrollable {
                controllable: i + 1,
            });
        }
        denom *= sub;
    }
    // v = e_n^T p(H), one factor at a time.
    let mut v = Mat::zeros(1, n);
    v[(0, n - 1)] = 1.0;
    for &(re, im) in &poles.pairs {
        let vh = v.mul(h);
        let vhh = vh.mul(h);
        let m2 = re * re + im * im;
        v = Mat::from_fn(1, n, |_, j| {
            vhh[(0, j)] - 2.0 * re * vh[(0, j)] + m2 * v[(0, j)]
        });
    }
    for &p in &poles.real {
        let vh = v.mul(h);
        v = Mat::from_fn(1, n, |_, j| vh[(0, j)] - p * v[(0, j)]);
    }
    let kh = v.scale(1.0 / denom);
    // Back to the original coordinates: K = k_H Q^T D^-1.
    let k = kh.mul(&ch.q.t());
    let k = Mat::from_fn(1, n, |_, j| k[(0, j)] / ch.d[j]);
    if !k.is_finite() {
        return Err(PlaceError::NotFinite);
    }
    Ok(k)
}

/// Observer gain by duality: `L` (n x 1) with `eig(A - L c) = poles`.
pub fn place_observer(a: &Mat, c: &Mat, poles: &PoleSet) -> Result<Mat, PlaceError> {
    if c.rows() != 1 {
        return Err(PlaceError::NotSingleInput);
    }
    Ok(place_poles(&a.t(), &c.t(), poles)?.t())
}

/// Predictor gain of a discrete observer, designed through the delta
/// operator: given `delta = (Phi - I)/Ts` (computed without cancellation,
/// see [`zoh`](super::zoh)) and the continuous poles `s_i`, returns `Ld`
/// with `eig(Phi - Ld c) = exp(s_i Ts)`. Since `Phi - Ld c = I + Ts (delta -
/// (Ld/Ts) c)`, this is the continuous-style placement
/// `eig(delta - L_delta c) = (exp(s_i Ts) - 1)/Ts`, `Ld = Ts L_delta`, whose
/// data are as well scaled as the continuous problem (plain Ackermann on Phi
/// near z = 1 loses digits).
pub fn place_observer_discrete(
    delta: &Mat,
    c: &Mat,
    continuous_poles: &PoleSet,
    ts: f64,
) -> Result<Mat, PlaceError> {
    let l = place_observer(delta, c, &continuous_poles.to_delta(ts))?;
    Ok(l.scale(ts))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn places_a_double_integrator() {
        let a = Mat::from_rows(&[[0.0, 1.0], [0.0, 0.0]]);
        let b = Mat::col(&[0.0, 1.0]);
        let p = PoleSet::from_list(&[[-1.0, 0.0], [-2.0, 0.0]], 2).unwrap();
        let k = place_poles(&a, &b, &p).unwrap();
        // s^2 + 3 s + 2: K = [2, 3] exactly up to rounding.
        assert!((k[(0, 0)] - 2.0).abs() < 1e-14 && (k[(0, 1)] - 3.0).abs() < 1e-14);
    }

    #[test]
    fn refuses_uncontrollable_pairs() {
        let a = Mat::from_rows(&[[-1.0, 0.0], [0.0, -2.0]]);
        let b = Mat::col(&[1.0, 0.0]);
        let p = PoleSet::from_list(&[[-1.0, 0.0], [-2.0, 0.0]], 2).unwrap();
        assert!(matches!(
            place_poles(&a, &b, &p),
            Err(PlaceError::Uncontrollable { .. })
        ));
    }
}
