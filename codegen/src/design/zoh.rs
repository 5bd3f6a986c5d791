//! Matrix exponential and zero-order-hold discretisation.
//!
//! [`expm`] is the scaling-and-squaring Padé algorithm of Higham, "The
//! scaling and squaring method for the matrix exponential revisited", SIAM
//! J. Matrix Anal. Appl. 26 (2005), Algorithm 2.3: Padé degree 3, 5, 7, 9 or
//! 13 chosen from the 1-norm with the theta_m of Table 2.3, scaling by 2^-s
//! only for degree 13. It runs on the deterministic kernels of
//! [`dense`](super::dense); [`expm_with`] can run it on faer's
//! ([`Kernels::Fast`]) where the result only feeds eigenvalues.
//!
//! [`zoh`] returns Phi = e^{A Ts}, Gamma = int_0^Ts e^{A s} ds B and the
//! delta-operator matrix (Phi - I)/Ts = A int_0^Ts e^{A s} ds / Ts, all
//! from one exponential of the block matrix `[[A, B, I], [0, 0, 0], [0, 0,
//! 0]] Ts`, so (Phi - I)/Ts never suffers the cancellation of subtracting I
//! from a matrix close to I.

use super::dense::{Lu, Mat};
use super::spectral;

/// The matrix kernels an exponential runs on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernels {
    /// [`dense`](super::dense)'s fixed-order loops: the same bits on every
    /// CPU. Everything emitted is computed this way.
    Deterministic,
    /// faer's blocked products and LU ([`spectral::fast_mul`],
    /// [`spectral::fast_solve`]): 10-20 times faster on the coupled check's
    /// 6n x 6n matrices, the last bits CPU-dependent. Only for results that
    /// go through faer's eigenvalues anyway (the coupled check's radii).
    Fast,
}

impl Kernels {
    fn mul(self, a: &Mat, b: &Mat) -> Mat {
        match self {
            Kernels::Deterministic => a.mul(b),
            Kernels::Fast => spectral::fast_mul(a, b),
        }
    }

    /// (V - U) R = (V + U); V - U is well conditioned for ||A|| <= theta_m.
    fn pade_solve(self, u: &Mat, v: &Mat) -> Mat {
        match self {
            Kernels::Deterministic => Lu::new(&v.sub(u)).solve(&v.add(u)),
            Kernels::Fast => spectral::fast_solve(&v.sub(u), &v.add(u)),
        }
    }
}

// The theta_m of Higham (2005), Table 2.3, as printed.
#[allow(clippy::excessive_precision)]
const THETA: [(usize, f64); 4] = [
    (3, 1.495585217958292e-2),
    (5, 2.539398330063230e-1),
    (7, 9.504178996162932e-1),
    (9, 2.097847961257068e0),
];
#[allow(clippy::excessive_precision)]
const THETA13: f64 = 5.371920351148152e0;

fn pade_coefficients(m: usize) -> &'static [f64] {
    match m {
        3 => &[120.0, 60.0, 12.0, 1.0],
        5 => &[30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0],
        7 => &[
            17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0, 1512.0, 56.0, 1.0,
        ],
        9 => &[
            17643225600.0,
            8821612800.0,
            2075673600.0,
            302702400.0,
            30270240.0,
            2162160.0,
            110880.0,
            3960.0,
            90.0,
            1.0,
        ],
        _ => &[
            64764752532480000.0,
            32382376266240000.0,
            7771770303897600.0,
            1187353796428800.0,
            129060195264000.0,
            10559470521600.0,
            670442572800.0,
            33522128640.0,
            1323241920.0,
            40840800.0,
            960960.0,
            16380.0,
            182.0,
            1.0,
        ],
    }
}

fn lin(terms: &[(f64, &Mat)], n: usize) -> Mat {
    let mut out = Mat::zeros(n, n);
    for (c, m) in terms {
        out = out.add(&m.scale(*c));
    }
    out
}

/// e^A by scaling and squaring with Padé approximants (Higham 2005), on the
/// deterministic kernels.
///
/// # Panics
/// When `a` is not square.
pub fn expm(a: &Mat) -> Mat {
    expm_with(a, Kernels::Deterministic)
}

/// [`expm`] on the given kernels.
///
/// # Panics
/// When `a` is not square.
pub fn expm_with(a: &Mat, k: Kernels) -> Mat {
    let n = a.rows();
    assert_eq!(n, a.cols(), "expm of a non-square matrix");
    let norm = a.norm1();
    if !norm.is_finite() {
        // no exponential of a matrix with non-finite entries: NaN, which the
        // callers' finiteness checks report (the scaling loop below would
        // never end for an infinite norm)
        return Mat::from_fn(n, n, |_, _| f64::NAN);
    }
    let id = Mat::identity(n);
    let a2 = k.mul(a, a);
    for &(m, theta) in &THETA {
        if norm <= theta {
            let b = pade_coefficients(m);
            // Powers A^0, A^2, A^4, ...
            let mut pows = vec![id.clone(), a2.clone()];
            while pows.len() <= m / 2 {
                let next = k.mul(&pows[pows.len() - 1], &a2);
                pows.push(next);
            }
            let mut u = Mat::zeros(n, n);
            let mut v = Mat::zeros(n, n);
            for (i, p) in pows.iter().enumerate() {
                if 2 * i < m {
                    u = u.add(&p.scale(b[2 * i + 1]));
                }
                v = v.add(&p.scale(b[2 * i]));
            }
            let u = k.mul(a, &u);
            return k.pade_solve(&u, &v);
        }
    }
    // Degree 13 with scaling.
    let mut s = 0u32;
    let mut scaled_norm = norm;
    while scaled_norm > THETA13 {
        scaled_norm /= 2.0;
        s += 1;
    }
    let mut f = 1.0;
    for _ in 0..s {
        f /= 2.0;
    }
    let a1 = a.scale(f);
    let b = pade_coefficients(13);
    let a2 = k.mul(&a1, &a1);
    let a4 = k.mul(&a2, &a2);
    let a6 = k.mul(&a4, &a2);
    let u_inner = k.mul(&a6, &lin(&[(b[13], &a6), (b[11], &a4), (b[9], &a2)], n));
    let u = k.mul(
        &a1,
        &u_inner.add(&lin(
            &[(b[7], &a6), (b[5], &a4), (b[3], &a2), (b[1], &id)],
            n,
        )),
    );
    let v_inner = k.mul(&a6, &lin(&[(b[12], &a6), (b[10], &a4), (b[8], &a2)], n));
    let v = v_inner.add(&lin(
        &[(b[6], &a6), (b[4], &a4), (b[2], &a2), (b[0], &id)],
        n,
    ));
    let mut r = k.pade_solve(&u, &v);
    for _ in 0..s {
        r = k.mul(&r, &r);
    }
    r
}

/// The ZOH model of `x' = A x + B u` at sample time Ts.
#[derive(Clone, Debug)]
pub struct Zoh {
    /// Phi = e^{A Ts}.
    pub phi: Mat,
    /// Gamma = int_0^Ts e^{A s} ds B.
    pub gamma: Mat,
    /// The delta-operator matrix (Phi - I)/Ts, computed as
    /// A int_0^Ts e^{A s} ds / Ts (no cancellation).
    pub delta: Mat,
}

/// ZOH discretisation of (A, B) at sample time `ts`.
pub fn zoh(a: &Mat, b: &Mat, ts: f64) -> Zoh {
    let n = a.rows();
    let m = b.cols();
    let mut big = Mat::zeros(2 * n + m, 2 * n + m);
    big.set_block(0, 0, &a.scale(ts));
    big.set_block(0, n, &b.scale(ts));
    big.set_block(0, n + m, &Mat::identity(n).scale(ts));
    let e = expm(&big);
    let phi = e.block(0, 0, n, n);
    let gamma = e.block(0, n, n, m);
    let integral = e.block(0, n + m, n, n);
    let delta = a.mul(&integral).scale(1.0 / ts);
    Zoh { phi, gamma, delta }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expm_of_rotation_generator() {
        // e^{[[0, t], [-t, 0]]} = [[cos t, sin t], [-sin t, cos t]], for
        // norms in every Padé band and with squaring.
        for t in [1e-3, 0.2, 0.9, 2.0, 5.0, 40.0] {
            let e = expm(&Mat::from_rows(&[[0.0, t], [-t, 0.0]]));
            // Rounding grows with the number of squarings (t = 40: 3).
            let tol = 1e-14 * (1.0 + t);
            assert!((e[(0, 0)] - libm::cos(t)).abs() < tol, "t = {t}");
            assert!((e[(0, 1)] - libm::sin(t)).abs() < tol, "t = {t}");
        }
    }

    #[test]
    fn zoh_of_integrator() {
        let z = zoh(
            &Mat::from_rows(&[[0.0, 1.0], [0.0, 0.0]]),
            &Mat::col(&[0.0, 1.0]),
            0.1,
        );
        assert!((z.gamma[(0, 0)] - 0.005).abs() < 1e-17);
        assert!((z.gamma[(1, 0)] - 0.1).abs() < 1e-16);
        assert!((z.delta[(0, 1)] - 1.0).abs() < 1e-15);
    }
}
