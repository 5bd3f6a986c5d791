//! The per-axis controller of Section 5 as emitted: the gain constants of
//! every axis (named by joint, with the index-named aliases of the first
//! release kept as deprecated items), the `Controller` struct with its
//! `reset` and one `step` per offered variant.
//!
//! The step is straight-line code from a graph whose coefficients are
//! variables bound to the gain constants (`let [kx0_0, ..] = KX_ELBOW;`):
//! every number is written once, in its documented const, and the step
//! reads it there. Entries that are exactly 0, 1 or -1 fold as constants
//! would (no term, the operand itself, its negation), so the arithmetic is
//! the one the folded constants gave.

use proc_macro2::{Literal, TokenStream};
use quote::quote;

use super::functions::{bindings, destructure, destructure2, names, used_vars};
use super::hold::{held_command, lost_cycle_fn};
use super::reference::{ReferenceMode, reference_mode};
use super::{AxisConstants, AxisLaw, Prepared, doc, lit_array};
use crate::emit::code::{Body, float_literal, straight_line};
use crate::emit::names::{Unique, ident, quoted, screaming, string_literal};
use crate::error::Result;
use crate::robot::{ControllerDomain, Robot};
use crate::sym::{Graph, Id};

/// The two controller variants an axis may offer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(in crate::emit) enum Which {
    /// Control (56) with the PI observer (25) and the reference observer (55).
    Independent,
    /// Reverse linearization (Section 4.1).
    Reverse,
}

impl Which {
    /// The prefix of its gain constants.
    fn prefix(self) -> &'static str {
        match self {
            Which::Independent => "",
            Which::Reverse => "REVERSE_",
        }
    }

    /// The prefix of the step's coefficient variables.
    pub(in crate::emit) fn var_prefix(self) -> &'static str {
        match self {
            Which::Independent => "",
            Which::Reverse => "rev_",
        }
    }

    pub(in crate::emit) fn law(self, a: &AxisConstants) -> Option<&AxisLaw> {
        match self {
            Which::Independent => Some(&a.independent),
            Which::Reverse => a.reverse.as_ref(),
        }
    }
}

/// The identifier part of each joint's constants (`ELBOW`), distinct even
/// where two joint names sanitise alike (`ELBOW_2`).
pub(super) fn joint_ids(robot: &Robot) -> Vec<String> {
    let mut unique = Unique::default();
    robot
        .joints
        .iter()
        .map(|j| unique.make(&screaming(&j.name)))
        .collect()
}

/// The names of one axis's gain constants.
pub(super) struct ConstNames {
    kx: String,
    kw1: String,
    kw2: String,
    pub(super) phi_e: String,
    pub(super) gamma_e: String,
    le: String,
    pub(super) phi_r: String,
    lr: String,
    pub(super) gamma_now: String,
    pub(super) gamma_held: String,
    kp: String,
    ku: String,
    kw2p: String,
}

impl ConstNames {
    pub(super) fn new(which: Which, id: &str) -> ConstNames {
        let p = which.prefix();
        let c = |s: &str| format!("{p}{s}_{id}");
        ConstNames {
            gamma_now: c("DELAY_GAMMA_NOW"),
            gamma_held: c("DELAY_GAMMA_HELD"),
            kp: c("DELAY_KP"),
            ku: c("DELAY_KU"),
            kw2p: c("DELAY_KW2"),
            kx: c("KX"),
            kw1: c("KW1"),
            kw2: c("KW2"),
            phi_e: c("PHI_E"),
            gamma_e: c("GAMMA_E"),
            le: c("LE"),
            phi_r: c("PHI_R"),
            lr: c("LR"),
        }
    }

    /// (name, index-named alias) pairs in declaration order.
    fn with_aliases(&self, which: Which, i: usize) -> [(&str, String); 8] {
        let p = which.prefix();
        let a = |s: &str| format!("{p}{s}_{i}");
        [
            (self.kx.as_str(), a("KX")),
            (self.kw1.as_str(), a("KW1")),
            (self.kw2.as_str(), a("KW2")),
            (self.phi_e.as_str(), a("PHI_E")),
            (self.gamma_e.as_str(), a("GAMMA_E")),
            (self.le.as_str(), a("LE")),
            (self.phi_r.as_str(), a("PHI_R")),
            (self.lr.as_str(), a("LR")),
        ]
    }
}

/// The gain constants of every axis and variant, each followed by its
/// deprecated index-named alias.
fn gain_consts(prep: &Prepared, ids: &[String], domain: ControllerDomain) -> Result<TokenStream> {
    let mut items = TokenStream::new();
    // `controller_domain`: where K_x and the regulator equations were solved
    let (kx_how, kw_how) = match domain {
        ControllerDomain::Continuous => ("", "regulator equations (36), (37)"),
        ControllerDomain::Discrete => (
            ", designed on the ZOH model (sampled poles exp(s Ts))",
            "regulator equations (36), (37) on the ZOH model",
        ),
    };
    for (i, (a, id)) in prep.axes.iter().zip(ids).enumerate() {
        let joint = quoted(&a.joint);
        for which in [Which::Independent, Which::Reverse] {
            let Some(law) = which.law(a) else { continue };
            let what = match which {
                Which::Independent => "control (56)",
                Which::Reverse => "the reverse-linearization variant",
            };
            let names = ConstNames::new(which, id);
            let rows = |m: &[[f64; 6]; 6]| -> Result<TokenStream> {
                let r = m.iter().map(|r| lit_array(r)).collect::<Result<Vec<_>>>()?;
                Ok(quote!([#(#r),*]))
            };
            let values: [(TokenStream, TokenStream, String); 8] = [
                (
                    quote!([f64; 5]),
                    lit_array(&law.kx)?,
                    format!("state-feedback gain K_x of u = -K_x x^ - K_w1 w1^ - K_w2 w2^{kx_how}"),
                ),
                (
                    quote!(f64),
                    float_literal(law.kw1)?,
                    format!("K_w1 ({kw_how})"),
                ),
                (
                    quote!([f64; 6]),
                    lit_array(&law.kw2)?,
                    format!("K_w2 ({kw_how})"),
                ),
                (
                    quote!([[f64; 6]; 6]),
                    rows(&law.phi_e)?,
                    "ZOH model Phi_e of the extended plant [x, w1]".into(),
                ),
                (
                    quote!([f64; 6]),
                    lit_array(&law.gamma_e)?,
                    "ZOH input column Gamma_e".into(),
                ),
                (
                    quote!([f64; 6]),
                    lit_array(&law.le)?,
                    "current-estimator gain L_e (poles exp(s Ts))".into(),
                ),
                (
                    quote!([[f64; 6]; 6]),
                    rows(&law.phi_r)?,
                    "reference model exp(W2 Ts) of (54)".into(),
                ),
                (
                    quote!([f64; 6]),
                    lit_array(&law.lr)?,
                    "reference current-estimator gain L_r of (55)".into(),
                ),
            ];
            for ((name, alias), (ty, value, text)) in
                names.with_aliases(which, i).into_iter().zip(values)
            {
                let d = doc(&format!("Axis {i} ({joint}), {what}: {text}."));
                let name_id = ident(name);
                let alias_id = ident(&alias);
                let note = string_literal(&format!(
                    "named by joint: use `{name}` (the index-named constants go in the next release)"
                ));
                let alias_doc = doc(&format!("The former name of [`{name}`]."));
                items.extend(quote! {
                    #d pub const #name_id: #ty = #value;
                    #alias_doc
                    #[deprecated(note = #note)]
                    pub const #alias_id: #ty = #name_id;
                });
            }
            if let Some(dl) = &law.delay {
                let delayed: [(&str, TokenStream, TokenStream, &str); 5] = [
                    (
                        &names.gamma_now,
                        quote!([f64; 6]),
                        lit_array(&dl.gamma_now)?,
                        "the prediction's column for u(k-1), applied for Ts - DELAY",
                    ),
                    (
                        &names.gamma_held,
                        quote!([f64; 6]),
                        lit_array(&dl.gamma_held)?,
                        "the prediction's column for u(k-2), held for DELAY",
                    ),
                    (
                        &names.kp,
                        quote!([f64; 6]),
                        lit_array(&dl.kp)?,
                        "[K_x, K_w1] exp(A_e DELAY): feedback on the estimate predicted to the instant u(k) is applied",
                    ),
                    (
                        &names.ku,
                        quote!(f64),
                        float_literal(dl.ku)?,
                        "[K_x, K_w1] int_0^DELAY exp(A_e s) ds B_e: feedback on u(k-1), still applied during DELAY",
                    ),
                    (
                        &names.kw2p,
                        quote!([f64; 6]),
                        lit_array(&dl.kw2p)?,
                        "K_w2 exp(W2 DELAY): the reference feedforward at the instant u(k) is applied",
                    ),
                ];
                for (name, ty, value, text) in delayed {
                    let d = doc(&format!(
                        "Axis {i} ({joint}), {what}, delay compensation: {text}."
                    ));
                    let name_id = ident(name);
                    items.extend(quote!(#d pub const #name_id: #ty = #value;));
                }
            }
        }
    }
    Ok(items)
}

/// The step's graph with its coefficients: `term` is `None` for an exact
/// zero (no term), the operand for 1, its negation for -1, else
/// `var * x`, the variable reading the constant's entry.
struct Coefficients<'a> {
    g: &'a mut Graph,
}

impl Coefficients<'_> {
    fn term(&mut self, name: String, value: f64, x: Id) -> Option<Id> {
        if value == 0.0 {
            return None;
        }
        if value == 1.0 {
            return Some(x);
        }
        if value == -1.0 {
            return Some(self.g.neg(x));
        }
        let c = self.g.var(&name);
        Some(self.g.mul(c, x))
    }
}

/// The step graph of one variant: per axis predict, correct, the reference
/// observer and control (56); outputs `[xi.., rho.., u..]`.
pub(in crate::emit) fn step_graph(
    prep: &Prepared,
    which: Which,
    laws: &[&AxisLaw],
) -> (Graph, Vec<Id>) {
    let n = laws.len();
    let mut g = Graph::new();
    let xi: Vec<[Id; 6]> = (0..n)
        .map(|i| [0, 1, 2, 3, 4, 5].map(|k| g.var(&format!("xi{i}_{k}"))))
        .collect();
    let rho: Vec<[Id; 6]> = (0..n)
        .map(|i| [0, 1, 2, 3, 4, 5].map(|k| g.var(&format!("rho{i}_{k}"))))
        .collect();
    let u_prev: Vec<Id> = (0..n).map(|i| g.var(&format!("u{i}"))).collect();
    let delayed = laws.iter().any(|l| l.delay.is_some());
    let u_held: Vec<Id> = if delayed {
        (0..n).map(|i| g.var(&format!("u_held{i}"))).collect()
    } else {
        Vec::new()
    };
    let y: Vec<Id> = (0..n).map(|i| g.var(&format!("y{i}"))).collect();
    let r: Vec<Id> = (0..n).map(|i| g.var(&format!("r{i}"))).collect();
    let vp = which.var_prefix();
    let mut outs_xi = Vec::new();
    let mut outs_rho = Vec::new();
    let mut outs_u = Vec::new();
    let mut c = Coefficients { g: &mut g };
    for (i, law) in laws.iter().enumerate() {
        let meas = if prep.axes[i].measured_motor { 2 } else { 0 };
        c.g.label(&format!(
            "axis {i}: PI observer (current estimator) and reference observer"
        ));
        // predict with the applied u of the previous step
        let pred: Vec<Id> = (0..6)
            .map(|row| {
                let mut terms: Vec<Id> = (0..6)
                    .filter_map(|col| {
                        c.term(
                            format!("{vp}phi_e{i}_{row}_{col}"),
                            law.phi_e[row][col],
                            xi[i][col],
                        )
                    })
                    .collect();
                match &law.delay {
                    None => terms.extend(c.term(
                        format!("{vp}gamma_e{i}_{row}"),
                        law.gamma_e[row],
                        u_prev[i],
                    )),
                    Some(d) => {
                        terms.extend(c.term(
                            format!("{vp}gamma_now{i}_{row}"),
                            d.gamma_now[row],
                            u_prev[i],
                        ));
                        terms.extend(c.term(
                            format!("{vp}gamma_held{i}_{row}"),
                            d.gamma_held[row],
                            u_held[i],
                        ));
                    }
                }
                c.g.sum(terms)
            })
            .collect();
        // correct with the measurement of this step
        let innov = c.g.sub(y[i], pred[meas]);
        let corr: Vec<Id> = (0..6)
            .map(
                |row| match c.term(format!("{vp}le{i}_{row}"), law.le[row], innov) {
                    Some(t) => c.g.add(pred[row], t),
                    None => pred[row],
                },
            )
            .collect();
        let rpred: Vec<Id> = (0..6)
            .map(|row| {
                let terms: Vec<Id> = (0..6)
                    .filter_map(|col| {
                        c.term(
                            format!("{vp}phi_r{i}_{row}_{col}"),
                            law.phi_r[row][col],
                            rho[i][col],
                        )
                    })
                    .collect();
                c.g.sum(terms)
            })
            .collect();
        let rinnov = c.g.sub(r[i], rpred[0]);
        let rcorr: Vec<Id> = (0..6)
            .map(
                |row| match c.term(format!("{vp}lr{i}_{row}"), law.lr[row], rinnov) {
                    Some(t) => c.g.add(rpred[row], t),
                    None => rpred[row],
                },
            )
            .collect();
        // u = -Kx x^ - Kw1 w1^ - Kw2 w2^, the gains read negated
        let u =
            match &law.delay {
                None => {
                    c.g.label(&format!("axis {i}: control (56)"));
                    let mut terms: Vec<Id> = (0..5)
                        .filter_map(|k| c.term(format!("{vp}neg_kx{i}_{k}"), -law.kx[k], corr[k]))
                        .collect();
                    terms.extend(c.term(format!("{vp}neg_kw1_{i}"), -law.kw1, corr[5]));
                    terms.extend((0..6).filter_map(|k| {
                        c.term(format!("{vp}neg_kw2_{i}_{k}"), -law.kw2[k], rcorr[k])
                    }));
                    c.g.sum(terms)
                }
                Some(d) => {
                    // the estimates predicted to t_k + DELAY, where u(k) acts
                    c.g.label(&format!(
                        "axis {i}: control (56) on the estimates predicted over the delay"
                    ));
                    let mut terms: Vec<Id> = (0..6)
                        .filter_map(|k| c.term(format!("{vp}neg_kp{i}_{k}"), -d.kp[k], corr[k]))
                        .collect();
                    terms.extend(c.term(format!("{vp}neg_ku{i}"), -d.ku, u_prev[i]));
                    terms.extend((0..6).filter_map(|k| {
                        c.term(format!("{vp}neg_kw2p{i}_{k}"), -d.kw2p[k], rcorr[k])
                    }));
                    c.g.sum(terms)
                }
            };
        outs_xi.extend(corr);
        outs_rho.extend(rcorr);
        outs_u.push(u);
    }
    let mut outs = outs_xi;
    outs.extend(outs_rho);
    outs.extend(outs_u);
    (g, outs)
}

/// `let [..] = CONST;` for the coefficient variables a step uses.
fn read_gains(
    used: &std::collections::BTreeSet<String>,
    which: Which,
    ids: &[String],
) -> TokenStream {
    let vp = which.var_prefix();
    let mut t = TokenStream::new();
    for (i, id) in ids.iter().enumerate() {
        let c = ConstNames::new(which, id);
        let v = |s: &str| format!("{vp}{s}{i}");
        let vec = |base: &str, len: usize| -> Vec<String> {
            (0..len).map(|k| format!("{}_{k}", v(base))).collect()
        };
        let mat = |base: &str| -> Vec<Vec<String>> {
            (0..6)
                .map(|r| (0..6).map(|k| format!("{}_{r}_{k}", v(base))).collect())
                .collect()
        };
        let cst = |name: &str| {
            let id = ident(name);
            quote!(#id)
        };
        let negated = |name: &str| {
            let id = ident(name);
            quote!(#id.map(|k| -k))
        };
        t.extend(destructure(used, &vec("neg_kx", 5), negated(&c.kx)));
        let kw1 = format!("{vp}neg_kw1_{i}");
        if used.contains(&kw1) {
            let (var, k) = (ident(&kw1), cst(&c.kw1));
            t.extend(quote!(let #var = -#k;));
        }
        t.extend(destructure(used, &vec("neg_kw2_", 6), negated(&c.kw2)));
        t.extend(destructure2(used, &mat("phi_e"), cst(&c.phi_e)));
        t.extend(destructure(used, &vec("gamma_e", 6), cst(&c.gamma_e)));
        t.extend(destructure(used, &vec("le", 6), cst(&c.le)));
        t.extend(destructure2(used, &mat("phi_r"), cst(&c.phi_r)));
        t.extend(destructure(used, &vec("lr", 6), cst(&c.lr)));
        t.extend(destructure(used, &vec("gamma_now", 6), cst(&c.gamma_now)));
        t.extend(destructure(used, &vec("gamma_held", 6), cst(&c.gamma_held)));
        t.extend(destructure(used, &vec("neg_kp", 6), negated(&c.kp)));
        let ku = format!("{vp}neg_ku{i}");
        if used.contains(&ku) {
            let (var, k) = (ident(&ku), cst(&c.ku));
            t.extend(quote!(let #var = -#k;));
        }
        t.extend(destructure(used, &vec("neg_kw2p", 6), negated(&c.kw2p)));
    }
    t
}

/// One step function of a variant and its op count.
fn step_fn(
    prep: &Prepared,
    which: Which,
    laws: &[&AxisLaw],
    ids: &[String],
    labels: &mut Vec<String>,
) -> Result<(TokenStream, usize)> {
    let n = laws.len();
    let (g, outs) = step_graph(prep, which, laws);
    let base = labels.len();
    labels.extend(g.labels().iter().map(|(_, t)| t.clone()));
    let Body {
        statements,
        outputs,
        ops,
    } = straight_line(&g, &bindings(&g), &outs, &[], base, None)?;
    let used = used_vars(&g, &outs);
    let xi_names: Vec<Vec<String>> = (0..n)
        .map(|i| (0..6).map(|k| format!("xi{i}_{k}")).collect())
        .collect();
    let rho_names: Vec<Vec<String>> = (0..n)
        .map(|i| (0..6).map(|k| format!("rho{i}_{k}")).collect())
        .collect();
    let mut read = read_gains(&used, which, ids);
    read.extend(destructure2(&used, &xi_names, quote!(self.xi)));
    read.extend(destructure2(&used, &rho_names, quote!(self.rho)));
    read.extend(destructure(&used, &names("u", n), quote!(self.u)));
    let delayed = laws.iter().any(|l| l.delay.is_some());
    if delayed {
        read.extend(destructure(&used, &names("u_held", n), quote!(self.u_held)));
    }
    let keep_held = if delayed {
        quote!(self.u_held = self.u;)
    } else {
        TokenStream::new()
    };
    read.extend(destructure(&used, &names("y", n), quote!(array(y))));
    read.extend(destructure(&used, &names("r", n), quote!(array(r))));
    let xi_out: Vec<TokenStream> = outputs[..6 * n]
        .chunks(6)
        .map(|c| quote!([#(#c),*]))
        .collect();
    let rho_out: Vec<TokenStream> = outputs[6 * n..12 * n]
        .chunks(6)
        .map(|c| quote!([#(#c),*]))
        .collect();
    let sat: Vec<TokenStream> = prep
        .axes
        .iter()
        .zip(&outputs[12 * n..])
        .map(|(a, u)| {
            if a.voltage_limit.is_finite() {
                let l = float_literal(a.voltage_limit)?;
                Ok(quote!(jointgen_runtime::saturate(#u, #l)))
            } else {
                Ok(quote!(#u))
            }
        })
        .collect::<Result<Vec<_>>>()?;
    let (fname, title) = match which {
        Which::Independent => (
            "step_independent",
            "control (56) with the PI observer (25) and the reference observer (55)",
        ),
        Which::Reverse => (
            "step_reverse_linearization",
            "reverse-linearization variant (Section 4.1)",
        ),
    };
    let fname = ident(fname);
    let d = doc(&format!(
        "One sampled step of the {title}; {ops} operations."
    ));
    Ok((
        quote! {
            #d
            fn #fname(&mut self, y: &SVector<f64, N>, r: &SVector<f64, N>) -> Result<SVector<f64, N>, Error> {
                #read
                #statements
                let xi = [#(#xi_out),*];
                let rho = [#(#rho_out),*];
                let u = [#(#sat),*];
                if !(all_finite(&u) && xi.iter().all(all_finite) && rho.iter().all(all_finite)) {
                    return Err(if y.iter().chain(r.iter()).all(|a| a.is_finite()) { Error::NonFiniteResult } else { Error::NonFiniteInput });
                }
                self.xi = xi;
                self.rho = rho;
                #keep_held
                self.u = u;
                Ok(vector(u))
            }
        },
        ops,
    ))
}

/// The reset of every axis: the static equilibrium per unit torque scaled
/// by the model's gravity torque (the variant's own where it differs).
fn reset_rows(prep: &Prepared, has_reverse: bool) -> Result<Vec<TokenStream>> {
    prep.axes
        .iter()
        .enumerate()
        .map(|(i, a)| {
            let lit = Literal::usize_unsuffixed(i);
            let pick = |law: &AxisLaw| -> Result<TokenStream> {
                let s = lit_array(&law.reset_per_torque)?;
                let su = float_literal(law.reset_u_per_torque)?;
                Ok(quote!((#s, #su)))
            };
            let ind = pick(&a.independent)?;
            let choose = match (&a.reverse, has_reverse) {
                (Some(l), true) => {
                    let rev = pick(l)?;
                    quote!(if reverse { #rev } else { #ind })
                }
                _ => ind,
            };
            Ok(quote! {
                {
                    let (per, per_u) = #choose;
                    let n_i = nq[#lit];
                    let q_i = q[#lit];
                    let mut xi = [0.0; 6];
                    for (x, p) in xi.iter_mut().zip(per) {
                        *x = p * n_i;
                    }
                    // positions: q^ = q, p^ = q + n / K (the n / K part is in `per`)
                    xi[0] += q_i;
                    xi[2] += q_i;
                    self.xi[#lit] = xi;
                    self.rho[#lit] = [r[#lit], 0.0, 0.0, 0.0, 0.0, 0.0];
                    self.u[#lit] = per_u * n_i;
                }
            })
        })
        .collect()
}

/// The per-axis controller: gain consts, the state struct, `reset`, `step`;
/// and the op count of one step of control (56).
/// `feedforward`: whether the module offers the `feedforward` function
/// (then the controller has its reference mode).
pub(super) fn controller_items(
    robot: &Robot,
    prep: &Prepared,
    labels: &mut Vec<String>,
    feedforward: bool,
) -> Result<(TokenStream, usize)> {
    let ids = joint_ids(robot);
    let mut step_ops = 0;
    let mut fns = Vec::new();
    let mut has_reverse = false;
    for which in [Which::Independent, Which::Reverse] {
        let laws: Option<Vec<&AxisLaw>> = prep.axes.iter().map(|a| which.law(a)).collect();
        let Some(laws) = laws else { continue };
        let (f, ops) = step_fn(prep, which, &laws, &ids, labels)?;
        match which {
            Which::Independent => step_ops = ops,
            Which::Reverse => has_reverse = true,
        }
        fns.push(f);
    }
    let mut items = gain_consts(prep, &ids, robot.design.independent.controller_domain)?;
    let rows = reset_rows(prep, has_reverse)?;
    let delayed = prep.axes.iter().any(|a| a.independent.delay.is_some());
    let lost = lost_cycle_fn(&ids, has_reverse, delayed);
    let stiffness = lit_array(&prep.axes.iter().map(|a| a.drive[0]).collect::<Vec<_>>())?;
    let mode = reference_mode(feedforward, delayed, &stiffness);
    items.extend(controller_struct(
        prep,
        has_reverse,
        delayed,
        &rows,
        &fns,
        &lost,
        &mode,
    )?);
    Ok((items, step_ops))
}

/// The struct, its `reset`, `step` and the trait impl.
fn controller_struct(
    prep: &Prepared,
    has_reverse: bool,
    delayed: bool,
    reset_rows: &[TokenStream],
    fns: &[TokenStream],
    lost_cycle: &TokenStream,
    mode: &ReferenceMode,
) -> Result<TokenStream> {
    let k_arr = lit_array(&prep.axes.iter().map(|a| a.drive[0]).collect::<Vec<_>>())?;
    let reverse_flag = if has_reverse {
        quote!(let reverse = self.variant == Variant::ReverseLinearization;)
    } else {
        TokenStream::new()
    };
    let rev_case = if has_reverse {
        quote!(Variant::ReverseLinearization => self.step_reverse_linearization(y, r),)
    } else {
        quote!(Variant::ReverseLinearization => Err(Error::NotOffered),)
    };
    let offered = if has_reverse {
        quote!(true)
    } else {
        quote!(false)
    };
    let (held_field, held_init, held_reset) = held_command(delayed);
    let ReferenceMode {
        field: mode_field,
        init: mode_init,
        reset: mode_reset,
        step_guard,
        set_applied,
        last_command,
        methods: mode_methods,
    } = mode;
    Ok(quote! {
            /// The per-axis sampled controller of Section 5 for every joint, fed only by the
            /// measurement: discrete current estimators (predict with the applied u, correct
            /// with the measurement of step k) and control (56) from the corrected estimates,
            /// saturated at the drives' voltage limits; the observers see the applied
            /// (saturated) u, so the disturbance estimate does not wind up.
            #[derive(Debug, Clone, PartialEq)]
            pub struct Controller {
                variant: Variant,
                xi: [[f64; 6]; N],
                rho: [[f64; 6]; N],
                u: [f64; N],
                #held_field
                #mode_field
            }

            impl Controller {
                /// Whether the reverse-linearization variant is offered for every axis.
                pub const REVERSE_LINEARIZATION_OFFERED: bool = #offered;

                /// A controller of `variant` at rest at the origin; call
                /// [`reset`](Self::reset) before the first step.
                pub const fn new(variant: Variant) -> Self {
                    Controller { variant, xi: [[0.0; 6]; N], rho: [[0.0; 6]; N], u: [0.0; N], #held_init #mode_init }
                }

                /// The estimates [q^, q'^, p^, p'^, m^, w1^] per axis.
                pub fn estimates(&self) -> [[f64; 6]; N] {
                    self.xi
                }

    #last_command

                #set_applied

                #lost_cycle

                /// Start at the nominal static equilibrium of the measured pose: link
                /// positions from `y` (motor-side joints: solved from p = q + K^-1 h(q, 0)
                /// by fixed-point iteration), w1^ = h(q, 0) the model's static torque,
                /// p^ = q + w1^ / K, m^ = w1^, u = m^ / G, and the reference observer at
                /// rest at `r`.
                ///
                /// # Errors
                /// [`Error::NonFiniteInput`] and the errors of [`gravity`].
                pub fn reset(&mut self, y: &SVector<f64, N>, r: &SVector<f64, N>) -> Result<(), Error> {
                    if !(y.iter().all(|a| a.is_finite()) && r.iter().all(|a| a.is_finite())) {
                        return Err(Error::NonFiniteInput);
                    }
                    let stiffness: [f64; N] = #k_arr;
                    #reverse_flag
                    let yv = array(y);
                    let mut q = yv;
                    let mut nq = array(&gravity(&vector(q))?);
                    for _ in 0..8 {
                        for ((qi, (&yi, &motor)), (&ni, &k)) in q
                            .iter_mut()
                            .zip(yv.iter().zip(MEASURED_MOTOR.iter()))
                            .zip(nq.iter().zip(stiffness.iter()))
                        {
                            if motor {
                                *qi = yi - ni / k;
                            }
                        }
                        nq = array(&gravity(&vector(q))?);
                    }
                    let r = array(r);
                    #(#reset_rows)*
                    #held_reset
                    #mode_reset
                    Ok(())
                }

                /// One control period: the measurement y(k) (q or p per joint) and the
                /// reference position r(k) in, the applied command u(k) out.
                ///
                /// # Errors
                /// [`Error::NonFiniteInput`] for NaN or infinite inputs,
                /// [`Error::NonFiniteResult`] when the estimates overflow; the state is
                /// left unchanged then.
                pub fn step(&mut self, y: &SVector<f64, N>, r: &SVector<f64, N>) -> Result<SVector<f64, N>, Error> {
                    #step_guard
                    self.step_variant(y, r)
                }

                fn step_variant(&mut self, y: &SVector<f64, N>, r: &SVector<f64, N>) -> Result<SVector<f64, N>, Error> {
                    match self.variant {
                        Variant::Independent => self.step_independent(y, r),
                        #rev_case
                    }
                }

                #mode_methods

                #(#fns)*
            }

        })
}
