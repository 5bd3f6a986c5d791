//! Typed access to a parsed TOML document with located diagnostics: each
//! accessor checks the type (and finiteness, for numbers), reports what is
//! wrong at the value's line:column and returns `None`, so a reader can
//! collect every problem in one pass. Unknown keys get a did-you-mean.
//!
//! This knows nothing about robots; the description schema is in
//! [`super::toml_format`] and [`super::settings`].

use std::ops::Range;

use toml::Spanned;
use toml::de::{DeTable, DeValue};

use super::model::{Origin, Vec3};
use super::source::Source;
use super::tree::Loc;
use crate::diagnostic::Diagnostic;

/// A TOML value with its span.
pub(crate) type Value<'i> = Spanned<DeValue<'i>>;

/// `prefix.key`, or `key` at the top level.
pub(crate) fn join(prefix: &str, key: &str) -> String {
    if prefix.is_empty() {
        key.to_owned()
    } else {
        format!("{prefix}.{key}")
    }
}

/// The closest candidate to a misspelt word, if it is close enough to be a
/// plausible typo (Damerau-Levenshtein distance at most a third of the
/// length, at least 1).
pub(crate) fn suggest<'a>(
    word: &str,
    candidates: impl IntoIterator<Item = &'a str>,
) -> Option<&'a str> {
    const MAX_LEN: usize = 256;
    let n = word.chars().count();
    let limit = (n / 3).max(1);
    let candidates: Vec<&str> = candidates.into_iter().take(MAX_CANDIDATES + 1).collect();
    if candidates.len() > MAX_CANDIDATES || word.len() > MAX_LEN {
        return None; // pathological input: no suggestion rather than quadratic work
    }
    candidates
        .into_iter()
        .filter(|c| c.len() <= MAX_LEN && c.chars().count().abs_diff(n) <= limit)
        .map(|c| (strsim::damerau_levenshtein(word, c), c))
        .filter(|&(d, _)| d <= limit)
        .min_by_key(|&(d, _)| d)
        .map(|(_, c)| c)
}

/// Most names a did-you-mean compares with.
const MAX_CANDIDATES: usize = 1000;

/// `" (did you mean `x`?)"` or nothing.
pub(crate) fn did_you_mean<'a>(
    word: &str,
    candidates: impl IntoIterator<Item = &'a str>,
) -> String {
    match suggest(word, candidates) {
        Some(c) => format!(" (did you mean `{c}`?)"),
        None => String::new(),
    }
}

/// Shortest round-trip form of a number for messages (`nan` and `inf` as
/// TOML writes them).
pub(crate) fn num(x: f64) -> String {
    if x.is_nan() {
        "nan".to_owned()
    } else if x.is_finite() && x != 0.0 && !(1e-9..1e16).contains(&x.abs()) {
        // `{x}` writes -1e300 as 301 digits; `{x:e}` is the same shortest
        // round-trip digits with an exponent
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// A computed number for messages, to 10 significant digits (so rounding
/// noise such as 0.06199999999999999 reads 0.062).
pub(crate) fn approx(x: f64) -> String {
    let rounded: f64 = format!("{x:.9e}").parse().unwrap_or(x);
    num(rounded)
}

/// `[a, b, c]` for messages.
pub(crate) fn nums(xs: &[f64]) -> String {
    let parts: Vec<String> = xs.iter().map(|&x| num(x)).collect();
    format!("[{}]", parts.join(", "))
}

/// Reads values of one TOML document, collecting diagnostics.
pub(crate) struct Reader<'s> {
    pub src: &'s Source,
    pub diags: Vec<Diagnostic>,
}

impl<'s> Reader<'s> {
    pub fn new(src: &'s Source) -> Self {
        Reader {
            src,
            diags: Vec::new(),
        }
    }

    /// The place of a span.
    pub fn loc(&self, span: &Range<usize>) -> Loc {
        Loc {
            file: self.src.file.clone(),
            position: Some(self.src.position(span.start)),
        }
    }

    /// The origin of a setting (dotted field path, position of the value).
    pub fn origin(&self, field: &str, span: &Range<usize>) -> Origin {
        Origin {
            file: self.src.file.clone(),
            field: field.to_owned(),
            position: Some(self.src.position(span.start)),
        }
    }

    /// Reports an error at a span.
    pub fn err(&mut self, span: &Range<usize>, field: &str, message: impl Into<String>) {
        let d = self.src.diag(span.start, field, message);
        self.diags.push(d);
    }

    /// Reports every key of `table` not in `allowed`, at the key.
    pub fn check_keys(&mut self, table: &DeTable<'_>, allowed: &[&str], field: &str) {
        for (key, _) in table.iter() {
            let k: &str = key.get_ref();
            if !allowed.contains(&k) {
                let hint = did_you_mean(k, allowed.iter().copied());
                let expected = allowed
                    .iter()
                    .map(|a| format!("`{a}`"))
                    .collect::<Vec<_>>()
                    .join(", ");
                self.err(
                    &key.span(),
                    field,
                    format!("unknown key `{k}`{hint}; expected one of {expected}"),
                );
            }
        }
    }

    /// Reports a missing required key at the table.
    pub fn missing(&mut self, table_span: &Range<usize>, field: &str, key: &str) {
        self.err(table_span, field, format!("missing required key `{key}`"));
    }

    /// Reports a missing required top-level key (no position).
    pub fn missing_top(&mut self, key: &str) {
        let d = Diagnostic::new(&self.src.file, "", format!("missing required key `{key}`"));
        self.diags.push(d);
    }

    fn wrong_type(&mut self, v: &Value<'_>, field: &str, expected: &str) {
        let found = v.get_ref().type_str();
        self.err(
            &v.span(),
            field,
            format!("must be {expected}, found {}", article(found)),
        );
    }

    /// A table.
    pub fn table<'v, 'i>(&mut self, v: &'v Value<'i>, field: &str) -> Option<&'v DeTable<'i>> {
        match v.get_ref() {
            DeValue::Table(t) => Some(t),
            _ => {
                self.wrong_type(v, field, "a table");
                None
            }
        }
    }

    /// An array.
    pub fn array<'v, 'i>(&mut self, v: &'v Value<'i>, field: &str) -> Option<&'v [Value<'i>]> {
        match v.get_ref() {
            DeValue::Array(a) => Some(a),
            _ => {
                self.wrong_type(v, field, "an array");
                None
            }
        }
    }

    /// A string.
    pub fn string<'v>(&mut self, v: &'v Value<'_>, field: &str) -> Option<&'v str> {
        match v.get_ref() {
            DeValue::String(s) => Some(s),
            _ => {
                self.wrong_type(v, field, "a string");
                None
            }
        }
    }

    /// A non-empty name without control characters.
    pub fn name(&mut self, v: &Value<'_>, field: &str) -> Option<String> {
        let s = self.string(v, field)?;
        if s.is_empty() {
            self.err(&v.span(), field, "must not be empty");
            return None;
        }
        if s.chars().any(char::is_control) {
            self.err(
                &v.span(),
                field,
                format!("must not contain control characters, found {s:?}"),
            );
            return None;
        }
        Some(s.to_owned())
    }

    /// One of the given strings; returns its index.
    pub fn choice(&mut self, v: &Value<'_>, field: &str, options: &[&str]) -> Option<usize> {
        let expected = options
            .iter()
            .map(|o| format!("\"{o}\""))
            .collect::<Vec<_>>()
            .join(" | ");
        let DeValue::String(s) = v.get_ref() else {
            self.wrong_type(v, field, &format!("one of {expected}"));
            return None;
        };
        if let Some(i) = options.iter().position(|o| o == s) {
            return Some(i);
        }
        let hint = did_you_mean(s, options.iter().copied());
        self.err(
            &v.span(),
            field,
            format!("must be one of {expected}, found \"{s}\"{hint}"),
        );
        None
    }

    /// A finite number (TOML integers are accepted).
    pub fn number(&mut self, v: &Value<'_>, field: &str) -> Option<f64> {
        let x = match v.get_ref() {
            DeValue::Float(f) => parse_float(f.as_str()),
            DeValue::Integer(i) => i64::from_str_radix(i.as_str(), i.radix())
                .ok()
                .map(|i| i as f64),
            _ => {
                self.wrong_type(v, field, "a number");
                return None;
            }
        };
        match x {
            Some(x) if x.is_finite() => Some(x),
            Some(x) => {
                self.err(
                    &v.span(),
                    field,
                    format!("must be finite, found {}", num(x)),
                );
                None
            }
            None => {
                self.err(&v.span(), field, "is not a representable number");
                None
            }
        }
    }

    /// A finite number checked by `ok`, which names the rule (e.g. "> 0").
    pub fn number_where(
        &mut self,
        v: &Value<'_>,
        field: &str,
        rule: &str,
        ok: impl Fn(f64) -> bool,
    ) -> Option<f64> {
        let x = self.number(v, field)?;
        if ok(x) {
            Some(x)
        } else {
            self.err(
                &v.span(),
                field,
                format!("must be {rule}, found {}", num(x)),
            );
            None
        }
    }

    /// An array of finite numbers (every bad entry is reported).
    pub fn numbers(&mut self, v: &Value<'_>, field: &str) -> Option<Vec<f64>> {
        let items = self.array(v, field)?;
        let mut out = Vec::with_capacity(items.len());
        let mut ok = true;
        for (i, item) in items.iter().enumerate() {
            match self.number(item, &format!("{field}[{i}]")) {
                Some(x) => out.push(x),
                None => ok = false,
            }
        }
        ok.then_some(out)
    }

    /// Exactly `n` finite numbers.
    pub fn numbers_n(&mut self, v: &Value<'_>, field: &str, n: usize) -> Option<Vec<f64>> {
        let xs = self.numbers(v, field)?;
        if xs.len() == n {
            Some(xs)
        } else {
            self.err(
                &v.span(),
                field,
                format!("must have {n} numbers, found {}", xs.len()),
            );
            None
        }
    }

    /// Three finite numbers.
    pub fn vec3(&mut self, v: &Value<'_>, field: &str) -> Option<Vec3> {
        let xs = self.numbers_n(v, field, 3)?;
        match xs.as_slice() {
            &[a, b, c] => Some([a, b, c]),
            _ => None,
        }
    }
}

/// "a table", "an array", "an integer".
fn article(noun: &str) -> String {
    if noun.starts_with(['a', 'e', 'i', 'o', 'u']) {
        format!("an {noun}")
    } else {
        format!("a {noun}")
    }
}

/// A TOML float as decoded by the parser (underscores removed), including
/// the special values `inf`, `+inf`, `-inf`, `nan`, `+nan`, `-nan`.
fn parse_float(s: &str) -> Option<f64> {
    let (negative, body) = match s.as_bytes().first() {
        Some(b'-') => (true, s.get(1..)?),
        Some(b'+') => (false, s.get(1..)?),
        _ => (false, s),
    };
    let magnitude = match body {
        "inf" => f64::INFINITY,
        "nan" => f64::NAN,
        _ => body.parse::<f64>().ok()?,
    };
    Some(if negative { -magnitude } else { magnitude })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suggestions_are_close_only() {
        let keys = ["stiffness", "gain", "motor_inertia"];
        assert_eq!(suggest("stifness", keys), Some("stiffness"));
        assert_eq!(suggest("gian", keys), Some("gain"));
        assert_eq!(suggest("colour", keys), None);
    }

    #[test]
    fn special_floats() {
        assert_eq!(parse_float("-inf"), Some(f64::NEG_INFINITY));
        assert!(parse_float("+nan").is_some_and(f64::is_nan));
        assert_eq!(parse_float("1000.5"), Some(1000.5));
        assert_eq!(parse_float("1e3"), Some(1000.0));
    }
}
