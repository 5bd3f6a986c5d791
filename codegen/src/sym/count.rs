//! Operation counts of the live part of a graph, counted as CasADi counts
//! (DESIGN.md §8): +, -, *, /, negation, sqrt, sin, cos, tanh one each;
//! inputs, outputs and constants zero. sin and cos of the same argument are
//! two operations here even though the emitted code computes them with one
//! `sin_cos` call, so counts compare with CasADi's.

use super::graph::{Graph, Id, Node};

/// Operation counts by kind.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct OpCount {
    /// Additions.
    pub add: usize,
    /// Subtractions.
    pub sub: usize,
    /// Multiplications.
    pub mul: usize,
    /// Divisions.
    pub div: usize,
    /// Negations.
    pub neg: usize,
    /// sin, cos and tanh.
    pub trig: usize,
    /// Square roots.
    pub sqrt: usize,
}

impl OpCount {
    /// All operations.
    pub fn total(&self) -> usize {
        self.add + self.sub + self.mul + self.div + self.neg + self.trig + self.sqrt
    }
}

impl Graph {
    /// Operations in the cone of `outputs`.
    pub fn count_ops(&self, outputs: &[Id]) -> OpCount {
        let live = self.cone(outputs);
        let mut c = OpCount::default();
        for (i, &is_live) in live.iter().enumerate() {
            if !is_live {
                continue;
            }
            match self.nodes()[i] {
                Node::Const(_) | Node::Var(_) => {}
                Node::Add(..) => c.add += 1,
                Node::Sub(..) => c.sub += 1,
                Node::Mul(..) => c.mul += 1,
                Node::Div(..) => c.div += 1,
                Node::Neg(_) => c.neg += 1,
                Node::Sin(_) | Node::Cos(_) | Node::Tanh(_) => c.trig += 1,
                Node::Sqrt(_) => c.sqrt += 1,
            }
        }
        c
    }
}
