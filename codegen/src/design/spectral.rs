//! The faer side of the design stage: singular values, SVD, eigenvalues,
//! generalized eigenvalues and the blocked products and LU of the coupled
//! check's exponentials ([`fast_mul`], [`fast_solve`]), always sequential
//! (`Par::Seq`).
//!
//! Results from here decide rank tests and are reported (eig41, spectral
//! radii, invariant zeros); they are never emitted as constants. faer picks
//! SIMD kernels at run time (pulp `Arch::new()`, nano-gemm and
//! private-gemm-x86 feature detection), so their last bits may differ
//! between CPUs: see `docs/design.md`, "Determinism".

use faer::diag::Diag;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::evd::ComputeEigenvectors;
use faer::linalg::svd::ComputeSvdVectors;
use faer::{Mat as FMat, Par};

use super::dense::Mat;

/// Complex scalar (num-complex's `Complex<f64>`, as faer uses).
pub type C64 = faer::c64;

fn to_faer(m: &Mat) -> FMat<f64> {
    FMat::from_fn(m.rows(), m.cols(), |i, j| m[(i, j)])
}

fn from_faer(m: faer::MatRef<'_, f64>) -> Mat {
    Mat::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)])
}

/// `a * b` by faer's blocked SIMD product: 10-20 times the speed of
/// [`Mat::mul`] on the coupled check's 6n x 6n matrices (n >= 30), the last
/// bits CPU-dependent.
///
/// # Panics
/// On a dimension mismatch (a programming error).
pub fn fast_mul(a: &Mat, b: &Mat) -> Mat {
    assert_eq!(a.cols(), b.rows(), "dimension mismatch in fast_mul");
    let lhs = faer::MatRef::from_row_major_slice(a.as_slice(), a.rows(), a.cols());
    let rhs = faer::MatRef::from_row_major_slice(b.as_slice(), b.rows(), b.cols());
    let mut out = FMat::<f64>::zeros(a.rows(), b.cols());
    faer::linalg::matmul::matmul(out.as_mut(), faer::Accum::Replace, lhs, rhs, 1.0, Par::Seq);
    from_faer(out.as_ref())
}

/// `x` with `a x = b` by faer's partially pivoted LU (sequential: the
/// crate is built without its thread pool).
pub fn fast_solve(a: &Mat, b: &Mat) -> Mat {
    use faer::linalg::solvers::Solve;
    let lu = faer::MatRef::from_row_major_slice(a.as_slice(), a.rows(), a.cols()).partial_piv_lu();
    let rhs = faer::MatRef::from_row_major_slice(b.as_slice(), b.rows(), b.cols());
    from_faer(lu.solve(rhs).as_ref())
}

/// Below this dimension [`eigenvalues`] runs faer's default multishift QR
/// parameters (the loop of every robot with a checked-in module and every
/// per-axis matrix is smaller: panda's delayed loop is 84 x 84), from it on fewer shifts and a
/// smaller aggressive-early-deflation window ([`evd_params`]).
pub const TUNED_QR_FROM: usize = 150;

/// faer's eigenvalue parameters for an n x n matrix. faer's defaults are
/// LAPACK's `iparmq` (32 shifts and a window of n / log2 n for 150 <= n <
/// 590, 64 and 96 up to 3000), chosen for matrices whose eigenvalues
/// converge at a typical rate. The coupled check's loops cluster tens to
/// hundreds of eigenvalues near |z| = 1 (romeo_small: 22-30 of 341 above
/// 0.999; the 120-joint chain: 411-427 of 1320), and on them small bulge
/// chains deflate sooner: 12 shifts and a window of 16 take 0.0231 s
/// instead of 0.0314 s (mean over 8 of romeo's loops, 341 x 341, median of
/// 5 each), 24 shifts and a window of 32 0.671 s instead of 0.774 s on the
/// chain's 1320 x 1320 loop; the radius moved by 1e-11 relative at most
/// (the QR's own rounding; 1e-15 on romeo's reported radius). Measured grid and figures in
/// docs/scale.md, "The eigenvalue step".
fn evd_params(n: usize) -> faer::linalg::evd::EvdParams {
    use faer::Auto;
    // faer calls these for the whole matrix and for the windows it
    // recurses into; below 150 they are faer's own values
    extern "C" fn shifts(n: usize, _active: usize) -> usize {
        match n {
            0..30 => 2,
            30..60 => 4,
            60..590 => 12,
            _ => 24,
        }
    }
    extern "C" fn window(n: usize, _active: usize) -> usize {
        match n {
            0..30 => 2,
            30..60 => 4,
            60..150 => 10,
            150..590 => 16,
            _ => 32,
        }
    }
    let mut params: faer::linalg::evd::EvdParams = Auto::<f64>::auto();
    if n >= TUNED_QR_FROM {
        params.schur.recommended_shift_count = shifts;
        params.schur.recommended_deflation_window = window;
    }
    params
}

/// Eigenvalues of a real square matrix; `None` if the QR iteration failed
/// to converge or the input is not finite. The matrix is balanced first
/// (diagonal similarity by powers of two, exact): observer and loop
/// matrices mix entries from 1e-12 to 1e17, and without balancing the
/// backward error eps ||M|| scatters clustered eigenvalues (a 6-fold
/// observer pole by 20 %).
pub fn eigenvalues(m: &Mat) -> Option<Vec<C64>> {
    let n = m.rows();
    if n == 0 {
        return Some(Vec::new());
    }
    if !m.is_finite() {
        return None;
    }
    let d = super::dense::balance(m);
    let a = FMat::from_fn(n, n, |i, j| m[(i, j)] * d[j] / d[i]);
    let mut re = Diag::<f64>::zeros(n);
    let mut im = Diag::<f64>::zeros(n);
    let par = Par::Seq;
    let params = evd_params(n);
    let scratch = faer::linalg::evd::evd_scratch::<f64>(
        n,
        ComputeEigenvectors::No,
        ComputeEigenvectors::No,
        par,
        params.into(),
    );
    faer::linalg::evd::evd_real(
        a.as_ref(),
        re.as_mut(),
        im.as_mut(),
        None,
        None,
        par,
        MemStack::new(&mut MemBuffer::new(scratch)),
        params.into(),
    )
    .ok()?;
    Some(
        (0..n)
            .map(|i| C64::new(re.column_vector()[i], im.column_vector()[i]))
            .collect(),
    )
}

/// Singular values (descending) of a real matrix.
pub fn singular_values(m: &Mat) -> Option<Vec<f64>> {
    if !m.is_finite() {
        return None;
    }
    faer_singular_values(to_faer(m))
}

/// Singular values (descending) of a complex matrix given row-major.
pub fn singular_values_complex(rows: usize, cols: usize, data: &[C64]) -> Option<Vec<f64>> {
    if data.iter().any(|z| !(z.re.is_finite() && z.im.is_finite())) {
        return None;
    }
    let a = FMat::<C64>::from_fn(rows, cols, |i, j| data[i * cols + j]);
    let values = faer_singular_values(a)?;
    // faer returns the singular values of a complex matrix as complex
    // numbers with a zero imaginary part
    Some(values.iter().map(|z| z.re).collect())
}

/// faer's singular values of a finite matrix (none for an empty one).
fn faer_singular_values<T: faer::traits::ComplexField>(a: FMat<T>) -> Option<Vec<T>> {
    faer_svd(a, false).map(|(s, _)| s)
}

/// faer's SVD of a finite, non-empty matrix: the singular values and, when
/// `vectors`, the full (U, V).
#[allow(clippy::type_complexity)]
fn faer_svd<T: faer::traits::ComplexField>(
    a: FMat<T>,
    vectors: bool,
) -> Option<(Vec<T>, Option<(FMat<T>, FMat<T>)>)> {
    let (rows, cols) = (a.nrows(), a.ncols());
    let k = rows.min(cols);
    if k == 0 {
        return Some((Vec::new(), None));
    }
    let mut s = Diag::<T>::zeros(k);
    let (nu, nv) = if vectors { (rows, cols) } else { (0, 0) };
    let mut u = FMat::<T>::zeros(nu, nu);
    let mut v = FMat::<T>::zeros(nv, nv);
    let compute = if vectors {
        ComputeSvdVectors::Full
    } else {
        ComputeSvdVectors::No
    };
    let par = Par::Seq;
    let scratch =
        faer::linalg::svd::svd_scratch::<T>(rows, cols, compute, compute, par, Default::default());
    faer::linalg::svd::svd(
        a.as_ref(),
        s.as_mut(),
        vectors.then(|| u.as_mut()),
        vectors.then(|| v.as_mut()),
        par,
        MemStack::new(&mut MemBuffer::new(scratch)),
        Default::default(),
    )
    .ok()?;
    let values = (0..k).map(|i| s.column_vector()[i].clone()).collect();
    Some((values, vectors.then_some((u, v))))
}

/// Full SVD `M = U diag(s) V^T` of a real matrix: (U, s, V).
pub fn svd(m: &Mat) -> Option<(Mat, Vec<f64>, Mat)> {
    let (r, c) = (m.rows(), m.cols());
    if r == 0 || c == 0 {
        return Some((Mat::identity(r), Vec::new(), Mat::identity(c)));
    }
    if !m.is_finite() {
        return None;
    }
    let (s, vectors) = faer_svd(to_faer(m), true)?;
    let (u, v) = vectors?;
    Some((
        Mat::from_fn(r, r, |i, j| u[(i, j)]),
        s,
        Mat::from_fn(c, c, |i, j| v[(i, j)]),
    ))
}

/// Largest |lambda| over the eigenvalues, `None` if they could not be computed.
pub fn spectral_radius(m: &Mat) -> Option<f64> {
    eigenvalues(m).map(|ev| {
        ev.iter()
            .fold(0.0f64, |r, z| r.max(libm::hypot(z.re, z.im)))
    })
}

/// Sorts eigenvalues for reports: by real part rounded to 1e-9 relative
/// to the largest modulus, then imaginary part (the convention of the
/// reference data), so lists compare and print the same everywhere.
pub fn sort_eigenvalues(ev: &mut [C64]) {
    let scale = ev
        .iter()
        .fold(1.0f64, |m, z| m.max(libm::hypot(z.re, z.im)));
    let key = |z: &C64| libm::round(z.re / scale * 1e9);
    ev.sort_by(|a, b| key(a).total_cmp(&key(b)).then(a.im.total_cmp(&b.im)));
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `Q D Q^T` with D block diagonal of 2 x 2 rotations scaled by moduli
    /// in a cluster below 1 (as the coupled check's loops have them) and Q
    /// an orthogonal product of Householder reflectors: normal, so its
    /// eigenvalues are D's to rounding.
    fn clustered(n: usize) -> (Mat, f64) {
        let mut d = Mat::zeros(n, n);
        let mut largest = 0.0f64;
        for b in 0..n / 2 {
            let r = 0.99 + 0.009 * ((b * 37 % 101) as f64 / 100.0);
            let th = 0.001 + 0.3 * (b as f64 / n as f64);
            largest = largest.max(r);
            let (i, j) = (2 * b, 2 * b + 1);
            d[(i, i)] = r * th.cos();
            d[(i, j)] = -r * th.sin();
            d[(j, i)] = r * th.sin();
            d[(j, j)] = r * th.cos();
        }
        let mut q = Mat::identity(n);
        for k in 0..4 {
            let v: Vec<f64> = (0..n).map(|i| ((i * (k + 3) % 17) as f64) - 8.0).collect();
            let vv: f64 = v.iter().map(|x| x * x).sum();
            let h = Mat::from_fn(n, n, |i, j| {
                f64::from(u8::from(i == j)) - 2.0 * v[i] * v[j] / vv
            });
            q = q.mul(&h);
        }
        let qt = Mat::from_fn(n, n, |i, j| q[(j, i)]);
        (q.mul(&d).mul(&qt), largest)
    }

    #[test]
    fn the_tuned_parameters_apply_from_150_on_and_only_there() {
        use faer::Auto;
        let default: faer::linalg::evd::EvdParams = Auto::<f64>::auto();
        let shifts = |p: &faer::linalg::evd::EvdParams, n: usize| {
            (
                (p.schur.recommended_shift_count)(n, n),
                (p.schur.recommended_deflation_window)(n, n),
            )
        };
        for n in [10, 40, 84, 149] {
            assert_eq!(shifts(&evd_params(n), n), shifts(&default, n), "n = {n}");
        }
        assert_eq!(shifts(&evd_params(341), 341), (12, 16));
        assert_eq!(
            shifts(&default, 341),
            (32, 40),
            "faer's own, for comparison"
        );
        assert_eq!(shifts(&evd_params(1320), 1320), (24, 32));
        // inside a tuned problem, the windows faer recurses into keep its
        // values below 150
        assert_eq!(shifts(&evd_params(341), 100), shifts(&default, 100));
    }

    #[test]
    fn tuned_qr_finds_the_radius_of_a_clustered_spectrum() {
        // below, at and far above the tuned range's start (both tuned
        // parameter sets); normal matrices: 1e-12 is ~50 eps
        for n in [TUNED_QR_FROM - 2, TUNED_QR_FROM, 600] {
            let (m, largest) = clustered(n);
            let r = spectral_radius(&m).unwrap();
            assert!((r - largest).abs() <= 1e-12, "n = {n}: {r} vs {largest}");
            assert_eq!(eigenvalues(&m).unwrap().len(), n);
        }
    }

    #[test]
    fn eigenvalues_of_companion() {
        // s^2 + 3 s + 2 = (s + 1)(s + 2).
        let m = Mat::from_rows(&[[0.0, 1.0], [-2.0, -3.0]]);
        let mut ev = eigenvalues(&m).unwrap();
        sort_eigenvalues(&mut ev);
        assert!((ev[0].re + 2.0).abs() < 1e-14 && (ev[1].re + 1.0).abs() < 1e-14);
    }

    #[test]
    fn svd_reconstructs() {
        let m = Mat::from_rows(&[[1.0, 2.0, 3.0], [4.0, 5.0, 6.5]]);
        let (u, s, v) = svd(&m).unwrap();
        let mut sig = Mat::zeros(2, 3);
        sig[(0, 0)] = s[0];
        sig[(1, 1)] = s[1];
        assert!(u.mul(&sig).mul(&v.t()).sub(&m).max_abs() < 1e-13);
    }
}
