//! A [`Program`] written as C99: one `const` declaration per instruction,
//! sin and cos of a sincos pair by the module's `jg_sincos` (f64; f32: two
//! `<math.h>` calls, which gcc merges into one `sincosf` where the C
//! library has it), products fused in the program as
//! `x * y + c` (contracted to an FMA where the compiler is allowed to:
//! gnu mode with `-march=native`, never under `-std=c99`), guards as an
//! early `return`.

use std::fmt::Write;

use crate::emit::code::{Fun, Instr, Operand, Program, Value};
use crate::error::{Error, Result};

use super::Float;
use super::names::c_comment;

/// The C statements of `program` (indented by four spaces) and one
/// expression per output. `binding(v)` is the expression reading graph
/// variable v; `labels[k]` the text of phase k; `singular` the return
/// statement's value for a singular mass matrix.
pub(super) fn c_body(
    program: &Program,
    binding: &dyn Fn(u32) -> Option<String>,
    labels: &[String],
    singular: &str,
    float: Float,
) -> Result<(String, Vec<String>)> {
    let ty = float.c_type();
    let operand = |o: Operand| -> Result<String> {
        Ok(match o {
            Operand::Temp(k) => format!("t{k}"),
            Operand::Const(x) => c_literal(x, float)?,
            Operand::Var(v) => binding(v)
                .ok_or_else(|| Error::Internal(format!("C backend: unbound variable {v}")))?,
        })
    };
    let mut out = String::new();
    for instr in &program.instrs {
        match *instr {
            Instr::Phase(k) => {
                let text = labels.get(k).map_or("", String::as_str);
                let _ = writeln!(out, "    /* {} */", c_comment(text));
            }
            Instr::SinCos { sin, cos, arg } => {
                let a = operand(arg)?;
                match float {
                    // the module's own sincos (one reduction, inlined)
                    Float::F64 => {
                        let _ = writeln!(out, "    {ty} t{sin}, t{cos};");
                        let _ = writeln!(out, "    jg_sincos({a}, &t{sin}, &t{cos});");
                    }
                    Float::F32 => {
                        let (s, c) = (float.call("sin"), float.call("cos"));
                        let _ = writeln!(out, "    const {ty} t{sin} = {s}({a});");
                        let _ = writeln!(out, "    const {ty} t{cos} = {c}({a});");
                    }
                }
            }
            Instr::Let { temp, value } => {
                let v = c_value(value, &operand, float)?;
                let _ = writeln!(out, "    const {ty} t{temp} = {v};");
            }
            Instr::Guard {
                pivot,
                scale,
                joint,
            } => {
                let (p, s) = (operand(pivot)?, operand(scale)?);
                let _ = writeln!(
                    out,
                    "    if ({p} <= PIVOT_TOLERANCE * {s}) return {singular}; /* joint {joint} */"
                );
            }
        }
    }
    let outputs = program
        .outputs
        .iter()
        .map(|&o| operand(o))
        .collect::<Result<Vec<_>>>()?;
    Ok((out, outputs))
}

fn c_value(
    value: Value,
    operand: &dyn Fn(Operand) -> Result<String>,
    float: Float,
) -> Result<String> {
    let o = |x: Operand| operand(x);
    Ok(match value {
        Value::Add(a, b) => format!("{} + {}", o(a)?, o(b)?),
        Value::Sub(a, b) => format!("{} - {}", o(a)?, o(b)?),
        Value::Mul(a, b) => format!("{} * {}", o(a)?, o(b)?),
        Value::Div(a, b) => format!("{} / {}", o(a)?, o(b)?),
        Value::Neg(a) => format!("-{}", o(a)?),
        Value::Call(f, a) => {
            let name = match f {
                Fun::Sin => "sin",
                Fun::Cos => "cos",
                Fun::Tanh => "tanh",
                Fun::Sqrt => "sqrt",
            };
            format!("{}({})", float.call(name), o(a)?)
        }
        Value::MulAdd(x, y, c) => format!("{} * {} + {}", o(x)?, o(y)?, o(c)?),
        Value::NegMulAdd(x, y, c) => format!("{} - {} * {}", o(c)?, o(x)?, o(y)?),
        Value::MulSub(x, y, c) => format!("{} * {} - {}", o(x)?, o(y)?, o(c)?),
    })
}

/// A finite constant as a C literal of the float type: shortest
/// round-trip digits of the value in that type (`f` suffix for float),
/// negative values in parentheses (so `t - (-2.5)` never reads `--`).
/// A constant that is not finite in the type is a generator error.
pub(super) fn c_literal(x: f64, float: Float) -> Result<String> {
    let text = match float {
        Float::F64 => {
            if !x.is_finite() {
                return Err(Error::Internal(format!("non-finite constant {x}")));
            }
            format!("{:?}", x.abs())
        }
        Float::F32 => {
            #[allow(clippy::cast_possible_truncation)]
            let y = x as f32;
            if !y.is_finite() {
                return Err(Error::Internal(format!(
                    "constant {x} is not finite in single precision"
                )));
            }
            let t = format!("{:?}", y.abs());
            format!("{t}f")
        }
    };
    // `{:?}` writes `1e-10` and `100.0`: both C literals; an integer-looking
    // text cannot occur (Debug of a float always has `.` or `e`)
    Ok(if x.is_sign_negative() && x != 0.0 {
        format!("(-{text})")
    } else {
        text
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn literals_are_c_floats() {
        assert_eq!(c_literal(0.1, Float::F64).ok().as_deref(), Some("0.1"));
        assert_eq!(c_literal(-2.5, Float::F64).ok().as_deref(), Some("(-2.5)"));
        assert_eq!(c_literal(1e-10, Float::F64).ok().as_deref(), Some("1e-10"));
        assert_eq!(c_literal(0.1, Float::F32).ok().as_deref(), Some("0.1f"));
        assert_eq!(c_literal(100.0, Float::F32).ok().as_deref(), Some("100.0f"));
        assert!(c_literal(1e300, Float::F32).is_err());
        assert!(c_literal(f64::NAN, Float::F64).is_err());
    }
}
