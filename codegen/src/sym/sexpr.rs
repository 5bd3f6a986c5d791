//! S-expression printing and parsing, so graph tests are one line each:
//! `(+ x (* 2 y))`. Parsing goes through [`Graph::insert`], so folding
//! applies: parsing `(+ x 0)` gives the node of `x`. Printing expands the DAG
//! into a tree (fine for tests, exponential for big graphs: not for output).

use std::fmt::Write;

use super::graph::{Graph, Id, Node};

/// A malformed s-expression.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("s-expression: {0}")]
pub struct ParseError(pub String);

/// Shortest text of a constant: integers without a fractional part.
fn number(x: f64) -> String {
    if x == x.trunc() && x.abs() < 1e15 {
        format!("{}", x as i64)
    } else {
        format!("{x:?}")
    }
}

impl Graph {
    /// `id` as an s-expression.
    pub fn to_sexpr(&self, id: Id) -> String {
        let mut s = String::new();
        self.write_sexpr(id, &mut s);
        s
    }

    fn write_sexpr(&self, id: Id, out: &mut String) {
        let (op, args): (&str, Vec<Id>) = match self.node(id) {
            Node::Const(c) => {
                out.push_str(&number(c.get()));
                return;
            }
            Node::Var(k) => {
                out.push_str(self.var_name(k));
                return;
            }
            Node::Add(a, b) => ("+", vec![a, b]),
            Node::Sub(a, b) => ("-", vec![a, b]),
            Node::Mul(a, b) => ("*", vec![a, b]),
            Node::Div(a, b) => ("/", vec![a, b]),
            Node::Neg(a) => ("neg", vec![a]),
            Node::Sin(a) => ("sin", vec![a]),
            Node::Cos(a) => ("cos", vec![a]),
            Node::Tanh(a) => ("tanh", vec![a]),
            Node::Sqrt(a) => ("sqrt", vec![a]),
        };
        let _ = write!(out, "({op}");
        for a in args {
            out.push(' ');
            self.write_sexpr(a, out);
        }
        out.push(')');
    }

    /// Parse an s-expression; unknown names become variables.
    pub fn parse_sexpr(&mut self, text: &str) -> Result<Id, ParseError> {
        let tokens = tokenize(text);
        let mut pos = 0;
        let id = self.parse_tokens(&tokens, &mut pos)?;
        if pos != tokens.len() {
            return Err(ParseError(format!("trailing input after token {pos}")));
        }
        Ok(id)
    }

    fn parse_tokens(&mut self, t: &[String], pos: &mut usize) -> Result<Id, ParseError> {
        let tok = t
            .get(*pos)
            .ok_or_else(|| ParseError("unexpected end".into()))?
            .clone();
        *pos += 1;
        if tok == ")" {
            return Err(ParseError("unexpected `)`".into()));
        }
        if tok != "(" {
            if let Ok(x) = tok.parse::<f64>() {
                return self
                    .try_constant(x)
                    .ok_or_else(|| ParseError(format!("non-finite constant `{tok}`")));
            }
            return Ok(self.var(&tok));
        }
        let op = t
            .get(*pos)
            .ok_or_else(|| ParseError("missing operator".into()))?
            .clone();
        *pos += 1;
        let mut args = Vec::new();
        while t.get(*pos).map(String::as_str) != Some(")") {
            if *pos >= t.len() {
                return Err(ParseError("missing `)`".into()));
            }
            args.push(self.parse_tokens(t, pos)?);
        }
        *pos += 1;
        let arity = |n: usize| {
            if args.len() == n {
                Ok(())
            } else {
                Err(ParseError(format!(
                    "`{op}` takes {n} operands, found {}",
                    args.len()
                )))
            }
        };
        Ok(match op.as_str() {
            "+" | "*" => {
                if args.is_empty() {
                    return Err(ParseError(format!("`{op}` needs operands")));
                }
                let mut acc = args[0];
                for &a in &args[1..] {
                    acc = if op == "+" {
                        self.add(acc, a)
                    } else {
                        self.mul(acc, a)
                    };
                }
                acc
            }
            "-" => {
                arity(2)?;
                self.sub(args[0], args[1])
            }
            "/" => {
                arity(2)?;
                self.div(args[0], args[1])
            }
            "neg" => {
                arity(1)?;
                self.neg(args[0])
            }
            "sin" => {
                arity(1)?;
                self.sin(args[0])
            }
            "cos" => {
                arity(1)?;
                self.cos(args[0])
            }
            "tanh" => {
                arity(1)?;
                self.tanh(args[0])
            }
            "sqrt" => {
                arity(1)?;
                self.sqrt(args[0])
            }
            other => return Err(ParseError(format!("unknown operator `{other}`"))),
        })
    }
}

fn tokenize(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    for ch in text.chars() {
        match ch {
            '(' | ')' => {
                if !cur.is_empty() {
                    out.push(std::mem::take(&mut cur));
                }
                out.push(ch.to_string());
            }
            c if c.is_whitespace() => {
                if !cur.is_empty() {
                    out.push(std::mem::take(&mut cur));
                }
            }
            c => cur.push(c),
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}
