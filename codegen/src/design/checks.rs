//! The structural conditions of Section 4 for any A, N, B, C, F, G:
//! (11) ranks, (13) matching, (22) the reverse-linearization condition,
//! (26) observability of the extended system, (33) controllability and
//! (38) compensability.
//!
//! Numerical rank is always decided by singular values (faer SVD) after an
//! exact equilibration by powers of two, with the relative tolerance
//! [`RANK_TOL`]. Controllability and observability use the orthogonal
//! staircase reduction (Van Dooren 1981), never the Kalman matrices, whose
//! condition numbers reach 1e6..1e11 for model (49). The tolerances and how
//! they were chosen are in `docs/design.md`, "Rank tests".

use super::dense::{Mat, balance};
use super::spectral::{self, C64};

/// Relative tolerance of the rank decisions: a singular value counts when
/// it exceeds `RANK_TOL` times the norm of the (equilibrated) data.
/// Rounding puts singular values of exactly rank-deficient data at ~1e-16
/// relative; the smallest structural singular value of model (49) over the
/// physical parameter ranges of the tests is ~1e-4 (measured): 1e-10 sits
/// six decades from both.
pub const RANK_TOL: f64 = 1e-10;

/// Relative tolerance of the rank test at a computed invariant zero in
/// (22): the zero carries an error of ~cond * eps, so the pencil evaluated
/// there is only near-singular to ~1e-12 (measured); 1e-8 leaves room for
/// worse-conditioned zeros and stays far below the ~1e-4 of a genuine rank
/// difference.
pub const ZERO_RANK_TOL: f64 = 1e-8;

/// Numerical rank of a matrix after row and column equilibration by powers
/// of two (which changes no rank), with [`RANK_TOL`].
pub fn numerical_rank(m: &Mat) -> usize {
    rank_with(m, RANK_TOL)
}

fn rank_with(m: &Mat, tol: f64) -> usize {
    if m.rows() == 0 || m.cols() == 0 || m.max_abs() == 0.0 {
        return 0;
    }
    let e = equilibrate(m);
    let s = spectral::singular_values(&e).unwrap_or_default();
    let top = s.first().copied().unwrap_or(0.0);
    s.iter().filter(|&&x| x > tol * top).count()
}

/// Scales rows, then columns, to largest entry in [0.5, 1) by powers of
/// two; two sweeps. Zero rows and columns stay zero.
pub fn equilibrate(m: &Mat) -> Mat {
    let mut e = m.clone();
    for _ in 0..2 {
        for i in 0..e.rows() {
            let mx = (0..e.cols()).fold(0.0f64, |a, j| a.max(e[(i, j)].abs()));
            if mx > 0.0 {
                let f = pow2_inv(mx);
                for j in 0..e.cols() {
                    e[(i, j)] *= f;
                }
            }
        }
        for j in 0..e.cols() {
            let mx = (0..e.rows()).fold(0.0f64, |a, i| a.max(e[(i, j)].abs()));
            if mx > 0.0 {
                let f = pow2_inv(mx);
                for i in 0..e.rows() {
                    e[(i, j)] *= f;
                }
            }
        }
    }
    e
}

/// A power of two f with f * x in [0.5, 1) (x > 0 finite).
fn pow2_inv(x: f64) -> f64 {
    let mut f = 1.0;
    let mut y = x;
    while y >= 1.0 {
        y /= 2.0;
        f /= 2.0;
    }
    while y < 0.5 {
        y *= 2.0;
        f *= 2.0;
    }
    f
}

/// Ranks of (11): N, B, C with their expected values p, r, m.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Ranks11 {
    /// rank N and p (its number of columns).
    pub n: (usize, usize),
    /// rank B and r.
    pub b: (usize, usize),
    /// rank C and m (its number of rows).
    pub c: (usize, usize),
}

impl Ranks11 {
    /// Whether (11) holds.
    pub fn holds(&self) -> bool {
        self.n.0 == self.n.1 && self.b.0 == self.b.1 && self.c.0 == self.c.1
    }
}

/// (11): rank N = p, rank B = r, rank C = m.
pub fn structural_ranks(n: &Mat, b: &Mat, c: &Mat) -> Ranks11 {
    Ranks11 {
        n: (numerical_rank(n), n.cols()),
        b: (numerical_rank(b), b.cols()),
        c: (numerical_rank(c), c.rows()),
    }
}

/// Two ranks that a condition requires to be equal.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RankPair {
    /// Rank of the smaller matrix.
    pub left: usize,
    /// Rank of the matrix with the extra columns.
    pub right: usize,
}

impl RankPair {
    /// Whether the ranks agree.
    pub fn holds(&self) -> bool {
        self.left == self.right
    }
}

/// (13) matching: rank B = rank [B N].
pub fn matching_condition(b: &Mat, n: &Mat) -> RankPair {
    RankPair {
        left: numerical_rank(b),
        right: numerical_rank(&Mat::blocks(&[&[Some(b), Some(n)]])),
    }
}

/// (38) compensability: rank [A B; F G] = rank [A B N; F G 0].
pub fn compensability(a: &Mat, b: &Mat, f: &Mat, g: &Mat, n: &Mat) -> RankPair {
    let left = Mat::blocks(&[&[Some(a), Some(b)], &[Some(f), Some(g)]]);
    let zero = Mat::zeros(f.rows(), n.cols());
    let right = Mat::blocks(&[
        &[Some(a), Some(b), Some(n)],
        &[Some(f), Some(g), Some(&zero)],
    ]);
    RankPair {
        left: numerical_rank(&left),
        right: numerical_rank(&right),
    }
}

/// Result of a staircase controllability test.
#[derive(Clone, Debug)]
pub struct Staircase {
    /// Dimension of the controllable subspace.
    pub controllable: usize,
    /// State dimension.
    pub n: usize,
    /// Eigenvalues of the uncontrollable part (empty when controllable).
    pub uncontrollable_modes: Vec<C64>,
    /// Smallest singular value accepted as non-zero in any step, relative
    /// to the norm of the data (how close to the tolerance the test was).
    pub margin: f64,
}

impl Staircase {
    /// Whether the pair is completely controllable (observable).
    pub fn holds(&self) -> bool {
        self.controllable == self.n
    }
}

/// (33) by the orthogonal staircase: the controllable subspace of (A, B).
/// The state is balanced first (powers of two) and B's columns scaled to
/// unit size, neither of which changes controllability.
pub fn controllability(a: &Mat, b: &Mat) -> Staircase {
    let n = a.rows();
    let d = balance(a);
    let mut am = Mat::from_fn(n, n, |i, j| a[(i, j)] * d[j] / d[i]);
    let bm = equilibrate_columns(&Mat::from_fn(n, b.cols(), |i, j| b[(i, j)] / d[i]));
    let norm = am.norm_fro().max(bm.norm_fro());
    let mut margin = f64::INFINITY;
    if norm == 0.0 {
        return Staircase {
            controllable: 0,
            n,
            uncontrollable_modes: spectral::eigenvalues(a).unwrap_or_default(),
            margin: 0.0,
        };
    }
    let mut done = 0;
    let mut block = bm;
    while done < n {
        let Some((u, s, _v)) = spectral::svd(&block) else {
            break;
        };
        let rho = s.iter().filter(|&&x| x > RANK_TOL * norm).count();
        if let Some(min) = s.iter().take(rho).last() {
            margin = margin.min(min / norm);
        }
        if rho == 0 {
            break;
        }
        // Rotate the states done.. by U.
        let k = n - done;
        let mut full_u = Mat::identity(n);
        full_u.set_block(done, done, &u);
        debug_assert_eq!(u.rows(), k);
        am = full_u.t().mul(&am).mul(&full_u);
        let prev = done;
        done += rho;
        if done < n {
            block = am.block(done, prev, n - done, rho);
        }
    }
    let uncontrollable_modes = if done < n {
        spectral::eigenvalues(&am.block(done, done, n - done, n - done)).unwrap_or_default()
    } else {
        Vec::new()
    };
    Staircase {
        controllable: done,
        n,
        uncontrollable_modes,
        margin,
    }
}

fn equilibrate_columns(m: &Mat) -> Mat {
    let mut e = m.clone();
    for j in 0..e.cols() {
        let mx = (0..e.rows()).fold(0.0f64, |a, i| a.max(e[(i, j)].abs()));
        if mx > 0.0 {
            let f = pow2_inv(mx);
            for i in 0..e.rows() {
                e[(i, j)] *= f;
            }
        }
    }
    e
}

/// Observability of (A, C) by duality: the staircase of (A^T, C^T);
/// `controllable` then counts observable directions.
pub fn observability(a: &Mat, c: &Mat) -> Staircase {
    controllability(&a.t(), &c.t())
}

/// The extended system of (25)-(26): `A_e = [[A, N H], [0, W]]`,
/// `C_e = [C 0]`.
pub fn extended_system(a: &Mat, n: &Mat, h: &Mat, w: &Mat, c: &Mat) -> (Mat, Mat) {
    let nh = n.mul(h);
    let ae = Mat::blocks(&[&[Some(a), Some(&nh)], &[None, Some(w)]]);
    let ce = Mat::blocks(&[&[Some(c), Some(&Mat::zeros(c.rows(), w.cols()))]]);
    (ae, ce)
}

/// (26): observability of the extended system.
pub fn extended_observability(a: &Mat, n: &Mat, h: &Mat, w: &Mat, c: &Mat) -> Staircase {
    let (ae, ce) = extended_system(a, n, h, w, c);
    observability(&ae, &ce)
}

/// The outcome of (22).
#[derive(Clone, Debug)]
pub struct Condition22 {
    /// Normal rank of `[sI - A, B; C, 0]`.
    pub normal_rank_plain: usize,
    /// Normal rank of `[sI - A, B, N; C, 0, 0]`.
    pub normal_rank_extended: usize,
    /// Invariant zeros of the plain pencil (where its rank drops).
    pub zeros_plain: Vec<C64>,
    /// Invariant zeros of the extended pencil.
    pub zeros_extended: Vec<C64>,
    /// A point where the ranks differ: (s, rank plain, rank extended).
    pub mismatch: Option<(C64, usize, usize)>,
}

impl Condition22 {
    /// Whether (22) holds for all s.
    pub fn holds(&self) -> bool {
        self.normal_rank_plain == self.normal_rank_extended && self.mismatch.is_none()
    }
}

/// A system pencil `s E - M` (rows x cols).
struct Pencil {
    e: Mat,
    m: Mat,
}

impl Pencil {
    fn at(&self, s: C64) -> Vec<C64> {
        let (r, c) = (self.m.rows(), self.m.cols());
        let mut out = Vec::with_capacity(r * c);
        for i in 0..r {
            for j in 0..c {
                out.push(s * self.e[(i, j)] - C64::new(self.m[(i, j)], 0.0));
            }
        }
        out
    }

    fn rank_at(&self, s: C64, tol: f64) -> usize {
        let (r, c) = (self.m.rows(), self.m.cols());
        let sv = spectral::singular_values_complex(r, c, &self.at(s)).unwrap_or_default();
        let top = sv.first().copied().unwrap_or(0.0);
        if top == 0.0 {
            return 0;
        }
        sv.iter().filter(|&&x| x > tol * top).count()
    }
}

/// Fixed, well-spread "generic" points (relative to the data scale) for
/// normal-rank evaluation: deterministic, irrational-looking ratios.
const GENERIC_POINTS: [(f64, f64); 3] =
    [(0.537_7, 0.862_2), (-1.307_7, 0.342_6), (0.725_4, -2.063_1)];

/// A deterministic pseudo-random matrix (fixed LCG), entries in [-1, 1].
fn fixed_random(rows: usize, cols: usize, seed: u64) -> Mat {
    let mut state = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    Mat::from_fn(rows, cols, |_, _| {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    })
}

/// Normal rank and invariant zeros of a pencil. The pencil is compressed
/// to a square one of its normal rank by fixed random projections (a
/// square pencil of full normal rank needs none), its finite generalized
/// eigenvalues are the candidates, and a candidate is a zero where the
/// original pencil's rank drops below the normal rank.
fn pencil_zeros(p: &Pencil, scale: f64) -> (usize, Vec<C64>) {
    let (r, c) = (p.m.rows(), p.m.cols());
    let rho = GENERIC_POINTS
        .iter()
        .map(|&(re, im)| p.rank_at(C64::new(re * scale, im * scale), RANK_TOL))
        .max()
        .unwrap_or(0);
    if rho == 0 {
        return (0, Vec::new());
    }
    let r1 = if rho == r {
        Mat::identity(r)
    } else {
        fixed_random(rho, r, 1)
    };
    let r2 = if rho == c {
        Mat::identity(c)
    } else {
        fixed_random(c, rho, 2)
    };
    let e = r1.mul(&p.e).mul(&r2);
    let m = r1.mul(&p.m).mul(&r2);
    let mut zeros = Vec::new();
    for (alpha, beta) in spectral::generalized_eigenvalues(&m, &e).unwrap_or_default() {
        if beta == 0.0 {
            continue;
        }
        let z = C64::new(alpha.re / beta, alpha.im / beta);
        if !(z.re.is_finite() && z.im.is_finite()) || libm::hypot(z.re, z.im) > 1e8 * scale {
            continue;
        }
        if p.rank_at(z, ZERO_RANK_TOL) < rho {
            zeros.push(z);
        }
    }
    (rho, zeros)
}

/// (22): `rank [sI - A, B; C, 0] = rank [sI - A, B, N; C, 0, 0]` for all s,
/// compared through the normal ranks and the ranks of both pencils at the
/// invariant zeros of either. The data are balanced first (a state
/// similarity by powers of two, unit-size input and output scaling), which
/// changes no rank at any s.
pub fn reverse_linearization_condition(a: &Mat, b: &Mat, c: &Mat, n: &Mat) -> Condition22 {
    let nx = a.rows();
    let d = balance(a);
    let ab = Mat::from_fn(nx, nx, |i, j| a[(i, j)] * d[j] / d[i]);
    let bb = equilibrate_columns(&Mat::from_fn(nx, b.cols(), |i, j| b[(i, j)] / d[i]));
    let nb = equilibrate_columns(&Mat::from_fn(nx, n.cols(), |i, j| n[(i, j)] / d[i]));
    let cb = equilibrate_columns(&Mat::from_fn(nx, c.rows(), |i, j| c[(j, i)] * d[i])).t();
    let scale = ab.norm_fro().max(1.0);
    let m_rows = cb.rows();
    let build = |extra: Option<&Mat>| {
        let cols = nx + bb.cols() + extra.map_or(0, Mat::cols);
        let mut e = Mat::zeros(nx + m_rows, cols);
        let mut m = Mat::zeros(nx + m_rows, cols);
        e.set_block(0, 0, &Mat::identity(nx));
        m.set_block(0, 0, &ab);
        m.set_block(0, nx, &bb.scale(-1.0));
        if let Some(x) = extra {
            m.set_block(0, nx + bb.cols(), &x.scale(-1.0));
        }
        m.set_block(nx, 0, &cb.scale(-1.0));
        Pencil { e, m }
    };
    let plain = build(None);
    let ext = build(Some(&nb));
    let (rho1, z1) = pencil_zeros(&plain, scale);
    let (rho2, z2) = pencil_zeros(&ext, scale);
    let mut mismatch = None;
    for &z in z1.iter().chain(&z2) {
        let r1 = plain.rank_at(z, ZERO_RANK_TOL);
        let r2 = ext.rank_at(z, ZERO_RANK_TOL);
        if r1 != r2 {
            mismatch = Some((z, r1, r2));
            break;
        }
    }
    Condition22 {
        normal_rank_plain: rho1,
        normal_rank_extended: rho2,
        zeros_plain: z1,
        zeros_extended: z2,
        mismatch,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn staircase_finds_uncontrollable_mode() {
        let a = Mat::from_rows(&[[-1.0, 0.0, 0.0], [0.0, -2.0, 0.0], [0.0, 0.0, -3.0]]);
        let b = Mat::col(&[1.0, 1.0, 0.0]);
        let s = controllability(&a, &b);
        assert_eq!(s.controllable, 2);
        assert_eq!(s.uncontrollable_modes.len(), 1);
        // The isolated mode is -3 up to rounding.
        assert!((s.uncontrollable_modes[0].re + 3.0).abs() < 1e-12);
    }

    #[test]
    fn condition22_detects_zero_mismatch() {
        // Plant with a zero at s = -1 from u; N enters elsewhere.
        // x1' = x2, x2' = -x1 - x2 + u + n... choose y = x1 + x2: zero at -1.
        let a = Mat::from_rows(&[[0.0, 1.0], [-2.0, -3.0]]);
        let b = Mat::col(&[0.0, 1.0]);
        let c = Mat::row(&[1.0, 1.0]);
        let n_same = b.clone();
        let n_other = Mat::col(&[1.0, 0.0]);
        assert!(reverse_linearization_condition(&a, &b, &c, &n_same).holds());
        let r = reverse_linearization_condition(&a, &b, &c, &n_other);
        assert_eq!(r.zeros_plain.len(), 1);
        assert!((r.zeros_plain[0].re + 1.0).abs() < 1e-10);
        assert!(!r.holds());
    }
}
