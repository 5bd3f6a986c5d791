//! The graph functions of a module, table-driven: each public function of
//! the exact-linearization graph (`dynamics`, `control`, `tracking_control`,
//! `a6_bd`, `terms`, `gravity`) and the simulation `plant` is one
//! [`GraphFn`], plain data (name, docs, signature, which inputs it reads,
//! which graph outputs it returns and how they are assembled), emitted by
//! one [`emit_graph_fn`]: inputs checked on entry, straight-line body with
//! the LDL^T pivot guards, outputs checked at the end. From
//! [`DISPATCH_MIN_OPS`] operations on, the body is a private
//! `NAME_with<A: Arith>` and the public function hands its two
//! instantiations to `jointgen_runtime::isa::dispatch` (the AVX2 + FMA copy
//! where the CPU has them, in a portable build); below, the function is
//! written once.

use std::collections::BTreeSet;

use proc_macro2::{Literal, TokenStream};
use quote::quote;

use super::{F32Measurement, Ops, Prepared, docs};
use crate::dynamics::ldl::Ldl;
use crate::dynamics::plant::{JOINT_PARAMS, Plant};
use crate::emit::code::{Body, Guard, program, rust_body};
use crate::emit::names::{ident, quoted};
use crate::emit::precision;
use crate::error::{Error, Result};
use crate::robot::Robot;
use crate::sym::{Graph, Id, Node};

/// How a function's outputs split into the parts of its result.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Part {
    /// n entries as `vector([..])`.
    Vector,
    /// n x n entries, row-major, as `matrix([[..], ..])`.
    Matrix,
}

/// The arguments a function reads its graph variables from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Inputs {
    /// `q`.
    Q,
    /// `q`, `qd`.
    QQd,
    /// The state `x`.
    X,
    /// `x` and `v`.
    XV,
    /// `x` and the reference jets `reference.r[d]`.
    XReference,
    /// The reference jets `reference.r[d]` alone.
    Reference,
    /// `params`, `x`, `u` (the simulation plant).
    Plant,
}

impl Inputs {
    /// The function's parameters, in signature order.
    fn arguments(self) -> TokenStream {
        match self {
            Inputs::Q => quote!(q),
            Inputs::QQd => quote!(q, qd),
            Inputs::X => quote!(x),
            Inputs::XV => quote!(x, v),
            Inputs::XReference => quote!(x, reference),
            Inputs::Reference => quote!(reference),
            Inputs::Plant => quote!(params, x, u),
        }
    }
}

/// How the parts become the `Ok(..)` value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Assemble {
    /// The one part.
    Single,
    /// A tuple of the parts.
    Tuple,
    /// `Terms { qdd, q3, q4, a4, a5, a6, bd }`.
    Terms,
    /// `State { q: x.qd, qd, p: x.pd, pd, m }` from (q'', p'', m').
    StateDerivative,
    /// `(State { q, qd, p, pd, m }, u)`.
    StateAndCommand,
}

/// The op count from which a graph function gets its AVX2 + FMA copy
/// (`isa::dispatch`); smaller ones run the baseline copy alone. Measured
/// (portable build, medians of 3 runs, AMD EPYC with AVX-512): planar2's
/// control (6), 405 ops, 106.5 -> 80.4 ns with the dispatch; spong1's, 59
/// ops, 19.1 -> 28.6 ns.
const DISPATCH_MIN_OPS: usize = 200;

/// The doc line that stands for the op count.
const OPS_LINE: &str = "{ops} operations.";

/// One emitted function of a graph.
pub(super) struct GraphFn<'a> {
    /// The function's name.
    pub name: &'static str,
    /// Its doc lines; [`OPS_LINE`] is replaced by the op count.
    pub docs: Vec<String>,
    /// Parameters and return type: `(x: &State<N>) -> Result<..., Error>`.
    pub signature: TokenStream,
    /// Where its variables are read from.
    pub inputs: Inputs,
    /// The condition under which every input is finite.
    pub finite: TokenStream,
    /// The graph outputs, in the order of `parts`.
    pub outputs: Vec<Id>,
    /// The pivot guards.
    pub guards: &'a [Guard],
    /// The parts of the result.
    pub parts: Vec<Part>,
    /// How the parts are assembled.
    pub assemble: Assemble,
}

/// `let [a, _, c] = expr;` for the variables of `names` used in a body.
pub(super) fn destructure(
    used: &BTreeSet<String>,
    names: &[String],
    expr: TokenStream,
) -> TokenStream {
    let pats: Vec<TokenStream> = names.iter().map(|n| pattern(used, n)).collect();
    if names.iter().all(|n| !used.contains(n)) {
        return TokenStream::new();
    }
    quote!(let [#(#pats),*] = #expr;)
}

/// Nested form: `let [[a, b], [c, d]] = expr;`.
pub(super) fn destructure2(
    used: &BTreeSet<String>,
    names: &[Vec<String>],
    expr: TokenStream,
) -> TokenStream {
    if !names.iter().flatten().any(|n| used.contains(n)) {
        return TokenStream::new();
    }
    let rows: Vec<TokenStream> = names
        .iter()
        .map(|row| {
            let pats: Vec<TokenStream> = row.iter().map(|n| pattern(used, n)).collect();
            quote!([#(#pats),*])
        })
        .collect();
    quote!(let [#(#rows),*] = #expr;)
}

fn pattern(used: &BTreeSet<String>, name: &str) -> TokenStream {
    if used.contains(name) {
        let i = ident(name);
        quote!(#i)
    } else {
        quote!(_)
    }
}

/// Variable names used in the cone of `outputs`.
pub(super) fn used_vars(g: &Graph, outputs: &[Id]) -> BTreeSet<String> {
    let live = g.cone(outputs);
    live.iter()
        .enumerate()
        .filter(|(_, l)| **l)
        .filter_map(|(i, _)| match g.nodes()[i] {
            Node::Var(v) => Some(g.var_name(v).to_owned()),
            _ => None,
        })
        .collect()
}

/// Every variable of `g` read by its own name.
pub(super) fn bindings(g: &Graph) -> Vec<Option<TokenStream>> {
    (0..g.var_count() as u32)
        .map(|v| {
            let i = ident(g.var_name(v));
            Some(quote!(#i))
        })
        .collect()
}

/// `prefix0, prefix1, ..`.
pub(super) fn names(prefix: &str, n: usize) -> Vec<String> {
    (0..n).map(|i| format!("{prefix}{i}")).collect()
}

/// Destructuring of the state `x` for the variables in `used`.
pub(super) fn read_state(used: &BTreeSet<String>, n: usize) -> TokenStream {
    let mut t = TokenStream::new();
    for field in ["q", "qd", "p", "pd", "m"] {
        let f = ident(field);
        t.extend(destructure(used, &names(field, n), quote!(array(&x.#f))));
    }
    t
}

/// The LDL^T pivot guards of `ldl` (scale: the diagonal of M).
pub(super) fn ldl_guards(ldl: &Ldl, m: &[Vec<Id>]) -> Vec<Guard> {
    ldl.d
        .iter()
        .enumerate()
        .map(|(j, &d)| Guard {
            pivot: d,
            scale: m[j][j],
            joint: j,
        })
        .collect()
}

fn vec_expr(xs: &[TokenStream]) -> TokenStream {
    quote!(vector([#(#xs),*]))
}

fn mat_expr(xs: &[TokenStream], n: usize) -> TokenStream {
    let rows: Vec<TokenStream> = xs.chunks(n).map(|r| quote!([#(#r),*])).collect();
    quote!(matrix([#(#rows),*]))
}

/// The statements that read a function's inputs, for the variables used.
fn read_inputs(inputs: Inputs, used: &BTreeSet<String>, n: usize) -> TokenStream {
    let q = || destructure(used, &names("q", n), quote!(array(q)));
    match inputs {
        Inputs::Q => q(),
        Inputs::QQd => {
            let mut t = q();
            t.extend(destructure(used, &names("qd", n), quote!(array(qd))));
            t
        }
        Inputs::X => read_state(used, n),
        Inputs::XV => {
            let mut t = read_state(used, n);
            t.extend(destructure(used, &names("v", n), quote!(array(v))));
            t
        }
        Inputs::XReference | Inputs::Reference => {
            let mut t = if inputs == Inputs::XReference {
                read_state(used, n)
            } else {
                TokenStream::new()
            };
            for d in 0..6 {
                let lit = Literal::usize_unsuffixed(d);
                t.extend(destructure(
                    used,
                    &names(&format!("r{d}_"), n),
                    quote!(array(&reference.r[#lit])),
                ));
            }
            t
        }
        Inputs::Plant => read_plant_inputs(used, n),
    }
}

fn assemble(how: Assemble, p: &[TokenStream]) -> Result<TokenStream> {
    let wrong = || Error::Internal(format!("{how:?} cannot be made of {} parts", p.len()));
    Ok(match how {
        Assemble::Single => match p {
            [one] => one.clone(),
            _ => return Err(wrong()),
        },
        Assemble::Tuple => quote!((#(#p),*)),
        Assemble::Terms => match p {
            [qdd, q3, q4, a4, a5, a6, bd] => {
                quote!(Terms { qdd: #qdd, q3: #q3, q4: #q4, a4: #a4, a5: #a5, a6: #a6, bd: #bd })
            }
            _ => return Err(wrong()),
        },
        Assemble::StateDerivative => match p {
            [qdd, pdd, md] => quote!(State { q: x.qd, qd: #qdd, p: x.pd, pd: #pdd, m: #md }),
            _ => return Err(wrong()),
        },
        Assemble::StateAndCommand => match p {
            [q, qd, p, pd, m, u] => quote!((State { q: #q, qd: #qd, p: #p, pd: #pd, m: #m }, #u)),
            _ => return Err(wrong()),
        },
    })
}

/// One function: the inputs checked first (an input that reaches no output,
/// or only through 1/x or tanh, would otherwise let a NaN pass as `Ok`;
/// checked on entry, a bad input also never reaches a pivot guard), then the
/// straight-line body with its guards, then the finite check of the
/// outputs. Returns the function and its op count. `label_base` is the
/// index of the graph's first label in the module's table of labels.
pub(super) fn emit_graph_fn(
    g: &Graph,
    f: &GraphFn<'_>,
    n: usize,
    label_base: usize,
) -> Result<(TokenStream, usize)> {
    let program = program(g, &f.outputs, f.guards, label_base)?;
    // from DISPATCH_MIN_OPS on, a body generic over `A: isa::Arith`
    let dispatched = program.ops >= DISPATCH_MIN_OPS;
    let arith = ident("A");
    let Body {
        statements,
        outputs,
        ops,
    } = rust_body(g, &program, &bindings(g), dispatched.then_some(&arith))?;
    let used = used_vars(g, &f.outputs);
    let read = read_inputs(f.inputs, &used, n);
    let finite = &f.finite;
    let outs: Vec<TokenStream> = (0..outputs.len())
        .map(|k| {
            let lit = Literal::usize_unsuffixed(k);
            quote!(out[#lit])
        })
        .collect();
    let mut parts = Vec::new();
    let mut at = 0;
    for p in &f.parts {
        let len = match p {
            Part::Vector => n,
            Part::Matrix => n * n,
        };
        let slice = outs.get(at..at + len).unwrap_or(&[]);
        parts.push(match p {
            Part::Vector => vec_expr(slice),
            Part::Matrix => mat_expr(slice, n),
        });
        at += len;
    }
    let value = assemble(f.assemble, &parts)?;
    let doc_lines: Vec<String> = f
        .docs
        .iter()
        .map(|l| l.replace("{ops}", &ops.to_string()))
        .collect();
    let doc = docs(&doc_lines);
    let name = ident(f.name);
    let signature = &f.signature;
    let checked = |statements: &TokenStream| {
        quote! {
            #read
            if !(#finite) {
                return Err(Error::NonFiniteInput);
            }
            #statements
            let out = [#(#outputs),*];
            if !all_finite(&out) {
                return Err(Error::NonFiniteResult);
            }
            Ok(#value)
        }
    };
    if !dispatched {
        // one copy: the imported mul_add (fused where the build has FMA)
        let body = checked(&statements);
        return Ok((quote! { #doc pub fn #name #signature { #body } }, ops));
    }
    let with = ident(&format!("{}_with", f.name));
    let arguments = f.inputs.arguments();
    let with_doc = docs(&lines(&[
        &format!(
            "[`{}`] for one instruction set: `A` computes the fused products",
            f.name
        ),
        "(`isa::dispatch` runs `Fused` compiled for AVX2 + FMA where the CPU has them,",
        "`Split` otherwise).",
    ]));
    let body = checked(&statements);
    Ok((
        quote! {
            #doc
            pub fn #name #signature {
                jointgen_runtime::isa::dispatch(
                    #[inline(always)]
                    || #with::<jointgen_runtime::isa::Fused>(#arguments),
                    #[inline(always)]
                    || #with::<jointgen_runtime::isa::Split>(#arguments),
                )
            }

            #with_doc
            #[inline(always)]
            fn #with<A: jointgen_runtime::isa::Arith> #signature {
                #body
            }
        },
        ops,
    ))
}

fn lines(text: &[&str]) -> Vec<String> {
    text.iter().map(|l| (*l).to_string()).collect()
}

/// The `# Errors` section of the functions that factor M(q).
const SINGULAR_ERRORS: [&str; 5] = [
    "",
    "# Errors",
    "[`Error::SingularMassMatrix`] when an LDL^T pivot of M(q) falls below",
    "[`PIVOT_TOLERANCE`] times its diagonal entry, [`Error::NonFiniteInput`] for NaN or",
    "infinite inputs, [`Error::NonFiniteResult`] when a result overflows.",
];

/// The `# Errors` section of the functions without a factorisation.
const PLAIN_ERRORS: [&str; 4] = [
    "",
    "# Errors",
    "[`Error::NonFiniteInput`] for NaN or infinite inputs, [`Error::NonFiniteResult`]",
    "when a result overflows.",
];

fn dynamics_fn(prep: &Prepared) -> GraphFn<'static> {
    let el = &prep.elin;
    let mut outputs: Vec<Id> = el.mass_matrix.iter().flatten().copied().collect();
    outputs.extend(&el.bias);
    let mut docs = lines(&[
        "M(q) and h(q, q') of eq. (1): the joint-space inertia matrix (composite rigid",
        "body algorithm) and the Coriolis, centripetal, gravity and viscous friction",
        "terms of the controllers' model (Newton-Euler).",
        "",
        OPS_LINE,
    ]);
    docs.extend(lines(&PLAIN_ERRORS));
    GraphFn {
        name: "dynamics",
        docs,
        signature: quote!((q: &SVector<f64, N>, qd: &SVector<f64, N>) -> Result<(SMatrix<f64, N, N>, SVector<f64, N>), Error>),
        inputs: Inputs::QQd,
        finite: quote!(q.iter().chain(qd.iter()).all(|a| a.is_finite())),
        outputs,
        guards: &[],
        parts: vec![Part::Matrix, Part::Vector],
        assemble: Assemble::Tuple,
    }
}

fn control_fn<'a>(prep: &Prepared, guards: &'a [Guard]) -> GraphFn<'a> {
    let mut docs = lines(&[
        "Control (6) of the paper: u = G^-1 T J K^-1 M(q) (v - a6(x)), which makes",
        "q^(5) = v (7) on the exact model. M (v - a6) is formed without a solve; q'', q'''",
        "and q'''' take three solves with one LDL^T factor of M(q).",
        "",
        OPS_LINE,
    ]);
    docs.extend(lines(&SINGULAR_ERRORS));
    GraphFn {
        name: "control",
        docs,
        signature: quote!((x: &State<N>, v: &SVector<f64, N>) -> Result<SVector<f64, N>, Error>),
        inputs: Inputs::XV,
        finite: quote!(x.is_finite() && v.iter().all(|a| a.is_finite())),
        outputs: prep.elin.u.clone(),
        guards,
        parts: vec![Part::Vector],
        assemble: Assemble::Single,
    }
}

fn tracking_control_fn<'a>(robot: &Robot, prep: &Prepared, guards: &'a [Guard]) -> GraphFn<'a> {
    let mut docs = lines(&[
        "Control (6) with the tracking law (8):",
        "v = r^(5) + k4 (r'''' - q'''') + k3 (r''' - q''') + k2 (r'' - q'') + k1 (r' - q') + k0 (r - q),",
        "then u = G^-1 T J K^-1 M(q) (v - a6). `reference.r[d]` is the d-th derivative of r.",
        "The gains are the coefficients of prod (s - p_i) of the description's poles:",
    ]);
    docs.extend(robot.joints.iter().zip(&prep.elin_gains).map(|(j, k)| {
        format!(
            "- {}: k0..k4 = [{}]",
            quoted(&j.name),
            k.iter()
                .map(|x| format!("{x:?}"))
                .collect::<Vec<_>>()
                .join(", ")
        )
    }));
    docs.extend(lines(&["", OPS_LINE]));
    docs.extend(lines(&SINGULAR_ERRORS));
    GraphFn {
        name: "tracking_control",
        docs,
        signature: quote!((x: &State<N>, reference: &Reference<N>) -> Result<SVector<f64, N>, Error>),
        inputs: Inputs::XReference,
        finite: quote!(
            x.is_finite() && reference.r.iter().all(|v| v.iter().all(|a| a.is_finite()))
        ),
        outputs: prep.tracking_u.clone(),
        guards,
        parts: vec![Part::Vector],
        assemble: Assemble::Single,
    }
}

fn a6_bd_fn<'a>(prep: &Prepared, guards: &'a [Guard], a6_ops: usize) -> GraphFn<'a> {
    let el = &prep.elin;
    let mut outputs = el.a6.clone();
    outputs.extend(el.bd.iter().flatten());
    let mut docs = lines(&[
        "a6(x) and the decoupling matrix Bd = M^-1 K J^-1 T^-1 G of eq. (5):",
        "q^(5) = a6 + Bd u.",
        "",
    ]);
    docs.push(format!("{{ops}} operations ({a6_ops} for a6 alone)."));
    docs.extend(lines(&SINGULAR_ERRORS));
    GraphFn {
        name: "a6_bd",
        docs,
        signature: quote!((x: &State<N>) -> Result<(SVector<f64, N>, SMatrix<f64, N, N>), Error>),
        inputs: Inputs::X,
        finite: quote!(x.is_finite()),
        outputs,
        guards,
        parts: vec![Part::Vector, Part::Matrix],
        assemble: Assemble::Tuple,
    }
}

fn terms_fn<'a>(prep: &Prepared, guards: &'a [Guard]) -> GraphFn<'a> {
    let el = &prep.elin;
    let mut outputs = Vec::new();
    for v in [&el.qdd, &el.q3, &el.q4, &el.a4, &el.a5, &el.a6] {
        outputs.extend(v);
    }
    outputs.extend(el.bd.iter().flatten());
    let mut docs = lines(&[
        "All exact-linearization terms of Section 3 at x: z3 = q'' (4c), z4 = q''' (4d),",
        "z5 = q'''' (4e), a4, a5, a6 and Bd (5).",
    ]);
    docs.extend(lines(&SINGULAR_ERRORS));
    GraphFn {
        name: "terms",
        docs,
        signature: quote!((x: &State<N>) -> Result<Terms<N>, Error>),
        inputs: Inputs::X,
        finite: quote!(x.is_finite()),
        outputs,
        guards,
        parts: [Part::Vector; 6]
            .into_iter()
            .chain([Part::Matrix])
            .collect(),
        assemble: Assemble::Terms,
    }
}

fn feedforward_fn(prep: &Prepared) -> GraphFn<'static> {
    let ff = &prep.feedforward;
    let mut outputs: Vec<Id> = ff.state.iter().flatten().copied().collect();
    outputs.extend(&ff.u);
    let mut docs = lines(&[
        "The nominal inverse dynamics along a reference: the state x_ref and the command",
        "u_ff under which the controllers' model follows q(t) = r(t) exactly, from",
        "`reference.r[0..6]` = r .. r^(5). With tau = M(r) r'' + h(r, r') (and its",
        "derivatives up to tau''' by Newton-Euler jets along r): p = r + K^-1 tau, p' = r' +",
        "K^-1 tau', m = J p'' + D p' + tau, u_ff = G^-1 (m + T m'). No solve; control (6)",
        "at x_ref with v = r^(5) gives the same u_ff. [`Controller::step_reference`] feeds",
        "it forward.",
        "",
        OPS_LINE,
    ]);
    docs.extend(lines(&PLAIN_ERRORS));
    GraphFn {
        name: "feedforward",
        docs,
        signature: quote!((reference: &Reference<N>) -> Result<(State<N>, SVector<f64, N>), Error>),
        inputs: Inputs::Reference,
        finite: quote!(reference.r.iter().all(|v| v.iter().all(|a| a.is_finite()))),
        outputs,
        guards: &[],
        parts: vec![Part::Vector; 6],
        assemble: Assemble::StateAndCommand,
    }
}

fn gravity_fn(prep: &Prepared) -> GraphFn<'static> {
    GraphFn {
        name: "gravity",
        docs: lines(&[
            "h(q, 0): the static torques of the controllers' model (gravity), used by",
            "[`Controller::reset`] for the nominal static equilibrium.",
            "",
            "# Errors",
            "[`Error::NonFiniteInput`], [`Error::NonFiniteResult`].",
        ]),
        signature: quote!((q: &SVector<f64, N>) -> Result<SVector<f64, N>, Error>),
        inputs: Inputs::Q,
        finite: quote!(q.iter().all(|a| a.is_finite())),
        outputs: prep.gravity.clone(),
        guards: &[],
        parts: vec![Part::Vector],
        assemble: Assemble::Single,
    }
}

/// The functions of the exact-linearization graph, in module order, one
/// item each, with the op counts they fill in.
///
/// With `f32` (an f32 module), each function's program is measured in
/// single precision first ([`crate::emit::precision`]); a function whose
/// error exceeds [`precision::F32_FIT_TOLERANCE`] is left out, `gravity` never (the
/// controller's reset needs it; it has no cancellation to speak of).
pub(super) fn exact_linearization_functions(
    robot: &Robot,
    prep: &Prepared,
    ops: &mut Ops,
    mut f32: Option<&mut Vec<F32Measurement>>,
) -> Result<Vec<TokenStream>> {
    let n = robot.dof();
    let el = &prep.elin;
    let g = &el.graph;
    let guards = ldl_guards(&el.ldl, &el.mass_matrix);
    let m_flat: Vec<Id> = el.mass_matrix.iter().flatten().copied().collect();
    ops.mass_matrix = g.count_ops(&m_flat).total();
    ops.bias = g.count_ops(&el.bias).total();
    ops.a6 = g.count_ops(&el.a6).total();
    let table: [(GraphFn, RecordOps); 7] = [
        (dynamics_fn(prep), |o, k| o.dynamics = k),
        (control_fn(prep, &guards), |o, k| o.control = k),
        (tracking_control_fn(robot, prep, &guards), |o, k| {
            o.control_full = k
        }),
        (a6_bd_fn(prep, &guards, ops.a6), |o, k| o.a6_bd = k),
        (terms_fn(prep, &guards), |_, _| {}),
        (feedforward_fn(prep), |o, k| o.feedforward = k),
        (gravity_fn(prep), |_, _| {}),
    ];
    let pool = f32
        .as_ref()
        .map(|_| precision::pool(g, n, Some(&precision::flat_map(robot, el))));
    let mut out = Vec::with_capacity(table.len());
    for (spec, record) in table {
        let (tokens, k) = emit_graph_fn(g, &spec, n, 0)?;
        record(ops, k);
        if let (Some(list), Some(pool)) = (f32.as_deref_mut(), &pool) {
            let prog = program(g, &spec.outputs, spec.guards, 0)?;
            let parts: Vec<usize> = spec
                .parts
                .iter()
                .map(|p| match p {
                    Part::Vector => n,
                    Part::Matrix => n * n,
                })
                .collect();
            let error = precision::pool_error(&prog, pool, &parts);
            let offered = precision::offered_in_f32(spec.name, error);
            list.push(F32Measurement {
                function: spec.name.into(),
                error: Some(error),
                offered,
            });
            if !offered {
                continue;
            }
        }
        out.push(tokens);
    }
    Ok(out)
}

/// Where a function's op count goes in [`Ops`].
type RecordOps = fn(&mut Ops, usize);

/// The simulation plant x' = f(params, x, u); its graph's labels are
/// appended to `labels`.
pub(super) fn plant_function(
    robot: &Robot,
    plant: &Plant,
    labels: &mut Vec<String>,
) -> Result<TokenStream> {
    let g = &plant.graph;
    let base = labels.len();
    labels.extend(g.labels().iter().map(|(_, t)| t.clone()));
    let mut outputs = plant.qdd.clone();
    outputs.extend(&plant.pdd);
    outputs.extend(&plant.md);
    let guards = ldl_guards(&plant.ldl, &plant.mass_matrix);
    let spec = GraphFn {
        name: "plant",
        docs: lines(&[
            "The plant for simulation: the full model (1)-(3) as x' = f(x, u) with the physical",
            "parameters given at run time (perturb masses, inertias, stiffness, friction without",
            "regenerating). Link-side Coulomb friction is `coulomb * tanh(q' / coulomb_velocity)`",
            "(a smoothing: integrate with a step well below `coulomb_velocity / |q''|`).",
            "",
            "# Errors",
            "[`Error::SingularMassMatrix`] when M(q; params) is singular, [`Error::NonFiniteInput`]",
            "for a NaN or infinite `x` or `u`, [`Error::NonFiniteResult`] otherwise (also for a NaN",
            "or infinite parameter: `params` are not checked on entry).",
        ]),
        signature: quote!((params: &PlantParams<N>, x: &State<N>, u: &SVector<f64, N>) -> Result<State<N>, Error>),
        inputs: Inputs::Plant,
        finite: quote!(x.is_finite() && u.iter().all(|a| a.is_finite())),
        outputs,
        guards: &guards,
        parts: vec![Part::Vector; 3],
        assemble: Assemble::StateDerivative,
    };
    Ok(emit_graph_fn(g, &spec, robot.dof(), base)?.0)
}

/// The plant's inputs: the state, u and the parameters it uses.
fn read_plant_inputs(used: &BTreeSet<String>, n: usize) -> TokenStream {
    let mut read = read_state(used, n);
    read.extend(destructure(used, &names("u", n), quote!(array(u))));
    let pn = |k: usize| names(JOINT_PARAMS[k], n);
    read.extend(destructure(used, &pn(0), quote!(params.mass)));
    let com: Vec<Vec<String>> = (0..n)
        .map(|i| (1..4).map(|k| format!("{}{i}", JOINT_PARAMS[k])).collect())
        .collect();
    read.extend(destructure2(used, &com, quote!(params.com)));
    let inertia: Vec<Vec<String>> = (0..n)
        .map(|i| (4..10).map(|k| format!("{}{i}", JOINT_PARAMS[k])).collect())
        .collect();
    read.extend(destructure2(used, &inertia, quote!(params.inertia)));
    for (k, field) in [
        (10, "stiffness"),
        (11, "motor_inertia"),
        (12, "motor_damping"),
        (13, "time_constant"),
        (14, "gain"),
        (15, "viscous"),
        (16, "coulomb"),
    ] {
        let f = ident(field);
        read.extend(destructure(used, &pn(k), quote!(params.#f)));
    }
    if used.contains("inv_coulomb_velocity") {
        read.extend(quote!(let inv_coulomb_velocity = 1.0 / params.coulomb_velocity;));
    }
    read.extend(destructure(
        used,
        &["gravity_x".into(), "gravity_y".into(), "gravity_z".into()],
        quote!(params.gravity),
    ));
    read
}
