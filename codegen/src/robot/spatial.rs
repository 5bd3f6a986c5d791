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
    let mut a = *m;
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
        }
    }
    let mut e = [a[0][0], a[1][1], a[2][2]];
    e.sort_by(f64::total_cmp);
    e
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * (1.0 + a.abs().max(b.abs()))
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
