//! Sums reassociated by when their terms are ready: a copy of the live
//! part of a graph in which every tree of additions, subtractions and
//! negations whose inner nodes are used once, so that nothing else reads
//! them, is rebuilt by combining, at each step, the two terms whose values
//! exist first. The dynamics build their sums in the order the recursions
//! meet the terms, which often puts the term computed last (the newest
//! jet, a solve's result) at the bottom of a chain of five or six
//! additions; rebuilt, that term is added last and the chain runs while it
//! is still being computed.
//!
//! Only where it pays: a tree is rebuilt only if its root gets ready
//! sooner, and a graph only if its critical path is longer than its
//! operations take to issue at [`ISSUE_WIDTH`] a cycle (where the operation
//! count is the time, rebuilt sums only cost registers). Each rebuilt step
//! is placed where both its operands first exist in the original order
//! (not at the tree's root), so values are consumed about where they were
//! before: deferring the steps to the root kept many terms live at once
//! and made kinova's control (6) slower, 1.08-1.17 -> 1.36-1.60 us
//! (Rust, native, 5 runs each).
//!
//! This is a scheduling transformation of the emitted code, not algebra:
//! the same terms with the same signs, at most the same number of
//! operations (folding on insertion may merge like terms the rebuilt sums
//! bring together), only the order in which a sum is rounded changes
//! (results move by rounding). Measured: docs/firmware.md.
//!
//! The ready times are a latency model, not a measurement of any CPU:
//! +, -, * 3 cycles, negation 1, / 13, sqrt 15, sin, cos, tanh 40.

use super::graph::{Graph, Id, Node};

/// Estimated cycles from its operands until `node`'s value exists.
fn latency(node: Node) -> u32 {
    match node {
        Node::Const(_) | Node::Var(_) => 0,
        Node::Add(..) | Node::Sub(..) | Node::Mul(..) => 3,
        Node::Neg(_) => 1,
        Node::Div(..) => 13,
        Node::Sqrt(_) => 15,
        Node::Sin(_) | Node::Cos(_) | Node::Tanh(_) => 40,
    }
}

fn is_sum(node: Node) -> bool {
    matches!(node, Node::Add(..) | Node::Sub(..) | Node::Neg(_))
}

fn is_product(node: Node) -> bool {
    matches!(node, Node::Mul(..))
}

/// How a step combines its two slots.
#[derive(Debug, Clone, Copy)]
enum Combine {
    /// a + b.
    Add,
    /// a - b.
    Sub,
    /// b - a.
    SubFrom,
}

/// One operation of a rebuilt tree: slots `a` and `b` (terms first, then
/// earlier steps) combined into a new slot.
#[derive(Debug, Clone, Copy)]
struct Step {
    a: usize,
    b: usize,
    combine: Combine,
}

/// The rebuilt form of one tree: its terms (old ids), its steps, and
/// whether the last slot enters negated.
#[derive(Debug)]
struct Plan {
    root: usize,
    terms: Vec<Id>,
    steps: Vec<Step>,
    negative: bool,
    /// The new id of every slot once it exists.
    slots: Vec<Option<Id>>,
    /// Steps emitted so far (they are emitted in order).
    done: usize,
    /// The estimated ready time of the rebuilt root.
    ready: u32,
}

/// The reassociation of one graph: the trees found, then the copy.
struct Reassociation<'g> {
    old: &'g Graph,
    /// Whether an old node is an inner node of a larger tree.
    absorbed: Vec<bool>,
    /// Old ready times (the latency model).
    ready: Vec<u32>,
}

impl Reassociation<'_> {
    /// The operands of the tree rooted at `id` with their signs.
    fn flatten(&self, id: Id, negative: bool, out: &mut Vec<(Id, bool)>) {
        let node = self.old.node(id);
        let mut leaf = |c: Id, negative: bool| {
            if self.absorbed[c.index()] {
                self.flatten(c, negative, out);
            } else {
                out.push((c, negative));
            }
        };
        match node {
            Node::Add(a, b) => {
                leaf(a, negative);
                leaf(b, negative);
            }
            Node::Sub(a, b) => {
                leaf(a, negative);
                leaf(b, !negative);
            }
            Node::Neg(a) => leaf(a, !negative),
            _ => unreachable!("flatten a sum only"),
        }
    }

    /// The plan of the tree rooted at old node `root`: the two
    /// earliest-ready slots first (ties in the tree's order); a product
    /// slot goes second, where a multiply-add fuses it.
    fn plan(&self, root: usize) -> Plan {
        let mut operands = Vec::new();
        self.flatten(Id(root as u32), false, &mut operands);
        // (slot, ready, negative, is a product)
        let mut open: Vec<(usize, u32, bool, bool)> = operands
            .iter()
            .enumerate()
            .map(|(k, &(id, neg))| {
                let p = is_product(self.old.node(id));
                (k, self.ready[id.index()], neg, p)
            })
            .collect();
        let mut steps = Vec::new();
        let mut next = operands.len();
        while open.len() > 1 {
            let first = take_earliest(&mut open);
            let second = take_earliest(&mut open);
            let (x, y) = if first.3 && !second.3 {
                (second, first)
            } else {
                (first, second)
            };
            let (combine, negative) = match (x.2, y.2) {
                (false, false) => (Combine::Add, false),
                (false, true) => (Combine::Sub, false),
                (true, false) => (Combine::SubFrom, false),
                (true, true) => (Combine::Add, true),
            };
            steps.push(Step {
                a: x.0,
                b: y.0,
                combine,
            });
            open.push((next, x.1.max(y.1) + 3, negative, false));
            next += 1;
        }
        Plan {
            root,
            terms: operands.iter().map(|&(id, _)| id).collect(),
            negative: open[0].2,
            slots: vec![None; next],
            steps,
            done: 0,
            ready: open[0].1,
        }
    }

    /// The inner nodes of the tree rooted at `id` (not `id` itself).
    fn inner(&self, id: Id, out: &mut Vec<usize>) {
        for c in self.old.node(id).children() {
            if self.absorbed[c.index()] {
                out.push(c.index());
                self.inner(c, out);
            }
        }
    }
}

/// Operations a wide core issues per cycle, for telling code whose time
/// is its critical path from code whose time is its operation count.
const ISSUE_WIDTH: usize = 4;

/// Remove and return the entry with the smallest ready time (the first of
/// equal ones).
fn take_earliest(open: &mut Vec<(usize, u32, bool, bool)>) -> (usize, u32, bool, bool) {
    let mut best = 0;
    for (k, t) in open.iter().enumerate() {
        if t.1 < open[best].1 {
            best = k;
        }
    }
    open.remove(best)
}

/// The copy being built.
struct Copy {
    new: Graph,
    /// Old id -> new id.
    map: Vec<Option<Id>>,
    plans: Vec<Plan>,
    /// Old id -> (plan, slot) entries that wait for it.
    waiting: Vec<Vec<(usize, usize)>>,
}

impl Copy {
    /// Old node `old` now has new id `id`: fill the slots that wait for it
    /// and emit every step whose operands now exist (which may complete a
    /// tree, whose root others wait for in turn).
    fn mapped(&mut self, old: usize, id: Id) {
        let mut work = vec![(old, id)];
        while let Some((old, id)) = work.pop() {
            self.map[old] = Some(id);
            for (p, slot) in std::mem::take(&mut self.waiting[old]) {
                self.plans[p].slots[slot] = Some(id);
                if let Some(done) = self.advance(p) {
                    work.push(done);
                }
            }
        }
    }

    /// Emit the plan's next steps while their operands exist; the root and
    /// its new id when the plan is complete.
    fn advance(&mut self, p: usize) -> Option<(usize, Id)> {
        let plan = &mut self.plans[p];
        while let Some(step) = plan.steps.get(plan.done).copied() {
            let (Some(a), Some(b)) = (plan.slots[step.a], plan.slots[step.b]) else {
                return None;
            };
            let node = match step.combine {
                Combine::Add => Node::Add(a, b),
                Combine::Sub => Node::Sub(a, b),
                Combine::SubFrom => Node::Sub(b, a),
            };
            let id = self.new.insert(node);
            plan.slots[plan.terms.len() + plan.done] = Some(id);
            plan.done += 1;
        }
        let last = (*plan.slots.last()?)?;
        let (root, negative) = (plan.root, plan.negative);
        let id = if negative {
            self.new.insert(Node::Neg(last))
        } else {
            last
        };
        Some((root, id))
    }
}

impl Graph {
    /// The live part of the graph for `outputs` (and the `kept` nodes,
    /// which stay readable, as the outputs do), with its sums reassociated
    /// by ready time (module docs), or `None` when that changes nothing:
    /// no sum is rebuilt where it would not be ready sooner, and none in
    /// code whose critical path (the latency model) is shorter than its
    /// operations take to issue at [`ISSUE_WIDTH`] a cycle (there the
    /// operation count is the time, and measured, rebuilt sums only cost
    /// registers: panda's control (6) 8 % slower in C). Returns the new
    /// graph and, for every old node, its new id (`None` for nodes that are
    /// not live or now part of a larger sum). Variables keep their indices
    /// and names, labels their order.
    pub fn reassociated(&self, outputs: &[Id], kept: &[Id]) -> Option<(Graph, Vec<Option<Id>>)> {
        let roots: Vec<Id> = outputs.iter().chain(kept).copied().collect();
        let live = self.cone(&roots);
        let nodes = self.nodes();
        let is_live = |i: usize| live.get(i).copied().unwrap_or(false);
        let mut uses = vec![0usize; nodes.len()];
        let mut ops = 0;
        for i in (0..nodes.len()).filter(|&i| is_live(i)) {
            ops += usize::from(nodes[i].is_op());
            for c in nodes[i].children() {
                uses[c.index()] += 1;
            }
        }
        for r in &roots {
            uses[r.index()] += 2;
        }
        let mut absorbed = vec![false; nodes.len()];
        let mut ready = vec![0u32; nodes.len()];
        for i in (0..nodes.len()).filter(|&i| is_live(i)) {
            let mut after = 0;
            for c in nodes[i].children() {
                after = after.max(ready[c.index()]);
                if is_sum(nodes[i]) && is_sum(nodes[c.index()]) && uses[c.index()] == 1 {
                    absorbed[c.index()] = true;
                }
            }
            ready[i] = after + latency(nodes[i]);
        }
        let critical = roots.iter().map(|r| ready[r.index()]).max().unwrap_or(0);
        if (critical as usize) * ISSUE_WIDTH < ops {
            return None;
        }
        let mut r = Reassociation {
            old: self,
            absorbed,
            ready,
        };
        // the trees: live, not inner, with at least one inner child, rebuilt
        // where that makes their root ready sooner
        let mut plans = Vec::new();
        let mut rejected = Vec::new();
        for i in (0..nodes.len()).filter(|&i| is_live(i) && !r.absorbed[i]) {
            if nodes[i].children().any(|c| r.absorbed[c.index()]) {
                let plan = r.plan(i);
                if plan.ready < r.ready[i] {
                    plans.push(plan);
                } else {
                    r.inner(Id(i as u32), &mut rejected);
                }
            }
        }
        if plans.is_empty() {
            return None;
        }
        for k in rejected {
            r.absorbed[k] = false;
        }
        let mut copy = Copy {
            new: Graph::new(),
            map: vec![None; nodes.len()],
            plans: Vec::new(),
            waiting: vec![Vec::new(); nodes.len()],
        };
        let mut planned = vec![false; nodes.len()];
        for plan in plans {
            for (slot, t) in plan.terms.iter().enumerate() {
                copy.waiting[t.index()].push((copy.plans.len(), slot));
            }
            planned[plan.root] = true;
            copy.plans.push(plan);
        }
        let mut labels = self.labels().iter().peekable();
        for (i, &node) in nodes.iter().enumerate() {
            while let Some((start, text)) = labels.peek() {
                if (*start as usize) > i {
                    break;
                }
                copy.new.label(text);
                labels.next();
            }
            if let Node::Var(v) = node {
                let id = copy.new.var(self.var_name(v));
                copy.mapped(i, id);
                continue;
            }
            if !is_live(i) || r.absorbed[i] || planned[i] {
                continue;
            }
            let m = |c: Id| copy.map[c.index()].expect("operands are copied first");
            let copied = match node {
                Node::Const(_) | Node::Var(_) => node,
                Node::Add(a, b) => Node::Add(m(a), m(b)),
                Node::Sub(a, b) => Node::Sub(m(a), m(b)),
                Node::Mul(a, b) => Node::Mul(m(a), m(b)),
                Node::Div(a, b) => Node::Div(m(a), m(b)),
                Node::Neg(a) => Node::Neg(m(a)),
                Node::Sin(a) => Node::Sin(m(a)),
                Node::Cos(a) => Node::Cos(m(a)),
                Node::Tanh(a) => Node::Tanh(m(a)),
                Node::Sqrt(a) => Node::Sqrt(m(a)),
            };
            let id = copy.new.insert(copied);
            copy.mapped(i, id);
        }
        for (_, text) in labels {
            copy.new.label(text);
        }
        Some((copy.new, copy.map))
    }
}

#[cfg(test)]
mod tests {
    use super::super::{Graph, Id, Node};

    /// Relative + absolute agreement: reassociation changes rounding only.
    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * a.abs().max(b.abs()) + 1e-14
    }

    /// ((((late + a) - b) + c) - d) with `late` = sin(sin(x)) ready last:
    /// rebuilt, `late` is the root's own operand and everything else is
    /// summed while it is computed; the value is the same.
    #[test]
    fn a_late_term_is_added_last() {
        let mut g = Graph::new();
        let [a, b, c, d, x] = ["a", "b", "c", "d", "x"].map(|n| g.var(n));
        let s = g.sin(x);
        let late = g.sin(s);
        let mut acc = g.add(late, a);
        acc = g.sub(acc, b);
        acc = g.add(acc, c);
        acc = g.sub(acc, d);
        let (new, map) = g.reassociated(&[acc], &[]).expect("latency-bound: rebuilt");
        let root = map[acc.index()].unwrap();
        let late_new = map[late.index()].unwrap();
        assert!(
            new.node(root).children().any(|k| k == late_new),
            "{}",
            new.to_sexpr(root)
        );
        for k in 0..20 {
            let vars: Vec<f64> = (0..5)
                .map(|i| ((k * 5 + i) as f64 * 0.731).sin() * 3.0)
                .collect();
            let (old_v, new_v) = (g.eval(&[acc], &vars)[0], new.eval(&[root], &vars)[0]);
            assert!(close(old_v, new_v), "{old_v} vs {new_v}");
        }
        assert!(new.count_ops(&[root]).total() <= g.count_ops(&[acc]).total());
    }

    /// A wide sum whose time is its operation count (the critical path of
    /// a balanced tree is short) is not touched; nor is a sum no rebuild
    /// would make ready sooner.
    #[test]
    fn throughput_bound_and_balanced_sums_are_left_alone() {
        let mut g = Graph::new();
        let xs: Vec<Id> = (0..64).map(|i| g.var(&format!("x{i}"))).collect();
        let products: Vec<Id> = xs.chunks(2).map(|p| g.mul(p[0], p[1])).collect();
        let wide = g.sum(products);
        assert!(g.reassociated(&[wide], &[]).is_none());
        let mut h = Graph::new();
        let ys: Vec<Id> = (0..4).map(|i| h.var(&format!("y{i}"))).collect();
        let balanced = h.sum(ys);
        assert!(h.reassociated(&[balanced], &[]).is_none());
    }

    /// Variables keep their indices and names, labels their order and
    /// count, kept nodes stay readable; random sums of late and early terms
    /// keep their values.
    #[test]
    fn variables_labels_and_values_survive() {
        let mut g = Graph::new();
        let vars: Vec<Id> = (0..6).map(|i| g.var(&format!("v{i}"))).collect();
        g.label("first");
        let mut late = vars[5];
        for _ in 0..4 {
            late = g.cos(late);
        }
        let kept = g.mul(late, vars[4]);
        g.label("second");
        let mut outputs = Vec::new();
        let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
        for _ in 0..8 {
            let mut acc = kept;
            for &v in &vars[..4] {
                s = s.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
                acc = if s >> 63 == 0 {
                    g.add(acc, v)
                } else {
                    g.sub(v, acc)
                };
            }
            let neg = g.neg(acc);
            outputs.push(g.add(neg, vars[0]));
        }
        g.label("unused");
        let (new, map) = g.reassociated(&outputs, &[kept]).expect("rebuilt");
        assert_eq!(new.var_count(), g.var_count());
        for v in 0..g.var_count() as u32 {
            assert_eq!(new.var_name(v), g.var_name(v));
            assert_eq!(new.node(map[g.var_id(v).index()].unwrap()), Node::Var(v));
        }
        let texts = |h: &Graph| {
            h.labels()
                .iter()
                .map(|(_, t)| t.clone())
                .collect::<Vec<_>>()
        };
        assert_eq!(texts(&new), texts(&g));
        assert!(map[kept.index()].is_some());
        let new_outputs: Vec<Id> = outputs.iter().map(|o| map[o.index()].unwrap()).collect();
        let values = [0.3, -1.2, 2.5, 0.7, -0.4, 1.1];
        for (a, b) in g
            .eval(&outputs, &values)
            .iter()
            .zip(new.eval(&new_outputs, &values))
        {
            assert!(close(*a, b), "{a} vs {b}");
        }
    }
}
