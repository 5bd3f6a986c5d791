//! Small dense real matrices with deterministic scalar kernels.
//!
//! Every number the design stage hands to the emitter (gains, X, the ZOH
//! matrices, the observer gains) is computed with these kernels and never
//! with faer: faer dispatches at run time between SIMD code paths (AVX2+FMA,
//! AVX-512, scalar; see `docs/design.md`, "Determinism"), which can change the
//! last bits of a result between CPUs. Here every operation is a plain IEEE
//! `+ - * /` or `sqrt` in a fixed order (rustc never contracts `a * b + c`
//! into an FMA), and transcendental functions come from the `libm` crate, so
//! the same input gives the same bits on every machine.
//!
//! The matrices are tiny (at most a few dozen rows): the kernels are the
//! textbook loops, written for clarity and a fixed summation order, not speed.
//! This is deliberately not a general linear-algebra library: no views, no
//! generic scalars, no blocking.

use std::ops::{Index, IndexMut};

/// A dense real matrix, row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct Mat {
    rows: usize,
    cols: usize,
    data: Vec<f64>,
}

impl Mat {
    /// The `rows x cols` zero matrix.
    pub fn zeros(rows: usize, cols: usize) -> Mat {
        Mat {
            rows,
            cols,
            data: vec![0.0; rows * cols],
        }
    }

    /// The `n x n` identity.
    pub fn identity(n: usize) -> Mat {
        let mut m = Mat::zeros(n, n);
        for i in 0..n {
            m[(i, i)] = 1.0;
        }
        m
    }

    /// A matrix from a function of (row, column).
    pub fn from_fn(rows: usize, cols: usize, mut f: impl FnMut(usize, usize) -> f64) -> Mat {
        let mut m = Mat::zeros(rows, cols);
        for i in 0..rows {
            for j in 0..cols {
                m[(i, j)] = f(i, j);
            }
        }
        m
    }

    /// A matrix from rows; every row must have the same length.
    ///
    /// # Panics
    /// When the rows have different lengths (a programming error).
    pub fn from_rows<R: AsRef<[f64]>>(rows: &[R]) -> Mat {
        let r = rows.len();
        let c = rows.first().map_or(0, |row| row.as_ref().len());
        let mut m = Mat::zeros(r, c);
        for (i, row) in rows.iter().enumerate() {
            let row = row.as_ref();
            assert_eq!(row.len(), c, "ragged rows");
            m.data[i * c..(i + 1) * c].copy_from_slice(row);
        }
        m
    }

    /// A column vector.
    pub fn col(v: &[f64]) -> Mat {
        Mat {
            rows: v.len(),
            cols: 1,
            data: v.to_vec(),
        }
    }

    /// A row vector.
    pub fn row(v: &[f64]) -> Mat {
        Mat {
            rows: 1,
            cols: v.len(),
            data: v.to_vec(),
        }
    }

    /// A diagonal matrix.
    pub fn diag(v: &[f64]) -> Mat {
        let mut m = Mat::zeros(v.len(), v.len());
        for (i, x) in v.iter().enumerate() {
            m[(i, i)] = *x;
        }
        m
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// The entries, row-major.
    pub fn as_slice(&self) -> &[f64] {
        &self.data
    }

    /// The rows as nested vectors (the JSON layout of DESIGN.md §5).
    pub fn to_rows(&self) -> Vec<Vec<f64>> {
        (0..self.rows)
            .map(|i| self.data[i * self.cols..(i + 1) * self.cols].to_vec())
            .collect()
    }

    /// The transpose.
    pub fn t(&self) -> Mat {
        Mat::from_fn(self.cols, self.rows, |i, j| self[(j, i)])
    }

    /// `self * other`, summing over k in ascending order.
    ///
    /// # Panics
    /// On a dimension mismatch (a programming error).
    pub fn mul(&self, other: &Mat) -> Mat {
        assert_eq!(self.cols, other.rows, "dimension mismatch in mul");
        let mut out = Mat::zeros(self.rows, other.cols);
        for i in 0..self.rows {
            for k in 0..self.cols {
                let a = self[(i, k)];
                if a == 0.0 {
                    continue;
                }
                for j in 0..other.cols {
                    out.data[i * other.cols + j] += a * other.data[k * other.cols + j];
                }
            }
        }
        out
    }

    /// `self + other`.
    pub fn add(&self, other: &Mat) -> Mat {
        self.zip(other, |a, b| a + b)
    }

    /// `self - other`.
    pub fn sub(&self, other: &Mat) -> Mat {
        self.zip(other, |a, b| a - b)
    }

    /// `s * self`.
    pub fn scale(&self, s: f64) -> Mat {
        self.map(|a| s * a)
    }

    /// Entry-wise map.
    pub fn map(&self, f: impl Fn(f64) -> f64) -> Mat {
        Mat {
            rows: self.rows,
            cols: self.cols,
            data: self.data.iter().map(|&a| f(a)).collect(),
        }
    }

    fn zip(&self, other: &Mat, f: impl Fn(f64, f64) -> f64) -> Mat {
        assert_eq!(
            (self.rows, self.cols),
            (other.rows, other.cols),
            "dimension mismatch"
        );
        Mat {
            rows: self.rows,
            cols: self.cols,
            data: self
                .data
                .iter()
                .zip(&other.data)
                .map(|(&a, &b)| f(a, b))
                .collect(),
        }
    }

    /// The `nr x nc` block starting at (r0, c0).
    pub fn block(&self, r0: usize, c0: usize, nr: usize, nc: usize) -> Mat {
        Mat::from_fn(nr, nc, |i, j| self[(r0 + i, c0 + j)])
    }

    /// Writes `b` into `self` with its top-left corner at (r0, c0).
    pub fn set_block(&mut self, r0: usize, c0: usize, b: &Mat) {
        for i in 0..b.rows {
            for j in 0..b.cols {
                self[(r0 + i, c0 + j)] = b[(i, j)];
            }
        }
    }

    /// Block matrix from a grid of blocks; `None` is a zero block. Row
    /// heights come from the first `Some` in each block row, column widths
    /// from the first `Some` in each block column.
    ///
    /// # Panics
    /// When a block row or column is all `None` or sizes disagree.
    pub fn blocks(grid: &[&[Option<&Mat>]]) -> Mat {
        let heights: Vec<usize> = grid
            .iter()
            .map(|row| row.iter().flatten().next().expect("empty block row").rows)
            .collect();
        let ncols = grid[0].len();
        let widths: Vec<usize> = (0..ncols)
            .map(|j| {
                grid.iter()
                    .find_map(|row| row[j])
                    .expect("empty block column")
                    .cols
            })
            .collect();
        let mut out = Mat::zeros(heights.iter().sum(), widths.iter().sum());
        let mut r0 = 0;
        for (bi, row) in grid.iter().enumerate() {
            let mut c0 = 0;
            for (bj, b) in row.iter().enumerate() {
                if let Some(b) = b {
                    assert_eq!((b.rows, b.cols), (heights[bi], widths[bj]), "block size");
                    out.set_block(r0, c0, b);
                }
                c0 += widths[bj];
            }
            r0 += heights[bi];
        }
        out
    }

    /// Largest absolute entry.
    pub fn max_abs(&self) -> f64 {
        self.data.iter().fold(0.0, |m, &a| m.max(a.abs()))
    }

    /// Induced 1-norm (largest column sum).
    pub fn norm1(&self) -> f64 {
        (0..self.cols)
            .map(|j| (0..self.rows).map(|i| self[(i, j)].abs()).sum::<f64>())
            .fold(0.0, f64::max)
    }

    /// Frobenius norm.
    pub fn norm_fro(&self) -> f64 {
        self.data.iter().map(|a| a * a).sum::<f64>().sqrt()
    }

    /// Whether every entry is finite.
    pub fn is_finite(&self) -> bool {
        self.data.iter().all(|a| a.is_finite())
    }

    /// Row `i` as a slice.
    pub fn row_slice(&self, i: usize) -> &[f64] {
        &self.data[i * self.cols..(i + 1) * self.cols]
    }

    /// Column `j` as a vector.
    pub fn col_vec(&self, j: usize) -> Vec<f64> {
        (0..self.rows).map(|i| self[(i, j)]).collect()
    }
}

impl Index<(usize, usize)> for Mat {
    type Output = f64;
    fn index(&self, (i, j): (usize, usize)) -> &f64 {
        debug_assert!(i < self.rows && j < self.cols);
        &self.data[i * self.cols + j]
    }
}

impl IndexMut<(usize, usize)> for Mat {
    fn index_mut(&mut self, (i, j): (usize, usize)) -> &mut f64 {
        debug_assert!(i < self.rows && j < self.cols);
        &mut self.data[i * self.cols + j]
    }
}

/// Kronecker product `a ⊗ b`.
pub fn kron(a: &Mat, b: &Mat) -> Mat {
    Mat::from_fn(a.rows * b.rows, a.cols * b.cols, |i, j| {
        a[(i / b.rows, j / b.cols)] * b[(i % b.rows, j % b.cols)]
    })
}

/// An LU factorisation with partial (row) pivoting, `P A = L U`.
#[derive(Clone, Debug)]
pub struct Lu {
    lu: Mat,
    perm: Vec<usize>,
    sign: f64,
    min_pivot: f64,
    max_pivot: f64,
}

impl Lu {
    /// Factorises a square matrix. Always succeeds; an exactly zero pivot
    /// is recorded and [`Lu::is_singular`] reports it.
    pub fn new(a: &Mat) -> Lu {
        assert_eq!(a.rows, a.cols, "LU of a non-square matrix");
        let n = a.rows;
        let mut lu = a.clone();
        let mut perm: Vec<usize> = (0..n).collect();
        let mut sign = 1.0;
        let mut min_pivot = f64::INFINITY;
        let mut max_pivot: f64 = 0.0;
        for k in 0..n {
            // Pivot: the first row with the largest |entry| (ties: lowest index).
            let mut p = k;
            let mut best = lu[(k, k)].abs();
            for i in k + 1..n {
                let v = lu[(i, k)].abs();
                if v > best {
                    best = v;
                    p = i;
                }
            }
            if p != k {
                for j in 0..n {
                    let t = lu[(k, j)];
                    lu[(k, j)] = lu[(p, j)];
                    lu[(p, j)] = t;
                }
                perm.swap(k, p);
                sign = -sign;
            }
            min_pivot = min_pivot.min(best);
            max_pivot = max_pivot.max(best);
            let piv = lu[(k, k)];
            if piv == 0.0 {
                continue;
            }
            for i in k + 1..n {
                let l = lu[(i, k)] / piv;
                lu[(i, k)] = l;
                if l != 0.0 {
                    for j in k + 1..n {
                        let u = lu[(k, j)];
                        lu[(i, j)] -= l * u;
                    }
                }
            }
        }
        if n == 0 {
            min_pivot = 1.0;
            max_pivot = 1.0;
        }
        Lu {
            lu,
            perm,
            sign,
            min_pivot,
            max_pivot,
        }
    }

    /// Whether a pivot is exactly zero.
    pub fn is_singular(&self) -> bool {
        self.min_pivot == 0.0
    }

    /// Smallest over largest pivot magnitude: a cheap indicator of near
    /// singularity (not a condition number).
    pub fn pivot_ratio(&self) -> f64 {
        if self.max_pivot == 0.0 {
            0.0
        } else {
            self.min_pivot / self.max_pivot
        }
    }

    /// Solves `A x = b` for every column of `b`.
    pub fn solve(&self, b: &Mat) -> Mat {
        let n = self.lu.rows;
        assert_eq!(b.rows, n, "dimension mismatch in solve");
        let mut x = Mat::from_fn(n, b.cols, |i, j| b[(self.perm[i], j)]);
        for c in 0..b.cols {
            for i in 0..n {
                let mut s = x[(i, c)];
                for k in 0..i {
                    s -= self.lu[(i, k)] * x[(k, c)];
                }
                x[(i, c)] = s;
            }
            for i in (0..n).rev() {
                let mut s = x[(i, c)];
                for k in i + 1..n {
                    s -= self.lu[(i, k)] * x[(k, c)];
                }
                x[(i, c)] = s / self.lu[(i, i)];
            }
        }
        x
    }

    /// Solves `x A = b` (b a row block): `A^T x^T = b^T`.
    pub fn solve_left(&self, b: &Mat) -> Mat {
        let n = self.lu.rows;
        assert_eq!(b.cols, n, "dimension mismatch in solve_left");
        // x A = b  <=>  x P^T L U = b: solve y U = b, z L = y, x = z P.
        let mut out = Mat::zeros(b.rows, n);
        for r in 0..b.rows {
            let mut y = b.row_slice(r).to_vec();
            for j in 0..n {
                let mut s = y[j];
                for (k, yk) in y.iter().enumerate().take(j) {
                    s -= yk * self.lu[(k, j)];
                }
                y[j] = s / self.lu[(j, j)];
            }
            for j in (0..n).rev() {
                let mut s = y[j];
                for (k, yk) in y.iter().enumerate().skip(j + 1) {
                    s -= yk * self.lu[(k, j)];
                }
                y[j] = s;
            }
            for (j, v) in y.iter().enumerate() {
                out[(r, self.perm[j])] = *v;
            }
        }
        out
    }

    /// log |det A| (natural logarithm, `libm`), `-inf` when singular.
    pub fn log_abs_det(&self) -> f64 {
        (0..self.lu.rows)
            .map(|i| libm::log(self.lu[(i, i)].abs()))
            .sum()
    }

    /// The sign of det A (`0.0` when singular).
    pub fn det_sign(&self) -> f64 {
        if self.is_singular() {
            return 0.0;
        }
        let mut s = self.sign;
        for i in 0..self.lu.rows {
            if self.lu[(i, i)] < 0.0 {
                s = -s;
            }
        }
        s
    }
}

/// Solves `A x = b` with partial pivoting and one step of iterative
/// refinement; `None` when A is exactly singular or the result is not finite.
pub fn solve(a: &Mat, b: &Mat) -> Option<Mat> {
    let lu = Lu::new(a);
    if lu.is_singular() {
        return None;
    }
    let mut x = lu.solve(b);
    let r = b.sub(&a.mul(&x));
    x = x.add(&lu.solve(&r));
    x.is_finite().then_some(x)
}

/// The inverse, `None` when exactly singular or not finite.
pub fn inverse(a: &Mat) -> Option<Mat> {
    let lu = Lu::new(a);
    if lu.is_singular() {
        return None;
    }
    let x = lu.solve(&Mat::identity(a.rows));
    x.is_finite().then_some(x)
}

/// Least-squares solution of `A x = b` (A tall, full column rank) by
/// Householder QR; `None` when a column is (numerically exactly) dependent.
pub fn lstsq(a: &Mat, b: &Mat) -> Option<Mat> {
    let (m, n) = (a.rows, a.cols);
    assert!(m >= n && b.rows == m, "lstsq needs a tall system");
    let mut r = a.clone();
    let mut y = b.clone();
    for k in 0..n {
        let v = householder_vector(&(k..m).map(|i| r[(i, k)]).collect::<Vec<_>>());
        if let Some((v, _beta)) = v {
            apply_reflector_left(&mut r, &v, k, k);
            apply_reflector_left(&mut y, &v, k, 0);
        }
    }
    let mut x = Mat::zeros(n, b.cols);
    for c in 0..b.cols {
        for i in (0..n).rev() {
            let mut s = y[(i, c)];
            for k in i + 1..n {
                s -= r[(i, k)] * x[(k, c)];
            }
            if r[(i, i)] == 0.0 {
                return None;
            }
            x[(i, c)] = s / r[(i, i)];
        }
    }
    x.is_finite().then_some(x)
}

/// A Householder vector `v` (with `v[0] = 1` implied scaling) and `beta`
/// such that `(I - 2 v v^T / v^T v) x = beta e1`. `None` when the tail of `x`
/// is already zero (the reflector would be the identity up to sign, and
/// skipping it keeps exact structure exact).
pub fn householder_vector(x: &[f64]) -> Option<(Vec<f64>, f64)> {
    if x.len() <= 1 || x[1..].iter().all(|&t| t == 0.0) {
        return None;
    }
    let scale = x.iter().fold(0.0f64, |m, &t| m.max(t.abs()));
    let norm = scale
        * x.iter()
            .map(|t| (t / scale) * (t / scale))
            .sum::<f64>()
            .sqrt();
    let beta = if x[0] >= 0.0 { -norm } else { norm };
    let mut v = x.to_vec();
    v[0] -= beta;
    Some((v, beta))
}

/// Applies `I - 2 v v^T / v^T v` to rows `r0..r0+len(v)` of `m`, columns `c0..`.
pub fn apply_reflector_left(m: &mut Mat, v: &[f64], r0: usize, c0: usize) {
    let vv: f64 = v.iter().map(|t| t * t).sum();
    if vv == 0.0 {
        return;
    }
    for j in c0..m.cols {
        let mut s = 0.0;
        for (k, vk) in v.iter().enumerate() {
            s += vk * m[(r0 + k, j)];
        }
        let f = 2.0 * s / vv;
        for (k, vk) in v.iter().enumerate() {
            m[(r0 + k, j)] -= f * vk;
        }
    }
}

/// Applies `I - 2 v v^T / v^T v` from the right to columns `c0..c0+len(v)`.
pub fn apply_reflector_right(m: &mut Mat, v: &[f64], c0: usize) {
    let vv: f64 = v.iter().map(|t| t * t).sum();
    if vv == 0.0 {
        return;
    }
    for i in 0..m.rows {
        let mut s = 0.0;
        for (k, vk) in v.iter().enumerate() {
            s += m[(i, c0 + k)] * vk;
        }
        let f = 2.0 * s / vv;
        for (k, vk) in v.iter().enumerate() {
            m[(i, c0 + k)] -= f * vk;
        }
    }
}

/// Diagonal balancing by powers of two (the scaling step of LAPACK's
/// `dgebal`, no permutations): returns `d` such that `D^-1 A D` has row and
/// column norms of similar size, `D = diag(d)`. Powers of two make the
/// scaling exact, so balancing never adds rounding error.
pub fn balance(a: &Mat) -> Vec<f64> {
    let n = a.rows;
    let mut d = vec![1.0; n];
    let mut m = a.clone();
    for _sweep in 0..100 {
        let mut converged = true;
        for i in 0..n {
            let mut c = 0.0;
            let mut r = 0.0;
            for j in 0..n {
                if j != i {
                    c += m[(j, i)].abs();
                    r += m[(i, j)].abs();
                }
            }
            // (non-finite sums would scale forever)
            if c == 0.0 || r == 0.0 || !(c + r).is_finite() {
                continue;
            }
            let s = c + r;
            let mut f = 1.0;
            let (mut cc, mut rr) = (c, r);
            while cc < rr / 2.0 {
                cc *= 2.0;
                rr /= 2.0;
                f *= 2.0;
            }
            while cc >= rr * 2.0 {
                cc /= 2.0;
                rr *= 2.0;
                f /= 2.0;
            }
            if cc + rr < 0.95 * s {
                converged = false;
                d[i] *= f;
                for j in 0..n {
                    m[(j, i)] *= f;
                    m[(i, j)] /= f;
                }
            }
        }
        if converged {
            break;
        }
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lu_solves_and_reports_singularity() {
        let a = Mat::from_rows(&[[2.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 1.0, 4.0]]);
        let b = Mat::col(&[1.0, 2.0, 3.0]);
        let x = solve(&a, &b).unwrap();
        // Residual at rounding level: these entries are O(1).
        assert!(a.mul(&x).sub(&b).max_abs() < 1e-15);
        let xl = Lu::new(&a).solve_left(&b.t());
        assert!(xl.mul(&a).sub(&b.t()).max_abs() < 1e-15);
        let s = Mat::from_rows(&[[1.0, 2.0], [2.0, 4.0]]);
        assert!(solve(&s, &Mat::col(&[1.0, 1.0])).is_none());
    }

    #[test]
    fn lstsq_recovers_consistent_solution() {
        let a = Mat::from_rows(&[[1.0, 0.0], [1.0, 1.0], [0.0, 2.0]]);
        let x0 = Mat::col(&[0.5, -1.5]);
        let x = lstsq(&a, &a.mul(&x0)).unwrap();
        assert!(x.sub(&x0).max_abs() < 1e-15);
    }

    #[test]
    fn balancing_is_exact_similarity() {
        let a = Mat::from_rows(&[[0.0, 1.0, 0.0], [-2000.0, -2.0, 20.0], [0.0, 0.0, -100.0]]);
        let d = balance(&a);
        assert!(d.iter().all(|x| x.log2().fract() == 0.0));
    }
}
