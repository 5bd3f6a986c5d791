//! Derivatives on the graph: forward mode, one sweep, sharing kept.
//!
//! [`Graph::derivative`] propagates tangents from seeded variables through
//! the cone of the requested outputs. Every node gets at most one tangent
//! node, built from the tangents of its children and the node itself (e.g.
//! d(a/b) reuses the node a/b, d(tanh a) reuses tanh a), so the derivative
//! graph is at most a constant factor larger than the original: repeated
//! time derivatives grow linearly per order, not exponentially.
//!
//! Partial derivatives are the special case of one seed equal to 1; time
//! derivatives along a motion seed every variable with the node of its own
//! time derivative (q with q', q' with q'', ...).

use super::graph::{Graph, Id, Node};

impl Graph {
    /// Ids of all nodes `outputs` depend on (including themselves), as a mask
    /// indexed by node index.
    pub fn cone(&self, outputs: &[Id]) -> Vec<bool> {
        let top = outputs.iter().map(|o| o.index() + 1).max().unwrap_or(0);
        let mut live = vec![false; top];
        for o in outputs {
            live[o.index()] = true;
        }
        for i in (0..top).rev() {
            if live[i] {
                for c in self.nodes()[i].children() {
                    live[c.index()] = true;
                }
            }
        }
        live
    }

    /// Directional derivative of `outputs`: each `(var, tangent)` seed says
    /// that variable node `var` changes with `tangent`; unseeded variables are
    /// held constant. Returns the tangent of each output (0 where none).
    pub fn derivative(&mut self, outputs: &[Id], seeds: &[(Id, Id)]) -> Vec<Id> {
        let live = self.cone(outputs);
        let top = live.len();
        let mut tangent: Vec<Option<Id>> = vec![None; top];
        for &(var, t) in seeds {
            debug_assert!(
                matches!(self.node(var), Node::Var(_)),
                "seed must be a variable"
            );
            if var.index() < top && !self.is_const(t, 0.0) {
                tangent[var.index()] = Some(t);
            }
        }
        for i in 0..top {
            if !live[i] {
                continue;
            }
            let id = Id(i as u32);
            let node = self.node(id);
            let d = |x: Id| tangent[x.index()];
            let t = match node {
                Node::Const(_) | Node::Var(_) => tangent[i],
                Node::Add(a, b) => match (d(a), d(b)) {
                    (None, None) => None,
                    (Some(x), None) | (None, Some(x)) => Some(x),
                    (Some(x), Some(y)) => Some(self.add(x, y)),
                },
                Node::Sub(a, b) => match (d(a), d(b)) {
                    (None, None) => None,
                    (Some(x), None) => Some(x),
                    (None, Some(y)) => Some(self.neg(y)),
                    (Some(x), Some(y)) => Some(self.sub(x, y)),
                },
                Node::Mul(a, b) => match (d(a), d(b)) {
                    (None, None) => None,
                    (Some(x), None) => Some(self.mul(x, b)),
                    (None, Some(y)) => Some(self.mul(a, y)),
                    (Some(x), Some(y)) => {
                        let l = self.mul(x, b);
                        let r = self.mul(a, y);
                        Some(self.add(l, r))
                    }
                },
                Node::Div(a, b) => match (d(a), d(b)) {
                    (None, None) => None,
                    (Some(x), None) => Some(self.div(x, b)),
                    (da, Some(y)) => {
                        // d(a/b) = (da - (a/b) db) / b
                        let qy = self.mul(id, y);
                        let num = match da {
                            Some(x) => self.sub(x, qy),
                            None => self.neg(qy),
                        };
                        Some(self.div(num, b))
                    }
                },
                Node::Neg(a) => d(a).map(|x| self.neg(x)),
                Node::Sin(a) => d(a).map(|x| {
                    let c = self.cos(a);
                    self.mul(c, x)
                }),
                Node::Cos(a) => d(a).map(|x| {
                    let s = self.sin(a);
                    let p = self.mul(s, x);
                    self.neg(p)
                }),
                Node::Tanh(a) => d(a).map(|x| {
                    // (1 - tanh^2 a) da
                    let one = self.one();
                    let sq = self.mul(id, id);
                    let f = self.sub(one, sq);
                    self.mul(f, x)
                }),
                Node::Sqrt(a) => d(a).map(|x| {
                    // da / (2 sqrt a)
                    let h = self.scale(0.5, x);
                    self.div(h, id)
                }),
            };
            tangent[i] = t;
        }
        outputs
            .iter()
            .map(|o| match tangent[o.index()] {
                Some(t) => t,
                None => self.zero(),
            })
            .collect()
    }

    /// Partial derivatives of `outputs` with respect to variable node `var`.
    pub fn partial(&mut self, outputs: &[Id], var: Id) -> Vec<Id> {
        let one = self.one();
        self.derivative(outputs, &[(var, one)])
    }

    /// Jacobian of `outputs` with respect to `vars`: `result[i][j]` is
    /// d outputs[i] / d vars[j].
    pub fn jacobian(&mut self, outputs: &[Id], vars: &[Id]) -> Vec<Vec<Id>> {
        let columns: Vec<Vec<Id>> = vars.iter().map(|&v| self.partial(outputs, v)).collect();
        (0..outputs.len())
            .map(|i| columns.iter().map(|col| col[i]).collect())
            .collect()
    }

    /// Replace variables by expressions: returns `outputs` with every
    /// `(var, replacement)` substituted (folding applies again).
    pub fn substitute(&mut self, outputs: &[Id], map: &[(Id, Id)]) -> Vec<Id> {
        let live = self.cone(outputs);
        let top = live.len();
        let mut image: Vec<Id> = (0..top as u32).map(Id).collect();
        for &(var, rep) in map {
            if var.index() < top {
                image[var.index()] = rep;
            }
        }
        for i in 0..top {
            if !live[i] {
                continue;
            }
            let node = self.node(Id(i as u32));
            let m = |x: Id| image[x.index()];
            let new = match node {
                Node::Const(_) | Node::Var(_) => image[i],
                Node::Add(a, b) => self.add(m(a), m(b)),
                Node::Sub(a, b) => self.sub(m(a), m(b)),
                Node::Mul(a, b) => self.mul(m(a), m(b)),
                Node::Div(a, b) => self.div(m(a), m(b)),
                Node::Neg(a) => self.neg(m(a)),
                Node::Sin(a) => self.sin(m(a)),
                Node::Cos(a) => self.cos(m(a)),
                Node::Tanh(a) => self.tanh(m(a)),
                Node::Sqrt(a) => self.sqrt(m(a)),
            };
            image[i] = new;
        }
        outputs.iter().map(|o| image[o.index()]).collect()
    }
}
