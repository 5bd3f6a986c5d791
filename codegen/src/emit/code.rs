//! Graph outputs to straight-line code: [`program`] lays out one
//! instruction per live operation in dependency order, on the graph with
//! its sums reassociated by ready time where the code is latency-bound
//! ([`Graph::reassociated`]; the Rust and C renderings share it) (temporaries
//! numbered in emission order, sin and cos of the same argument as one
//! sincos, single-use products fused into their sums, phase labels of the
//! graph, guards on the LDL^T pivots as soon as their values exist), a
//! [`Program`] no language has touched yet; [`straight_line`] writes it as
//! Rust (constants as shortest round-trip literals), `emit::c` as C99.

use proc_macro2::{Ident, Literal, TokenStream};

use rustc_hash::FxHashMap;

use super::names::ident;
use quote::quote;

use crate::error::{Error, Result};
use crate::sym::{Graph, Id, Node};

/// The macro name that marks a comment line in emitted code: the statement
/// `jointgen_comment!(K);` stands for label K of the graph and becomes a `//`
/// comment after pretty-printing (prettyplease drops comments, so they
/// travel as statements).
pub const COMMENT_MARKER: &str = "jointgen_comment";

/// A positivity check on a node: emitted as
/// `if pivot <= tolerance * scale { return Err(..) }` right after both exist.
#[derive(Debug, Clone)]
pub struct Guard {
    /// The value that must be large enough (an LDL^T pivot d_j).
    pub pivot: Id,
    /// Its scale (M_jj).
    pub scale: Id,
    /// The joint whose pivot it is (the error names it).
    pub joint: usize,
}

/// What an instruction reads: a temporary, a constant, or a variable of
/// the graph (bound to a name by each backend).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Operand {
    /// Temporary `tK`.
    Temp(usize),
    /// A finite constant.
    Const(f64),
    /// Graph variable (by variable index).
    Var(u32),
}

/// The value of one `let`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    /// a + b.
    Add(Operand, Operand),
    /// a - b.
    Sub(Operand, Operand),
    /// a b.
    Mul(Operand, Operand),
    /// a / b.
    Div(Operand, Operand),
    /// -a.
    Neg(Operand),
    /// A function of one argument.
    Call(Fun, Operand),
    /// x y + c (one FMA where the target has it).
    MulAdd(Operand, Operand, Operand),
    /// c - x y.
    NegMulAdd(Operand, Operand, Operand),
    /// x y - c.
    MulSub(Operand, Operand, Operand),
}

/// The elementary functions of the graph.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fun {
    /// sin.
    Sin,
    /// cos.
    Cos,
    /// tanh.
    Tanh,
    /// sqrt.
    Sqrt,
}

impl Value {
    /// The operands it reads.
    pub fn operands(&self) -> Vec<Operand> {
        match *self {
            Value::Add(a, b) | Value::Sub(a, b) | Value::Mul(a, b) | Value::Div(a, b) => {
                vec![a, b]
            }
            Value::Neg(a) | Value::Call(_, a) => vec![a],
            Value::MulAdd(x, y, c) | Value::NegMulAdd(x, y, c) | Value::MulSub(x, y, c) => {
                vec![x, y, c]
            }
        }
    }
}

/// One instruction of straight-line code, independent of the language it
/// is written in (the Rust module and the C backend render the same list).
#[derive(Debug, Clone, PartialEq)]
pub enum Instr {
    /// `tK = value`.
    Let {
        /// The temporary defined.
        temp: usize,
        /// Its value.
        value: Value,
    },
    /// `(tS, tC) = sincos(arg)`.
    SinCos {
        /// The temporary holding the sine.
        sin: usize,
        /// The temporary holding the cosine.
        cos: usize,
        /// The argument.
        arg: Operand,
    },
    /// Return the singular-mass-matrix error of `joint` when
    /// `pivot <= PIVOT_TOLERANCE * scale`.
    Guard {
        /// The LDL^T pivot.
        pivot: Operand,
        /// Its scale (M_jj).
        scale: Operand,
        /// The joint named by the error.
        joint: usize,
    },
    /// Phase comment: label K of the module's table (a good place to
    /// start a block).
    Phase(usize),
}

impl Instr {
    /// The temporaries it defines.
    pub fn defines(&self) -> Vec<usize> {
        match *self {
            Instr::Let { temp, .. } => vec![temp],
            Instr::SinCos { sin, cos, .. } => vec![sin, cos],
            Instr::Guard { .. } | Instr::Phase(_) => Vec::new(),
        }
    }

    /// The operands it reads.
    pub fn operands(&self) -> Vec<Operand> {
        match self {
            Instr::Let { value, .. } => value.operands(),
            Instr::SinCos { arg, .. } => vec![*arg],
            Instr::Guard { pivot, scale, .. } => vec![*pivot, *scale],
            Instr::Phase(_) => Vec::new(),
        }
    }
}

/// The straight-line code of one function, before it is written in a
/// language.
#[derive(Debug, Clone)]
pub struct Program {
    /// The instructions in emission order.
    pub instrs: Vec<Instr>,
    /// One operand per requested output.
    pub outputs: Vec<Operand>,
    /// Operations emitted (CasADi's count: sincos counts 2).
    pub ops: usize,
    /// Temporaries defined (`t0 .. t{temps-1}`).
    pub temps: usize,
}

/// The emitted Rust body of one function.
#[derive(Debug, Clone)]
pub struct Body {
    /// The `let` statements and guards.
    pub statements: TokenStream,
    /// One expression (an identifier or a literal) per requested output.
    pub outputs: Vec<TokenStream>,
    /// Operations emitted (CasADi's count: sincos counts 2).
    pub ops: usize,
}

/// A finite `f64` as a Rust literal in shortest round-trip form; a
/// non-finite constant is a generator error, never emitted.
pub fn float_literal(x: f64) -> Result<TokenStream> {
    if !x.is_finite() {
        return Err(Error::Internal(format!("non-finite constant {x}")));
    }
    let text = format!("{:?}", x.abs());
    let lit: Literal = text
        .parse()
        .map_err(|_| Error::Internal(format!("cannot write {x} as a literal")))?;
    Ok(if x.is_sign_negative() && x != 0.0 {
        quote!(-#lit)
    } else {
        quote!(#lit)
    })
}

/// A finite, non-negative value rounded to f32, as a literal in shortest
/// round-trip form (the f32 module's constants); a value that is not
/// finite in f32 is an error.
pub fn f32_literal(x: f64) -> Result<Literal> {
    #[allow(clippy::cast_possible_truncation)]
    let y = x as f32;
    if !y.is_finite() {
        return Err(Error::Internal(format!(
            "constant {x} is not finite in single precision"
        )));
    }
    format!("{y:?}")
        .parse()
        .map_err(|_| Error::Internal(format!("cannot write {y} as a literal")))
}

fn temp(k: usize) -> Ident {
    ident(&format!("t{k}"))
}

/// Emit the cone of `outputs` as Rust. `bindings[v]` is the expression
/// reading variable v (by variable index), `None` for a variable that must
/// not occur. Label k of the graph is written as comment marker
/// `label_base + k` (an index into the module's table of labels). Fused
/// products are `A::mul_add(..)` where `arith` names the body's
/// `A: jointgen_runtime::isa::Arith` parameter, the imported `mul_add(..)`
/// otherwise.
pub fn straight_line(
    graph: &Graph,
    bindings: &[Option<TokenStream>],
    outputs: &[Id],
    guards: &[Guard],
    label_base: usize,
    arith: Option<&Ident>,
) -> Result<Body> {
    let program = program(graph, outputs, guards, label_base)?;
    rust_body(graph, &program, bindings, arith)
}

/// The straight-line program of the cone of `outputs`: one instruction
/// per live operation in dependency order (of the graph with its sums
/// reassociated where that is worth it), temporaries numbered in
/// emission order, sin and cos of the same argument as one sincos, single
/// use products fused into their sums, guards placed as soon as their
/// operands exist, label k of the graph as phase `label_base + k`.
pub fn program(
    graph: &Graph,
    outputs: &[Id],
    guards: &[Guard],
    label_base: usize,
) -> Result<Program> {
    if let Some(x) = graph.non_finite_constant() {
        return Err(Error::Internal(format!(
            "the graph holds a non-finite constant ({x}): nothing is emitted"
        )));
    }
    let rebuilt = reassociated(graph, outputs, guards)?;
    let (graph, outputs, guards) = match &rebuilt {
        Some((g, o, gu)) => (g, &o[..], &gu[..]),
        None => (graph, outputs, guards),
    };
    let live = graph.cone(outputs);
    let nodes = graph.nodes();
    let (sin_of, cos_of) = sincos_pairs(nodes, &live);
    let fusion = plan_fusion(nodes, &live, outputs, guards);
    let mut e = Emission {
        operand: vec![None; live.len()],
        instrs: Vec::new(),
        next_temp: 0,
        ops: 0,
    };
    let mut labels = graph
        .labels()
        .iter()
        .map(|(start, _)| start)
        .enumerate()
        .peekable();
    let mut pending_guards: Vec<&Guard> = guards.iter().collect();
    for i in 0..live.len() {
        if !live[i] {
            continue;
        }
        let node = nodes[i];
        match node {
            Node::Const(c) => {
                let x = c.get();
                if !x.is_finite() {
                    return Err(Error::Internal(format!("non-finite constant {x}")));
                }
                e.operand[i] = Some(Operand::Const(x));
                continue;
            }
            Node::Var(v) => {
                e.operand[i] = Some(Operand::Var(v));
                continue;
            }
            _ => {}
        }
        if e.operand[i].is_some() || fusion.fused[i] {
            continue;
        }
        // phase comments
        let mut comment = None;
        while let Some((_, start)) = labels.peek() {
            if (**start as usize) <= i {
                comment = labels.next().map(|(k, _)| k);
            } else {
                break;
            }
        }
        if let Some(k) = comment {
            e.instrs.push(Instr::Phase(label_base + k));
        }
        match node {
            Node::Sin(a) | Node::Cos(a) if sin_of.contains_key(&a) && cos_of.contains_key(&a) => {
                e.sincos(a, sin_of[&a], cos_of[&a])?;
            }
            _ => {
                let value = op_value(nodes, node, fusion.of[i], &e)?;
                if fusion.of[i].is_some() {
                    e.ops += 1; // the product emitted inside the fusion
                }
                e.define(i, value);
            }
        }
        // guards whose operands now exist
        pending_guards.retain(|g| !e.guard_ready(graph, g));
    }
    let outputs = outputs
        .iter()
        .map(|o| e.operand[o.index()].ok_or_else(|| Error::Internal("output not emitted".into())))
        .collect::<Result<Vec<_>>>()?;
    Ok(Program {
        instrs: e.instrs,
        outputs,
        ops: e.ops,
        temps: e.next_temp,
    })
}

/// `graph` with its sums reassociated by ready time
/// ([`Graph::reassociated`]), and `outputs` and `guards` on the new graph;
/// `None` where that changes nothing.
#[allow(clippy::type_complexity)]
fn reassociated(
    graph: &Graph,
    outputs: &[Id],
    guards: &[Guard],
) -> Result<Option<(Graph, Vec<Id>, Vec<Guard>)>> {
    let kept: Vec<Id> = guards.iter().flat_map(|g| [g.pivot, g.scale]).collect();
    let Some((new, map)) = graph.reassociated(outputs, &kept) else {
        return Ok(None);
    };
    let image = |id: Id| {
        map[id.index()].ok_or_else(|| Error::Internal("a kept node was not copied".into()))
    };
    let outputs = outputs.iter().map(|&o| image(o)).collect::<Result<_>>()?;
    let guards = guards
        .iter()
        .map(|g| {
            Ok(Guard {
                pivot: image(g.pivot)?,
                scale: image(g.scale)?,
                joint: g.joint,
            })
        })
        .collect::<Result<_>>()?;
    Ok(Some((new, outputs, guards)))
}

/// The Rust rendering of `program`: one `let` per instruction, long bodies
/// grouped into blocks (see [`blocks`]); `arith` as in [`straight_line`].
pub fn rust_body(
    graph: &Graph,
    program: &Program,
    bindings: &[Option<TokenStream>],
    arith: Option<&Ident>,
) -> Result<Body> {
    let operand = |o: Operand| -> Result<TokenStream> {
        Ok(match o {
            Operand::Temp(k) => {
                let t = temp(k);
                quote!(#t)
            }
            Operand::Const(x) => float_literal(x)?,
            Operand::Var(v) => bindings.get(v as usize).cloned().flatten().ok_or_else(|| {
                Error::Internal(format!("unbound variable {}", graph.var_name(v)))
            })?,
        })
    };
    let mut statements = Vec::with_capacity(program.instrs.len());
    for instr in &program.instrs {
        let tokens = match *instr {
            Instr::Phase(k) => {
                let m = ident(COMMENT_MARKER);
                let lit = Literal::usize_unsuffixed(k);
                quote!(#m!(#lit);)
            }
            Instr::SinCos { sin, cos, arg } => {
                let (ts, tc, x) = (temp(sin), temp(cos), operand(arg)?);
                quote!(let (#ts, #tc) = libm::sincos(#x);)
            }
            Instr::Let { temp: k, value } => {
                let t = temp(k);
                let v = rust_value(value, &operand, arith)?;
                quote!(let #t = #v;)
            }
            Instr::Guard {
                pivot,
                scale,
                joint,
            } => {
                let (p, s) = (operand(pivot)?, operand(scale)?);
                let j = Literal::usize_unsuffixed(joint);
                quote!(if #p <= PIVOT_TOLERANCE * #s { return Err(Error::SingularMassMatrix { joint: #j }); })
            }
        };
        statements.push(Stmt {
            tokens,
            defines: instr.defines(),
            uses: instr
                .operands()
                .into_iter()
                .filter_map(|o| match o {
                    Operand::Temp(k) => Some(k),
                    _ => None,
                })
                .collect(),
            phase: matches!(instr, Instr::Phase(_)),
        });
    }
    let output_temps: Vec<usize> = program
        .outputs
        .iter()
        .filter_map(|o| match o {
            Operand::Temp(k) => Some(*k),
            _ => None,
        })
        .collect();
    let outputs = program
        .outputs
        .iter()
        .map(|&o| operand(o))
        .collect::<Result<Vec<_>>>()?;
    Ok(Body {
        statements: blocks(statements, &output_temps, program.temps),
        outputs,
        ops: program.ops,
    })
}

/// The Rust expression of one value.
fn rust_value(
    value: Value,
    operand: &dyn Fn(Operand) -> Result<TokenStream>,
    arith: Option<&Ident>,
) -> Result<TokenStream> {
    let path = arith.map(|a| quote!(#a::));
    Ok(match value {
        Value::Add(a, b) => {
            let (a, b) = (operand(a)?, operand(b)?);
            quote!(#a + #b)
        }
        Value::Sub(a, b) => {
            let (a, b) = (operand(a)?, operand(b)?);
            quote!(#a - #b)
        }
        Value::Mul(a, b) => {
            let (a, b) = (operand(a)?, operand(b)?);
            quote!(#a * #b)
        }
        Value::Div(a, b) => {
            let (a, b) = (operand(a)?, operand(b)?);
            quote!(#a / #b)
        }
        Value::Neg(a) => {
            let a = operand(a)?;
            quote!(-#a)
        }
        Value::Call(f, a) => {
            let a = operand(a)?;
            let name = ident(match f {
                Fun::Sin => "sin",
                Fun::Cos => "cos",
                Fun::Tanh => "tanh",
                Fun::Sqrt => "sqrt",
            });
            quote!(libm::#name(#a))
        }
        Value::MulAdd(x, y, c) => {
            let (x, y, c) = (operand(x)?, operand(y)?, operand(c)?);
            quote!(#path mul_add(#x, #y, #c))
        }
        Value::NegMulAdd(x, y, c) => {
            let (x, y, c) = (operand(x)?, operand(y)?, operand(c)?);
            quote!(#path neg_mul_add(#x, #y, #c))
        }
        Value::MulSub(x, y, c) => {
            let (x, y, c) = (operand(x)?, operand(y)?, operand(c)?);
            quote!(#path mul_sub(#x, #y, #c))
        }
    })
}

/// For each argument whose sin and cos are both live: the indices of its
/// Sin and Cos nodes (they become one `libm::sincos`).
fn sincos_pairs(nodes: &[Node], live: &[bool]) -> (FxHashMap<Id, usize>, FxHashMap<Id, usize>) {
    let mut sin_of = FxHashMap::default();
    let mut cos_of = FxHashMap::default();
    for (i, &l) in live.iter().enumerate() {
        if !l {
            continue;
        }
        match nodes[i] {
            Node::Sin(a) => {
                sin_of.insert(a, i);
            }
            Node::Cos(a) => {
                cos_of.insert(a, i);
            }
            _ => {}
        }
    }
    (sin_of, cos_of)
}

/// Which products are fused into the sum that uses them.
struct FusionPlan {
    /// `fused[m]`: product m gets no statement of its own.
    fused: Vec<bool>,
    /// `of[i]`: the fusion sum i performs.
    of: Vec<Option<Fusion>>,
}

/// Products used once, by a sum or difference, are fused into it
/// (jointgen_runtime::mul_add and friends: one FMA where the target has
/// it). Outputs and guard operands count as extra uses, so they keep their
/// own temporaries.
fn plan_fusion(nodes: &[Node], live: &[bool], outputs: &[Id], guards: &[Guard]) -> FusionPlan {
    let mut use_count = vec![0usize; live.len()];
    for (i, &l) in live.iter().enumerate() {
        if l {
            for c in nodes[i].children() {
                use_count[c.index()] += 1;
            }
        }
    }
    for o in outputs {
        use_count[o.index()] += 2;
    }
    for g in guards {
        use_count[g.pivot.index()] += 2;
        use_count[g.scale.index()] += 2;
    }
    let single_product =
        |id: Id| matches!(nodes[id.index()], Node::Mul(..)) && use_count[id.index()] == 1;
    let mut plan = FusionPlan {
        fused: vec![false; live.len()],
        of: vec![None; live.len()],
    };
    for (i, &l) in live.iter().enumerate() {
        if !l {
            continue;
        }
        let free = |id: Id, plan: &FusionPlan| single_product(id) && !plan.fused[id.index()];
        let f = match nodes[i] {
            Node::Add(a, b) => {
                if free(b, &plan) {
                    Some((b, a, FusionKind::Add))
                } else if free(a, &plan) {
                    Some((a, b, FusionKind::Add))
                } else {
                    None
                }
            }
            Node::Sub(a, b) => {
                if free(b, &plan) {
                    Some((b, a, FusionKind::SubProduct))
                } else if free(a, &plan) {
                    Some((a, b, FusionKind::ProductSub))
                } else {
                    None
                }
            }
            _ => None,
        };
        if let Some((m, other, kind)) = f {
            plan.fused[m.index()] = true;
            plan.of[i] = Some(Fusion {
                product: m,
                other,
                kind,
            });
        }
    }
    plan
}

/// What has been emitted so far.
struct Emission {
    /// The operand that reads each node, once it exists.
    operand: Vec<Option<Operand>>,
    instrs: Vec<Instr>,
    next_temp: usize,
    ops: usize,
}

impl Emission {
    fn operand_of(&self, id: Id) -> Result<Operand> {
        self.operand[id.index()]
            .ok_or_else(|| Error::Internal(format!("node {} used before definition", id.0)))
    }

    /// `(ts, tc) = sincos(a)` for nodes `si`, `ci`.
    fn sincos(&mut self, a: Id, si: usize, ci: usize) -> Result<()> {
        let (s, c) = (self.next_temp, self.next_temp + 1);
        self.next_temp += 2;
        let arg = self.operand_of(a)?;
        self.instrs.push(Instr::SinCos {
            sin: s,
            cos: c,
            arg,
        });
        self.operand[si] = Some(Operand::Temp(s));
        self.operand[ci] = Some(Operand::Temp(c));
        self.ops += 2;
        Ok(())
    }

    /// `tN = value` for node i.
    fn define(&mut self, i: usize, value: Value) {
        let k = self.next_temp;
        self.instrs.push(Instr::Let { temp: k, value });
        self.operand[i] = Some(Operand::Temp(k));
        self.next_temp += 1;
        self.ops += 1;
    }

    /// Emits the check of `g` once its operands exist; whether it is done
    /// (a constant pivot was checked at generation time, on the workspace
    /// samples).
    fn guard_ready(&mut self, graph: &Graph, g: &Guard) -> bool {
        if graph.as_const(g.pivot).is_some() {
            return true;
        }
        let (p, s) = (
            self.operand.get(g.pivot.index()).copied().flatten(),
            self.operand.get(g.scale.index()).copied().flatten(),
        );
        if let (Some(pivot), Some(scale)) = (p, s) {
            self.instrs.push(Instr::Guard {
                pivot,
                scale,
                joint: g.joint,
            });
            true
        } else {
            false
        }
    }
}

/// The value of one operation (its fused product included).
fn op_value(nodes: &[Node], node: Node, fusion: Option<Fusion>, e: &Emission) -> Result<Value> {
    if let Some(Fusion {
        product,
        other,
        kind,
    }) = fusion
    {
        let Node::Mul(x, y) = nodes[product.index()] else {
            return Err(Error::Internal("fused node is not a product".into()));
        };
        let (x, y, c) = (e.operand_of(x)?, e.operand_of(y)?, e.operand_of(other)?);
        return Ok(match kind {
            FusionKind::Add => Value::MulAdd(x, y, c),
            FusionKind::SubProduct => Value::NegMulAdd(x, y, c),
            FusionKind::ProductSub => Value::MulSub(x, y, c),
        });
    }
    let o = |a: Id| e.operand_of(a);
    Ok(match node {
        Node::Add(a, b) => Value::Add(o(a)?, o(b)?),
        Node::Sub(a, b) => Value::Sub(o(a)?, o(b)?),
        Node::Mul(a, b) => Value::Mul(o(a)?, o(b)?),
        Node::Div(a, b) => Value::Div(o(a)?, o(b)?),
        Node::Neg(a) => Value::Neg(o(a)?),
        Node::Sin(a) => Value::Call(Fun::Sin, o(a)?),
        Node::Cos(a) => Value::Call(Fun::Cos, o(a)?),
        Node::Tanh(a) => Value::Call(Fun::Tanh, o(a)?),
        Node::Sqrt(a) => Value::Call(Fun::Sqrt, o(a)?),
        Node::Const(_) | Node::Var(_) => {
            return Err(Error::Internal("an input is not an operation".into()));
        }
    })
}

/// How a single-use product is fused into the sum that uses it.
#[derive(Debug, Clone, Copy)]
enum FusionKind {
    /// other + x y
    Add,
    /// other - x y
    SubProduct,
    /// x y - other
    ProductSub,
}

#[derive(Debug, Clone, Copy)]
struct Fusion {
    product: Id,
    other: Id,
    kind: FusionKind,
}

/// One emitted Rust statement and the temporaries it defines and reads.
struct Stmt {
    tokens: TokenStream,
    defines: Vec<usize>,
    uses: Vec<usize>,
    /// A phase comment: a good place to start a block.
    phase: bool,
}

/// Bodies longer than this are grouped into blocks.
pub const MAX_FLAT_STATEMENTS: usize = 400;
/// A block ends at the first phase comment after this many statements, or
/// at `MAX_FLAT_STATEMENTS`.
const MIN_BLOCK_STATEMENTS: usize = 120;

/// Lay statements out as written, or, for long bodies, as a sequence of
/// blocks `let (live-outs) = { ...; (live-outs) };`.
///
/// Why: every `let` opens a lexical scope that lasts to the end of its
/// block, so thousands of consecutive `let`s nest thousands of scopes, and
/// LLVM's debug-info emitter recurses once per level: a 7-joint control law
/// overflows rustc's stack whenever debug info (even line tables) is on.
/// Blocks bound the depth at about `MAX_FLAT_STATEMENTS` plus the number of
/// blocks, at no run-time cost (they are only scopes).
fn blocks(statements: Vec<Stmt>, output_temps: &[usize], temps: usize) -> TokenStream {
    if statements.len() <= MAX_FLAT_STATEMENTS {
        return statements.into_iter().map(|s| s.tokens).collect();
    }
    // cut into blocks
    let mut groups: Vec<Vec<Stmt>> = vec![Vec::new()];
    for st in statements {
        let len = groups.last().map_or(0, Vec::len);
        if (st.phase && len >= MIN_BLOCK_STATEMENTS) || len >= MAX_FLAT_STATEMENTS {
            groups.push(Vec::new());
        }
        if let Some(g) = groups.last_mut() {
            g.push(st);
        }
    }
    // the last block that reads each temporary (outputs count as after all)
    let mut last_use = vec![0usize; temps];
    for (b, g) in groups.iter().enumerate() {
        for st in g {
            for &u in &st.uses {
                last_use[u] = last_use[u].max(b);
            }
        }
    }
    for &t in output_temps {
        last_use[t] = usize::MAX;
    }
    let mut out = TokenStream::new();
    for (b, g) in groups.into_iter().enumerate() {
        let live: Vec<Ident> = g
            .iter()
            .flat_map(|st| st.defines.iter().copied())
            .filter(|&t| last_use[t] > b)
            .map(temp)
            .collect();
        let body: TokenStream = g.into_iter().map(|s| s.tokens).collect();
        out.extend(match live.len() {
            0 => quote!({ #body }),
            1 => {
                let t = &live[0];
                quote!(let #t = { #body #t };)
            }
            _ => quote!(let (#(#live),*) = { #body (#(#live),*) };),
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_poisoned_graph_is_not_emitted() {
        let mut g = Graph::new();
        let x = g.var("x");
        let bad = g.constant(f64::INFINITY);
        let y = g.mul(x, bad);
        let bindings = vec![Some(quote!(x))];
        match straight_line(&g, &bindings, &[y], &[], 0, None) {
            Err(Error::Internal(m)) => assert!(m.contains("non-finite constant"), "{m}"),
            other => panic!("expected an internal error, got {other:?}"),
        }
    }

    #[test]
    fn literals_are_shortest_round_trip_and_finite() {
        assert_eq!(
            float_literal(0.1).map(|t| t.to_string()).ok(),
            Some("0.1".into())
        );
        assert_eq!(
            float_literal(-2.5).map(|t| t.to_string()).ok(),
            Some("- 2.5".into())
        );
        assert!(float_literal(f64::NAN).is_err());
    }
}
