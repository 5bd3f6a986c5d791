//! The joint-space inertia matrix M(q) by the composite rigid body algorithm
//! on the graph, upper triangle once (the lower mirrors it).
//!
//! Composite bodies are carried as (mass, first moment h = m c, rotational
//! inertia about the frame origin) in canonical body coordinates and moved to
//! the parent with `P Rz(q)`; each column is the momentum of a unit motion of
//! its joint, transported to the root.

use crate::robot::JointKind;
use crate::sym::{Graph, Id};

use super::spatial::{M3, V3, add3, cross, mat_mul, mat_vec, rot_z, skew, transpose};
use super::tree::SymTree;

/// Rotation of the child's canonical frame in the parent's at angle q:
/// `P Rz(q)` for revolute joints, `P` for prismatic ones.
pub fn joint_rotation(g: &mut Graph, t: &SymTree, i: usize, q: Id) -> M3 {
    let p = t.rotation[i];
    match t.tree.bodies[i].kind {
        JointKind::Prismatic => p,
        JointKind::Revolute => {
            let c = g.cos(q);
            let s = g.sin(q);
            let z = g.zero();
            let o = g.one();
            let ns = g.neg(s);
            let rz = [[c, ns, z], [s, c, z], [z, z, o]];
            mat_mul(g, &p, &rz)
        }
    }
}

/// Origin of the child's frame in the parent's at joint value q.
pub fn joint_translation(g: &mut Graph, t: &SymTree, i: usize, q: Id) -> V3 {
    let r = t.translation[i];
    match t.tree.bodies[i].kind {
        JointKind::Revolute => r,
        JointKind::Prismatic => {
            // r0 + P e_z q
            let p = t.rotation[i];
            let axis = [p[0][2], p[1][2], p[2][2]];
            let shift = [g.mul(axis[0], q), g.mul(axis[1], q), g.mul(axis[2], q)];
            add3(g, r, shift)
        }
    }
}

/// E v with E = P Rz(q) (revolute) or P (prismatic), using cos/sin nodes.
pub fn rotate_to_parent(g: &mut Graph, t: &SymTree, i: usize, q: Id, v: V3) -> V3 {
    let v = match t.tree.bodies[i].kind {
        JointKind::Prismatic => v,
        JointKind::Revolute => {
            let c = g.cos(q);
            let s = g.sin(q);
            rot_z(g, c, s, v)
        }
    };
    mat_vec(g, &t.rotation[i], v)
}

/// Rotational inertia about the frame origin from the one about the COM:
/// `I_o = I_c - m [c]x^2`.
pub fn inertia_about_origin(g: &mut Graph, mass: Id, com: V3, inertia_com: &M3) -> M3 {
    let cx = skew(g, com);
    let cx2 = mat_mul(g, &cx, &cx);
    let mut out = *inertia_com;
    for i in 0..3 {
        for j in i..3 {
            let t = g.mul(mass, cx2[i][j]);
            out[i][j] = g.sub(inertia_com[i][j], t);
            out[j][i] = out[i][j];
        }
    }
    out
}

/// `E S E^T` for a symmetric S in the child's frame and E the joint
/// rotation: for revolute joints `P (Rz S Rz^T) P^T`, with the inner
/// product in closed form through the double angle (cos 2q = c^2 - s^2,
/// sin 2q = 2 c s), about 18 operations instead of two generic products.
pub fn rotate_symmetric(g: &mut Graph, t: &SymTree, i: usize, q: Id, s: &M3) -> M3 {
    let p = t.rotation[i];
    let inner = match t.tree.bodies[i].kind {
        JointKind::Prismatic => *s,
        JointKind::Revolute => {
            let c = g.cos(q);
            let sn = g.sin(q);
            let cc = g.mul(c, c);
            let ss = g.mul(sn, sn);
            let c2 = g.sub(cc, ss);
            let cs = g.mul(c, sn);
            let s2 = g.scale(2.0, cs);
            let (a, b, d, e, f) = (s[0][0], s[1][1], s[0][1], s[0][2], s[1][2]);
            let apb = g.add(a, b);
            let half_sum = g.scale(0.5, apb);
            let amb = g.sub(a, b);
            let half_diff = g.scale(0.5, amb);
            let kc = g.mul(half_diff, c2);
            let ds = g.mul(d, s2);
            let w = g.sub(kc, ds);
            let a00 = g.add(half_sum, w);
            let a11 = g.sub(half_sum, w);
            let ks = g.mul(half_diff, s2);
            let dc = g.mul(d, c2);
            let a01 = g.add(ks, dc);
            let ce = g.mul(c, e);
            let sf = g.mul(sn, f);
            let a02 = g.sub(ce, sf);
            let se = g.mul(sn, e);
            let cf = g.mul(c, f);
            let a12 = g.add(se, cf);
            [[a00, a01, a02], [a01, a11, a12], [a02, a12, s[2][2]]]
        }
    };
    let pi = mat_mul(g, &p, &inner);
    let pt = transpose(&p);
    mat_mul(g, &pi, &pt)
}

/// M(q) for joint positions `q` (nodes, joint order): `m[i][j]`, symmetric
/// (the same node above and below the diagonal).
pub fn mass_matrix(g: &mut Graph, t: &SymTree, q: &[Id]) -> Vec<Vec<Id>> {
    let n = t.tree.dof();
    let mut mass: Vec<Id> = t.params.iter().map(|b| b.mass).collect();
    let mut h: Vec<V3> = t.params.iter().map(|b| b.first_moment).collect();
    let mut io: Vec<M3> = t
        .params
        .iter()
        .map(|b| inertia_about_origin(g, b.mass, b.com, &b.inertia))
        .collect();
    // composite inertias, leaves first
    for &i in t.tree.order.iter().rev() {
        let Some(p) = t.tree.bodies[i].parent else {
            continue;
        };
        let e = joint_rotation(g, t, i, q[i]);
        let r = joint_translation(g, t, i, q[i]);
        let eh = mat_vec(g, &e, h[i]);
        let mr = [
            g.mul(mass[i], r[0]),
            g.mul(mass[i], r[1]),
            g.mul(mass[i], r[2]),
        ];
        let hp = add3(g, eh, mr);
        h[p] = add3(g, h[p], hp);
        // E Io E^T - [r][Eh] - [Eh][r] - m [r]^2
        let rot = rotate_symmetric(g, t, i, q[i], &io[i]);
        let rx = skew(g, r);
        let ehx = skew(g, eh);
        let a = mat_mul(g, &rx, &ehx);
        let b = mat_mul(g, &ehx, &rx);
        let rr = mat_mul(g, &rx, &rx);
        let mut sum = io[p];
        for a_i in 0..3 {
            for a_j in a_i..3 {
                let mrr = g.mul(mass[i], rr[a_i][a_j]);
                let ab = g.add(a[a_i][a_j], b[a_i][a_j]);
                let cross_terms = g.add(ab, mrr);
                let d = g.sub(rot[a_i][a_j], cross_terms);
                let s = g.add(sum[a_i][a_j], d);
                sum[a_i][a_j] = s;
                sum[a_j][a_i] = s;
            }
        }
        io[p] = sum;
        mass[p] = g.add(mass[p], mass[i]);
    }
    let z = g.zero();
    let mut m = vec![vec![z; n]; n];
    let ez = {
        let o = g.one();
        [z, z, o]
    };
    for i in 0..n {
        // momentum (linear f, angular about origin nn) of a unit motion of joint i
        let (mut f, mut nn) = match t.tree.bodies[i].kind {
            JointKind::Revolute => (cross(g, ez, h[i]), [io[i][0][2], io[i][1][2], io[i][2][2]]),
            JointKind::Prismatic => ([z, z, mass[i]], cross(g, h[i], ez)),
        };
        m[i][i] = match t.tree.bodies[i].kind {
            JointKind::Revolute => nn[2],
            JointKind::Prismatic => f[2],
        };
        let mut j = i;
        while let Some(p) = t.tree.bodies[j].parent {
            let fp = rotate_to_parent(g, t, j, q[j], f);
            let np = rotate_to_parent(g, t, j, q[j], nn);
            let r = joint_translation(g, t, j, q[j]);
            let rf = cross(g, r, fp);
            f = fp;
            nn = add3(g, np, rf);
            j = p;
            let mji = match t.tree.bodies[j].kind {
                JointKind::Revolute => nn[2],
                JointKind::Prismatic => f[2],
            };
            m[j][i] = mji;
            m[i][j] = mji;
        }
    }
    m
}
