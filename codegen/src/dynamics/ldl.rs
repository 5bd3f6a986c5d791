//! LDL^T factorisation of the mass matrix on the graph and the solves that
//! reuse it. M^-1 is never formed: every M^-1 b of the exact-linearization
//! chain is one forward substitution, a diagonal scaling by precomputed
//! reciprocals and one back substitution. Structural zeros of M (joints on
//! different branches of a tree) fold away.

use crate::sym::{Graph, Id};

/// M = L D L^T with unit lower-triangular L.
#[derive(Debug, Clone)]
pub struct Ldl {
    /// `l[i][j]` for j < i (other entries unused).
    pub l: Vec<Vec<Id>>,
    /// The pivots d_j. M is positive definite exactly when every d_j > 0:
    /// generated code checks them before dividing.
    pub d: Vec<Id>,
    /// 1 / d_j.
    pub dinv: Vec<Id>,
}

impl Ldl {
    /// Factor the symmetric matrix `m` (only the lower triangle is read).
    pub fn factor(g: &mut Graph, m: &[Vec<Id>]) -> Ldl {
        let n = m.len();
        let z = g.zero();
        let mut l = vec![vec![z; n]; n];
        let mut ld = vec![vec![z; n]; n]; // l[i][j] d[j]
        let mut d = Vec::with_capacity(n);
        let mut dinv = Vec::with_capacity(n);
        for j in 0..n {
            // ld[j][k] = l[j][k] d[k] is the reduced entry before its division
            // by d[k], stored when l[j][k] was computed: no multiplication
            let mut terms = Vec::new();
            for k in 0..j {
                terms.push(g.mul(l[j][k], ld[j][k]));
            }
            let s = g.sum(terms);
            let dj = g.sub(m[j][j], s);
            d.push(dj);
            let one = g.one();
            let inv = g.div(one, dj);
            dinv.push(inv);
            for i in j + 1..n {
                let mut terms = Vec::new();
                for k in 0..j {
                    terms.push(g.mul(l[i][k], ld[j][k]));
                }
                let s = g.sum(terms);
                let r = g.sub(m[i][j], s);
                ld[i][j] = r;
                l[i][j] = g.mul(r, inv);
            }
        }
        Ldl { l, d, dinv }
    }

    /// x = M^-1 b.
    pub fn solve(&self, g: &mut Graph, b: &[Id]) -> Vec<Id> {
        let n = b.len();
        let mut y = b.to_vec();
        for i in 0..n {
            let mut terms = Vec::new();
            for (k, &yk) in y.iter().enumerate().take(i) {
                terms.push(g.mul(self.l[i][k], yk));
            }
            let s = g.sum(terms);
            y[i] = g.sub(y[i], s);
        }
        let mut x: Vec<Id> = (0..n).map(|i| g.mul(y[i], self.dinv[i])).collect();
        for i in (0..n).rev() {
            let mut terms = Vec::new();
            for (k, &xk) in x.iter().enumerate().skip(i + 1) {
                terms.push(g.mul(self.l[k][i], xk));
            }
            let s = g.sum(terms);
            x[i] = g.sub(x[i], s);
        }
        x
    }
}
