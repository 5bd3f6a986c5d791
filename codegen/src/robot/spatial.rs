//! The small amount of 3-D geometry the robot stage needs: URDF roll-pitch-yaw
//! rotations, joint motions, composition of placements, moving a body's mass
//! properties into another frame and combining bodies exactly (parallel-axis
//! theorem), and the principal moments of an inertia tensor.
//!
//! Plain arrays, no linear-algebra crate: this is not the dynamics. Sines and
//! cosines come from `libm` so the numbers are the same on every platform.

use super::model::{Inertia, Mat3, Placement, Vec3};

/// `a * b`.
pub(crate) fn mat_mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut m = [[0.0; 3]; 3];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    m
}

/// `a * v`.
pub(crate) fn mat_vec(a: &Mat3, v: &Vec3) -> Vec3 {
    [
        a[0][0] * v[0] + a[0][1] * v[1] + a[0][2] * v[2],
        a[1][0] * v[0] + a[1][1] * v[1] + a[1][2] * v[2],
        a[2][0] * v[0] + a[2][1] * v[1] + a[2][2] * v[2],
    ]
}

/// `a^T`.
pub(crate) fn transpose(a: &Mat3) -> Mat3 {
    [
        [a[0][0], a[1][0], a[2][0]],
        [a[0][1], a[1][1], a[2][1]],
        [a[0][2], a[1][2], a[2][2]],
    ]
}

fn add(a: &Vec3, b: &Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn scale(s: f64, v: &Vec3) -> Vec3 {
    [s * v[0], s * v[1], s * v[2]]
}

/// Euclidean norm.
pub(crate) fn norm(v: &Vec3) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// The URDF convention: `R = Rz(yaw) Ry(pitch) Rx(roll)` for `rpy = [roll, pitch, yaw]`.
pub(crate) fn rpy_matrix(rpy: &Vec3) -> Mat3 {
    let (sr, cr) = (libm::sin(rpy[0]), libm::cos(rpy[0]));
    let (sp, cp) = (libm::sin(rpy[1]), libm::cos(rpy[1]));
    let (sy, cy) = (libm::sin(rpy[2]), libm::cos(rpy[2]));
    [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
}

/// Rotation by `angle` about the unit vector `axis` (Rodrigues).
pub(crate) fn axis_angle(axis: &Vec3, angle: f64) -> Mat3 {
    let (s, c) = (libm::sin(angle), libm::cos(angle));
    let t = 1.0 - c;
    let [x, y, z] = *axis;
    [
        [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
        [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
        [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
    ]
}

/// A placement from URDF-style `xyz` and `rpy`.
pub(crate) fn placement(xyz: &Vec3, rpy: &Vec3) -> Placement {
    Placement {
        rotation: rpy_matrix(rpy),
        translation: *xyz,
    }
}

/// `a * b`: the frame `b` (given in frame `a`) expressed in `a`'s parent.
pub(crate) fn compose(a: &Placement, b: &Placement) -> Placement {
    Placement {
        rotation: mat_mul(&a.rotation, &b.rotation),
        translation: add(&mat_vec(&a.rotation, &b.translation), &a.translation),
    }
}

/// `R I R^T`: an inertia tensor given in a rotated frame, in the outer frame.
pub(crate) fn rotate_inertia(r: &Mat3, i: &Mat3) -> Mat3 {
    mat_mul(&mat_mul(r, i), &transpose(r))
}

/// A body's mass properties, given in frame `x`, expressed in `x`'s parent.
pub(crate) fn transform_inertia(x: &Placement, body: &Inertia) -> Inertia {
    Inertia {
        mass: body.mass,
        com: add(&mat_vec(&x.rotation, &body.com), &x.translation),
        inertia: rotate_inertia(&x.rotation, &body.inertia),
    }
}

/// Inertia of a point mass `m` at offset `d` from the reference point:
/// `m (|d|^2 E - d d^T)` (parallel-axis theorem).
fn steiner(m: f64, d: &Vec3) -> Mat3 {
    let d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    let mut s = [[0.0; 3]; 3];
    for (i, row) in s.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            let e = if i == j { d2 } else { 0.0 };
            *x = m * (e - d[i] * d[j]);
        }
    }
    s
}

/// The rigid union of several bodies given in one frame: total mass, the
/// mass-weighted COM and the inertia about that COM. Massless bodies add
/// their rotational inertia (if any) and do not move the COM; a union
/// without mass has its COM at the origin.
pub(crate) fn combine(bodies: &[Inertia]) -> Inertia {
    let mass: f64 = bodies.iter().map(|b| b.mass).sum();
    let com = if mass > 0.0 {
        let moment = bodies
            .iter()
            .fold([0.0; 3], |acc, b| add(&acc, &scale(b.mass, &b.com)));
        scale(1.0 / mass, &moment)
    } else {
        [0.0; 3]
    };
    let mut inertia = [[0.0; 3]; 3];
    for b in bodies {
        let d = [b.com[0] - com[0], b.com[1] - com[1], b.com[2] - com[2]];
        let s = steiner(b.mass, &d);
        for i in 0..3 {
            for j in 0..3 {
                inertia[i][j] += b.inertia[i][j] + s[i][j];
            }
        }
    }
    // Exact symmetry (the sums above are symmetric up to rounding).
    for (i, j) in [(1, 0), (2, 0), (2, 1)] {
        let m = 0.5 * (inertia[i][j] + inertia[j][i]);
        inertia[i][j] = m;
        inertia[j][i] = m;
    }
    Inertia { mass, com, inertia }
}

/// Eigenvalues of a symmetric 3x3 matrix, ascending (cyclic Jacobi).
pub(crate) fn symmetric_eigenvalues(m: &Mat3) -> [f64; 3] {
    let (mut e, _) = symmetric_eigen(m);
    e.sort_by(f64::total_cmp);
    e
}

/// Eigenvalues (unordered) and eigenvectors (the columns of V, `m = V
/// diag(e) V^T`) of a symmetric 3x3 matrix, by cyclic Jacobi.
pub(crate) fn symmetric_eigen(m: &Mat3) -> ([f64; 3], Mat3) {
    let mut a = *m;
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _sweep in 0..64 {
        let off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
        let diag = a[0][0] * a[0][0] + a[1][1] * a[1][1] + a[2][2] * a[2][2];
        if off <= f64::EPSILON * f64::EPSILON * diag || off == 0.0 {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            let apq = a[p][q];
            if apq == 0.0 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * apq);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            // a <- G^T a G with the rotation G in the (p, q) plane.
            for row in a.iter_mut() {
                let (akp, akq) = (row[p], row[q]);
                row[p] = c * akp - s * akq;
                row[q] = s * akp + c * akq;
            }
            let (rp, rq) = (a[p], a[q]);
            a[p] = std::array::from_fn(|k| c * rp[k] - s * rq[k]);
            a[q] = std::array::from_fn(|k| s * rp[k] + c * rq[k]);
            // V <- V G
            for row in v.iter_mut() {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    ([a[0][0], a[1][1], a[2][2]], v)
}

/// The physically valid inertia tensor nearest to `i` (about the COM) in
/// the Frobenius norm. An inertia is physical exactly when its principal
/// moments obey the triangle inequalities `l_a <= l_b + l_c` (which imply
/// `l >= 0`); that set of moments is permutation-invariant and convex, so
/// the nearest tensor keeps the principal axes (von Neumann's trace
/// inequality) and its moments are the Euclidean projection of `i`'s onto
/// the set ([`nearest_physical_moments`]). A physical tensor comes back
/// unchanged up to rounding.
pub(crate) fn nearest_physical_inertia(i: &Mat3) -> Mat3 {
    let (l, v) = symmetric_eigen(i);
    let repaired = nearest_physical_moments(l);
    let mut out = [[0.0; 3]; 3];
    for (r, row) in out.iter_mut().enumerate() {
        for (c, x) in row.iter_mut().enumerate() {
            *x = (0..3).map(|k| v[r][k] * repaired[k] * v[c][k]).sum();
        }
    }
    // exactly symmetric
    for (r, c) in [(1, 0), (2, 0), (2, 1)] {
        let m = 0.5 * (out[r][c] + out[c][r]);
        out[r][c] = m;
        out[c][r] = m;
    }
    out
}

/// The Euclidean projection of principal moments onto the physical set
/// `{l : l_a <= l_b + l_c for every a}`. The set is the image of `s >= 0`
/// under `l_k = s_1 + s_2 + s_3 - s_k` (s: the second moments of the mass
/// along the principal axes), so the projection is a non-negative least
/// squares problem in s with three unknowns, solved exactly over its eight
/// active sets.
pub(crate) fn nearest_physical_moments(l: [f64; 3]) -> [f64; 3] {
    let physical = (0..3).all(|a| l[a] <= l[(a + 1) % 3] + l[(a + 2) % 3]);
    if physical {
        return l;
    }
    // column k of T (l = T s): ones except a 0 at k
    let col = |k: usize| -> [f64; 3] { std::array::from_fn(|r| if r == k { 0.0 } else { 1.0 }) };
    let dot = |a: &[f64; 3], b: &[f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let mut best = ([0.0; 3], dot(&l, &l));
    for mask in 1u32..8 {
        let free: Vec<usize> = (0..3).filter(|k| mask & (1 << k) != 0).collect();
        let cols: Vec<[f64; 3]> = free.iter().map(|&k| col(k)).collect();
        // normal equations on the free columns (at most 3 x 3, well
        // conditioned: T has eigenvalues 2, -1, -1)
        let m = cols.len();
        let mut a: Vec<Vec<f64>> = (0..m)
            .map(|i| {
                let mut row: Vec<f64> = (0..m).map(|j| dot(&cols[i], &cols[j])).collect();
                row.push(dot(&cols[i], &l));
                row
            })
            .collect();
        let Some(s) = solve_small(&mut a) else {
            continue;
        };
        if s.iter().any(|&x| x < 0.0) {
            continue;
        }
        let fit: [f64; 3] = std::array::from_fn(|r| (0..m).map(|i| cols[i][r] * s[i]).sum::<f64>());
        let d: [f64; 3] = std::array::from_fn(|r| fit[r] - l[r]);
        let err = dot(&d, &d);
        if err < best.1 {
            best = (fit, err);
        }
    }
    best.0
}

/// Gaussian elimination with partial pivoting on an augmented m x (m + 1)
/// system; `None` if singular.
fn solve_small(a: &mut [Vec<f64>]) -> Option<Vec<f64>> {
    let m = a.len();
    for c in 0..m {
        let p = (c..m).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))?;
        if a[p][c].abs() < 1e-12 {
            return None;
        }
        a.swap(c, p);
        let (top, rest) = a.split_at_mut(c + 1);
        let pivot = &top[c];
        for row in rest.iter_mut() {
            let f = row[c] / pivot[c];
            for (x, p) in row[c..].iter_mut().zip(&pivot[c..]) {
                *x -= f * p;
            }
        }
    }
    let mut x = vec![0.0; m];
    for r in (0..m).rev() {
        let s: f64 = (r + 1..m).map(|k| a[r][k] * x[k]).sum();
        x[r] = (a[r][m] - s) / a[r][r];
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * (1.0 + a.abs().max(b.abs()))
    }

    #[test]
    fn the_nearest_physical_inertia_repairs_only_what_is_impossible() {
        use crate::robot::validate::inertia_problem;
        // romeo_small's RShoulderYawLink as written: iyy exceeds ixx + izz
        let bad = [
            [0.000742356, 0.000617202, 5.98521e-06],
            [0.000617202, 0.00649989, -1.07417e-06],
            [5.98521e-06, -1.07417e-06, 0.000664209],
        ];
        assert!(inertia_problem(&bad).is_some());
        let fixed = nearest_physical_inertia(&bad);
        assert!(inertia_problem(&fixed).is_none(), "{fixed:?}");
        let [a, b, c] = symmetric_eigenvalues(&fixed);
        // on the boundary: the largest moment is the sum of the others,
        // reached by moving each moment by a third of the excess g = c - a
        // - b (the Euclidean projection onto the plane c = a + b)
        assert!(close(c, a + b), "{a} {b} {c}");
        let [a0, b0, c0] = symmetric_eigenvalues(&bad);
        let g = c0 - a0 - b0;
        for (got, want) in [(a, a0 + g / 3.0), (b, b0 + g / 3.0), (c, c0 - g / 3.0)] {
            assert!((got - want).abs() <= 1e-12 * c0, "{got} vs {want}");
        }
        // a negative moment as well: (-1, 1, 1) -> the nearest physical
        // moments, checked by brute force over a grid of the boundary
        let p = nearest_physical_moments([-1.0, 1.0, 1.0]);
        assert!(
            (0..3).all(|k| p[k] <= p[(k + 1) % 3] + p[(k + 2) % 3] + 1e-12),
            "{p:?}"
        );
        let dist = |q: [f64; 3]| {
            ((q[0] + 1.0).powi(2) + (q[1] - 1.0).powi(2) + (q[2] - 1.0).powi(2)).sqrt()
        };
        for i in 0..=40 {
            for j in 0..=40 {
                let (s1, s2) = (i as f64 / 20.0, j as f64 / 20.0);
                for s3 in [0.0, 0.5, 1.0] {
                    let q = [s2 + s3, s1 + s3, s1 + s2];
                    assert!(dist(p) <= dist(q) + 1e-12, "{p:?} is farther than {q:?}");
                }
            }
        }
        // a second repair changes nothing, nor does a repair of a valid one
        let valid = [[0.06, 0.001, 0.0], [0.001, 0.06, 0.002], [0.0, 0.002, 0.1]];
        for m in [fixed, valid] {
            let again = nearest_physical_inertia(&m);
            for r in 0..3 {
                for k in 0..3 {
                    assert!(
                        (again[r][k] - m[r][k]).abs() <= 1e-13 * 0.1,
                        "{again:?} vs {m:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn rpy_is_z_y_x() {
        let (r, p, y) = (0.3, -0.7, 1.1);
        let expected = mat_mul(
            &axis_angle(&[0.0, 0.0, 1.0], y),
            &mat_mul(
                &axis_angle(&[0.0, 1.0, 0.0], p),
                &axis_angle(&[1.0, 0.0, 0.0], r),
            ),
        );
        let got = rpy_matrix(&[r, p, y]);
        for i in 0..3 {
            for j in 0..3 {
                assert!(close(got[i][j], expected[i][j]));
            }
        }
    }

    #[test]
    fn combining_two_point_masses() {
        let a = Inertia {
            mass: 1.0,
            com: [1.0, 0.0, 0.0],
            inertia: [[0.0; 3]; 3],
        };
        let b = Inertia {
            com: [-1.0, 0.0, 0.0],
            ..a
        };
        let c = combine(&[a, b]);
        assert!(close(c.mass, 2.0));
        assert!(close(c.com[0], 0.0));
        assert!(close(c.inertia[0][0], 0.0));
        assert!(close(c.inertia[1][1], 2.0));
        assert!(close(c.inertia[2][2], 2.0));
    }

    #[test]
    fn eigenvalues_of_a_rotated_tensor() {
        let d = [[0.1, 0.0, 0.0], [0.0, 0.2, 0.0], [0.0, 0.0, 0.25]];
        let r = rpy_matrix(&[0.4, 0.9, -2.0]);
        let e = symmetric_eigenvalues(&rotate_inertia(&r, &d));
        assert!(close(e[0], 0.1) && close(e[1], 0.2) && close(e[2], 0.25));
    }
}
