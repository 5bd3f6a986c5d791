//! Single precision: the f32 module is the f64 module's tokens with the
//! scalar changed (`f64` -> `f32`, every float literal rounded to its
//! nearest f32 and written in shortest round-trip form, `libm::sin` ->
//! `libm::sinf` and so on; the runtime's helpers are generic, the API types
//! come from `jointgen_runtime::single`), and the measurement that decides
//! which functions it offers: each function's straight-line
//! [`Program`] is run in f32 and in f64 at a fixed pool of states and the
//! worst normwise relative difference of its outputs is compared with
//! [`F32_FIT_TOLERANCE`].

use proc_macro2::{Group, Literal, TokenStream, TokenTree};

use super::code::{Fun, Instr, Operand, Program, Value, f32_literal};
use super::names::ident;
use crate::error::Result;
use std::collections::HashMap;

use crate::dynamics::ExactLinearization;
use crate::robot::Robot;
use crate::sym::{Graph, Id, Tape};

/// A function is offered in f32 where its outputs at the pool of states
/// differ from f64 by at most this ([`f32_error`]: per output, the largest
/// difference over the pool relative to its largest magnitude): 1e-4 is
/// ~1000 units in the last place of f32 (2^-24 ~ 6e-8), the loss a
/// straight-line program of thousands of well-conditioned operations
/// stays well inside, and 10x below the 0.1 % at which a torque or
/// command error is comparable to the drive data's own uncertainty
/// (+-10 %, two orders of magnitude further).
pub const F32_FIT_TOLERANCE: f64 = 1e-4;

/// Whether an f32 module offers `function`, whose measured error is
/// `error` ([`f32_error`]): within [`F32_FIT_TOLERANCE`], and `gravity`
/// always (the controller's reset needs it; a sum of products without
/// cancellation to speak of). The Rust and the C emitter both ask here.
pub fn offered_in_f32(function: &str, error: f64) -> bool {
    error <= F32_FIT_TOLERANCE || function == "gravity"
}

/// A part whose largest magnitude is below this fraction of the
/// function's largest part is zero up to f64 rounding (see [`f32_error`]).
pub const ZERO_PART: f64 = 1e-12;

/// States of each group of the measurement pool ([`pool`]).
pub const F32_POOL: usize = 64;

/// The trajectory group's moves: their duration (s) ...
const MOVE_TIME: f64 = 1.5;
/// ... and the instants sampled in each ([`F32_POOL`] / this moves).
const MOVE_SAMPLES: usize = 16;

/// The f32 form of emitted tokens (see the module docs). A float literal
/// that is not finite in f32 is an error.
pub fn to_f32(tokens: TokenStream) -> Result<TokenStream> {
    let trees: Vec<TokenTree> = tokens.into_iter().collect();
    let mut out = Vec::with_capacity(trees.len());
    for (k, t) in trees.iter().enumerate() {
        out.push(match t {
            TokenTree::Group(g) => {
                let mut ng = Group::new(g.delimiter(), to_f32(g.stream())?);
                ng.set_span(g.span());
                TokenTree::Group(ng)
            }
            TokenTree::Ident(i) => {
                let name = i.to_string();
                // `libm :: NAME`: the tokens before are `libm`, `:`, `:`
                let after_libm = k >= 3
                    && matches!(&trees[k - 1], TokenTree::Punct(p) if p.as_char() == ':')
                    && matches!(&trees[k - 2], TokenTree::Punct(p) if p.as_char() == ':')
                    && matches!(&trees[k - 3], TokenTree::Ident(l) if *l == "libm");
                if name == "f64" {
                    TokenTree::Ident(ident("f32"))
                } else if after_libm {
                    TokenTree::Ident(ident(&format!("{name}f")))
                } else {
                    t.clone()
                }
            }
            TokenTree::Literal(l) => match float_value(l) {
                Some(x) => TokenTree::Literal(f32_literal(x)?),
                None => t.clone(),
            },
            TokenTree::Punct(_) => t.clone(),
        });
    }
    Ok(out.into_iter().collect())
}

/// The value of a float literal token (`1.5`, `1e-9`), `None` for any
/// other literal (integers, strings).
fn float_value(l: &Literal) -> Option<f64> {
    let text = l.to_string();
    if !text.starts_with(|c: char| c.is_ascii_digit()) {
        return None;
    }
    if !(text.contains('.') || text.contains('e') || text.contains('E')) {
        return None;
    }
    text.parse::<f64>().ok()
}

/// A scalar the interpreter runs in.
trait Scalar: Copy {
    fn from_f64(x: f64) -> Self;
    fn to_f64(self) -> f64;
    fn add(self, b: Self) -> Self;
    fn sub(self, b: Self) -> Self;
    fn mul(self, b: Self) -> Self;
    fn div(self, b: Self) -> Self;
    fn neg(self) -> Self;
    fn call(self, f: Fun) -> Self;
}

impl Scalar for f64 {
    fn from_f64(x: f64) -> Self {
        x
    }
    fn to_f64(self) -> f64 {
        self
    }
    fn add(self, b: Self) -> Self {
        self + b
    }
    fn sub(self, b: Self) -> Self {
        self - b
    }
    fn mul(self, b: Self) -> Self {
        self * b
    }
    fn div(self, b: Self) -> Self {
        self / b
    }
    fn neg(self) -> Self {
        -self
    }
    fn call(self, f: Fun) -> Self {
        match f {
            Fun::Sin => libm::sin(self),
            Fun::Cos => libm::cos(self),
            Fun::Tanh => libm::tanh(self),
            Fun::Sqrt => libm::sqrt(self),
        }
    }
}

impl Scalar for f32 {
    #[allow(clippy::cast_possible_truncation)]
    fn from_f64(x: f64) -> Self {
        x as f32
    }
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    fn add(self, b: Self) -> Self {
        self + b
    }
    fn sub(self, b: Self) -> Self {
        self - b
    }
    fn mul(self, b: Self) -> Self {
        self * b
    }
    fn div(self, b: Self) -> Self {
        self / b
    }
    fn neg(self) -> Self {
        -self
    }
    fn call(self, f: Fun) -> Self {
        match f {
            Fun::Sin => libm::sinf(self),
            Fun::Cos => libm::cosf(self),
            Fun::Tanh => libm::tanhf(self),
            Fun::Sqrt => libm::sqrtf(self),
        }
    }
}

/// The outputs of `program` with variable values `vars` (by variable
/// index) in scalar `S` (fused products as a multiply and an add, as the
/// portable build runs them); `None` where a guard fails.
fn run<S: Scalar>(program: &Program, vars: &[f64]) -> Option<Vec<f64>> {
    let mut t: Vec<S> = vec![S::from_f64(0.0); program.temps];
    let get = |t: &[S], o: Operand| -> S {
        match o {
            Operand::Temp(k) => t.get(k).copied().unwrap_or(S::from_f64(f64::NAN)),
            Operand::Const(x) => S::from_f64(x),
            Operand::Var(v) => S::from_f64(vars.get(v as usize).copied().unwrap_or(f64::NAN)),
        }
    };
    for instr in &program.instrs {
        match *instr {
            Instr::Phase(_) => {}
            Instr::SinCos { sin, cos, arg } => {
                let a = get(&t, arg);
                t[sin] = a.call(Fun::Sin);
                t[cos] = a.call(Fun::Cos);
            }
            Instr::Let { temp, value } => {
                let o = |x| get(&t, x);
                t[temp] = match value {
                    Value::Add(a, b) => o(a).add(o(b)),
                    Value::Sub(a, b) => o(a).sub(o(b)),
                    Value::Mul(a, b) => o(a).mul(o(b)),
                    Value::Div(a, b) => o(a).div(o(b)),
                    Value::Neg(a) => o(a).neg(),
                    Value::Call(f, a) => o(a).call(f),
                    Value::MulAdd(x, y, c) => o(x).mul(o(y)).add(o(c)),
                    Value::NegMulAdd(x, y, c) => o(c).sub(o(x).mul(o(y))),
                    Value::MulSub(x, y, c) => o(x).mul(o(y)).sub(o(c)),
                };
            }
            Instr::Guard { pivot, scale, .. } => {
                let (p, s) = (get(&t, pivot).to_f64(), get(&t, scale).to_f64());
                if p <= crate::dynamics::workspace::PIVOT_TOLERANCE * s {
                    return None;
                }
            }
        }
    }
    Some(
        program
            .outputs
            .iter()
            .map(|&o| get(&t, o).to_f64())
            .collect(),
    )
}

/// Entries smaller than this fraction of their part's largest are judged
/// at this fraction of it (see [`f32_error`]).
pub const F32_SCALE_FLOOR: f64 = 1e-2;

/// How far `program` run in f32 is from f64 over the states of `pool`
/// (each a value per variable index). The outputs come in parts (`parts`:
/// their lengths, e.g. n for a vector, n^2 for a matrix); for each output,
/// the largest difference over the pool relative to its own largest
/// magnitude over the pool, floored at [`F32_SCALE_FLOOR`] times its
/// part's largest; the worst output. Per output rather than per call, so
/// that a wrist's a6 is judged at its own scale beside a shoulder's; the
/// floor keeps an entry that is zero up to rounding (a torque about a
/// vertical axis) from being judged at the scale of its rounding noise, and a
/// whole part that is zero up to rounding ([`ZERO_PART`]) is judged at the
/// function's largest part's scale.
/// Calls where f64 fails a guard or gives a non-finite result are
/// skipped; an f32 call that fails where f64 succeeds counts as infinite.
pub fn f32_error(program: &Program, pool: &[Vec<f64>], parts: &[usize]) -> f64 {
    let k = program.outputs.len();
    let (mut diff, mut scale) = (vec![0.0f64; k], vec![0.0f64; k]);
    for vars in pool {
        let Some(y64) = run::<f64>(program, vars) else {
            continue;
        };
        if !y64.iter().all(|y| y.is_finite()) {
            continue;
        }
        let Some(y32) = run::<f32>(program, vars) else {
            return f64::INFINITY;
        };
        for (j, (a, b)) in y32.iter().zip(&y64).enumerate() {
            let d = (a - b).abs();
            diff[j] = diff[j].max(if d.is_nan() { f64::INFINITY } else { d });
            scale[j] = scale[j].max(b.abs());
        }
    }
    let mut bounds = Vec::new();
    let mut at = 0;
    for &len in parts
        .iter()
        .chain(std::iter::once(&k.saturating_sub(parts.iter().sum())))
    {
        let end = (at + len).min(k);
        bounds.push((at, end));
        at = end;
    }
    let part_scale = |&(a, b): &(usize, usize)| scale[a..b].iter().fold(0.0f64, |m, &x| m.max(x));
    let function_scale = bounds.iter().map(part_scale).fold(0.0f64, f64::max);
    let mut worst = 0.0f64;
    for range in &bounds {
        // a part that is zero up to f64 rounding beside the function's
        // other parts (h of an arm whose joints gravity cannot load and
        // whose Coriolis terms cancel) is judged at the largest part's scale
        let own = part_scale(range);
        let part = if own < ZERO_PART * function_scale {
            function_scale
        } else {
            own
        };
        for j in range.0..range.1 {
            let s = scale[j].max(F32_SCALE_FLOOR * part);
            worst = worst.max(if s > 0.0 { diff[j] / s } else { diff[j] });
        }
    }
    worst
}

/// The flat-output map of the exact-linearization graph, for the
/// trajectory states of [`pool`]: the graph's M(q), h(q, q'), q'''(x) and
/// q''''(x) outputs and each joint's K and J.
pub struct FlatMap<'a> {
    /// M(q), row-major (n^2 outputs).
    pub mass: Vec<Id>,
    /// h(q, q').
    pub bias: &'a [Id],
    /// q'''(x).
    pub q3: &'a [Id],
    /// q''''(x).
    pub q4: &'a [Id],
    /// K per joint.
    pub stiffness: Vec<f64>,
    /// J per joint.
    pub motor_inertia: Vec<f64>,
}

/// The [`FlatMap`] of `robot`'s exact-linearization graph `el`.
pub fn flat_map<'a>(robot: &Robot, el: &'a ExactLinearization) -> FlatMap<'a> {
    FlatMap {
        mass: el.mass_matrix.iter().flatten().copied().collect(),
        bias: &el.bias,
        q3: &el.q3,
        q4: &el.q4,
        stiffness: robot.joints.iter().map(|j| j.drive.stiffness).collect(),
        motor_inertia: robot.joints.iter().map(|j| j.drive.motor_inertia).collect(),
    }
}

/// The measurement pool for a graph of the exact-linearization model,
/// values by variable index of `graph` (names q0, qd0, p0, pd0, m0, v0,
/// r0_0 .. r5_0), from the anchor's LCG, in two groups of [`F32_POOL`]:
///
/// - the anchor's distribution (docs/firmware.md: per joint q ~ U(-1.5,
///   1.5), q' ~ U(-1, 1), p = q + U(-0.01, 0.01), p' ~ U(-1, 1), m ~
///   U(-10, 10), v ~ U(-5, 5));
/// - with `flat`, **trajectory states**: the state of a smooth motion with
///   q ~ U(-1.5, 1.5) and q', q'', q''', q'''' ~ U(-1, 1), mapped to x by
///   the model itself: `p = q + K^-1 (M q'' + h)`, then p' and m from
///   q''' and q'''' (q''' is affine in p' with slope M^-1 K, q'''' in m
///   with slope M^-1 K J^-1, so each is one evaluation at p' = q', m = 0
///   and a product with M). The anchor's deflections of 0.01 rad make a4
///   .. a6 of a light link behind a stiff drive (kinova's wrist) so large
///   that f32 looks fit there, while along a real motion they are small
///   differences of large terms.
///
/// Both groups have v ~ U(-5, 5) and the reference r = q + U(-0.01, 0.01)
/// with derivatives ~ U(-1, 1). The groups are judged apart
/// ([`pool_error`]): each output's scale is its largest magnitude within
/// its group.
pub fn pool(graph: &Graph, n: usize, flat: Option<&FlatMap<'_>>) -> Vec<Vec<Vec<f64>>> {
    let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut draw = |lo: f64, hi: f64| {
        s = s
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        #[allow(clippy::cast_precision_loss)]
        let r = (s >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0);
        lo + (hi - lo) * r
    };
    let index = |named: &HashMap<String, f64>| -> Vec<f64> {
        (0..graph.var_count() as u32)
            .map(|v| named.get(graph.var_name(v)).copied().unwrap_or(f64::NAN))
            .collect()
    };
    let mut anchor = Vec::with_capacity(F32_POOL);
    for _ in 0..F32_POOL {
        let mut named = HashMap::new();
        for i in 0..n {
            let q = draw(-1.5, 1.5);
            named.insert(format!("q{i}"), q);
            named.insert(format!("qd{i}"), draw(-1.0, 1.0));
            named.insert(format!("p{i}"), q + draw(-0.01, 0.01));
            named.insert(format!("pd{i}"), draw(-1.0, 1.0));
            named.insert(format!("m{i}"), draw(-10.0, 10.0));
            named.insert(format!("v{i}"), draw(-5.0, 5.0));
            named.insert(format!("r0_{i}"), q + draw(-0.01, 0.01));
            for d in 1..6 {
                named.insert(format!("r{d}_{i}"), draw(-1.0, 1.0));
            }
        }
        anchor.push(index(&named));
    }
    let Some(f) = flat.filter(|f| {
        f.mass.len() == n * n
            && [f.bias.len(), f.q3.len(), f.q4.len(), f.stiffness.len()] == [n; 4]
            && f.motor_inertia.len() == n
    }) else {
        return vec![anchor];
    };
    let mh = Tape::new(graph, &[f.mass.as_slice(), f.bias].concat());
    let (q3, q4) = (Tape::new(graph, f.q3), Tape::new(graph, f.q4));
    // M y for a row-major M
    let mul = |m: &[f64], y: &[f64]| -> Vec<f64> {
        (0..n)
            .map(|i| (0..n).map(|j| m[i * n + j] * y[j]).sum())
            .collect()
    };
    // rest-to-rest moves with the C^4 smoothstep s(t) = 126 t^5 - 420 t^6
    // + 540 t^7 - 315 t^8 + 70 t^9 over MOVE_TIME, sampled at
    // MOVE_SAMPLES instants each: derivatives of realistic size and
    // consistent with each other, as along a shipped scenario
    const SMOOTHSTEP: [f64; 10] = [0.0, 0.0, 0.0, 0.0, 0.0, 126.0, -420.0, 540.0, -315.0, 70.0];
    let derivative = |k: usize, t: f64| -> f64 {
        // d^k/dt^k of the smoothstep at t
        let mut sum = 0.0;
        for (e, &c) in SMOOTHSTEP.iter().enumerate() {
            if e >= k && c != 0.0 {
                let falling: f64 = (0..k).map(|j| (e - j) as f64).product();
                #[allow(clippy::cast_possible_truncation, clippy::cast_possible_wrap)]
                let power = t.powi((e - k) as i32);
                sum += c * falling * power;
            }
        }
        sum
    };
    let moves = F32_POOL / MOVE_SAMPLES;
    let mut trajectory = Vec::with_capacity(F32_POOL);
    for _ in 0..moves {
        let start: Vec<f64> = (0..n).map(|_| draw(-1.5, 1.5)).collect();
        let travel: Vec<f64> = (0..n).map(|_| draw(-0.8, 0.8)).collect();
        for sample in 0..MOVE_SAMPLES {
            #[allow(clippy::cast_precision_loss)]
            let t = (sample as f64 + 0.5) / MOVE_SAMPLES as f64;
            let mut named = HashMap::new();
            let (mut q, mut qd) = (vec![0.0; n], vec![0.0; n]);
            let (mut qdd, mut want3, mut want4) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            for i in 0..n {
                let d = |k: usize| travel[i] * derivative(k, t) / MOVE_TIME.powi(k as i32);
                q[i] = start[i] + d(0);
                qd[i] = d(1);
                qdd[i] = d(2);
                want3[i] = d(3);
                want4[i] = d(4);
                named.insert(format!("q{i}"), q[i]);
                named.insert(format!("qd{i}"), qd[i]);
                named.insert(format!("v{i}"), d(5));
                named.insert(format!("r0_{i}"), q[i] + draw(-0.01, 0.01));
                for k in 1..6 {
                    named.insert(format!("r{k}_{i}"), d(k));
                }
                // the steps below replace these
                named.insert(format!("p{i}"), q[i]);
                named.insert(format!("pd{i}"), qd[i]);
                named.insert(format!("m{i}"), 0.0);
            }
            // p from q'' (M and h depend on q and q' only)
            let out = mh.eval(&index(&named));
            let (m, h) = out.split_at(n * n);
            let tau = mul(m, &qdd);
            for i in 0..n {
                named.insert(format!("p{i}"), q[i] + (tau[i] + h[i]) / f.stiffness[i]);
            }
            // p' from q''': q''' = q'''|_(p' = q') + M^-1 K (p' - q')
            let base = q3.eval(&index(&named));
            let d3: Vec<f64> = want3.iter().zip(&base).map(|(w, b)| w - b).collect();
            let md = mul(m, &d3);
            for i in 0..n {
                named.insert(format!("pd{i}"), qd[i] + md[i] / f.stiffness[i]);
            }
            // m from q'''': q'''' = q''''|_(m = 0) + M^-1 K J^-1 m
            let base = q4.eval(&index(&named));
            let d4: Vec<f64> = want4.iter().zip(&base).map(|(w, b)| w - b).collect();
            let md = mul(m, &d4);
            for (i, mdi) in md.iter().enumerate() {
                named.insert(format!("m{i}"), f.motor_inertia[i] * mdi / f.stiffness[i]);
            }
            trajectory.push(index(&named));
        }
    }
    vec![anchor, trajectory]
}

/// [`f32_error`] of `program` over each group of states of a [`pool`],
/// the worst group.
pub fn pool_error(program: &Program, pool: &[Vec<Vec<f64>>], parts: &[usize]) -> f64 {
    pool.iter()
        .map(|group| f32_error(program, group, parts))
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use quote::quote;

    #[test]
    fn scalars_literals_and_libm_calls_become_f32() -> Result<()> {
        let t = to_f32(quote!(let a: f64 = libm::sin(0.1) * 2.5e-3 + x[3]; let s = "1.5";))?;
        let text = t.to_string();
        assert!(text.contains("f32"), "{text}");
        assert!(text.contains("libm :: sinf"), "{text}");
        assert!(text.contains("x [3]"), "{text}");
        assert!(text.contains("\"1.5\""), "{text}");
        assert!(!text.contains("f64"), "{text}");
        assert!(to_f32(quote!(1e300)).is_err());
        Ok(())
    }

    #[test]
    fn the_interpreter_sees_f32_cancellation() {
        // (1 + 1e-9) - 1 is 1e-9 in f64 and 0 in f32: relative error 1
        let mut g = Graph::new();
        let x = g.var("x");
        let one = g.constant(1.0);
        let y = g.add(x, one);
        let z = g.sub(y, one);
        let p = crate::emit::code::program(&g, &[z], &[], 0);
        let p = p.ok();
        let e = p.map(|p| f32_error(&p, &[vec![1e-9]], &[1]));
        assert!(e.is_some_and(|e| (e - 1.0).abs() < 1e-12), "{e:?}");
    }
}
