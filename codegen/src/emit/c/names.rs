//! Text on its way into C source, the C backend's one door for it (the
//! counterpart of `emit::names` for Rust): identifiers are sanitised and
//! kept off C's keywords and reserved names, comment text can neither end
//! its comment (`*/`), splice the next line (a trailing `\`, or `??/`, the
//! trigraph of `\`) nor form any other trigraph, and string literals escape
//! everything but plain ASCII letters, digits, space and a few safe marks.

use crate::emit::names::{comment_text, snake};

/// C99/C11 keywords and the macro names of `<math.h>`, `<stdint.h>` and
/// `<stddef.h>` a name could collide with.
const RESERVED: &[&str] = &[
    "auto",
    "break",
    "case",
    "char",
    "const",
    "continue",
    "default",
    "do",
    "double",
    "else",
    "enum",
    "extern",
    "float",
    "for",
    "goto",
    "if",
    "inline",
    "int",
    "long",
    "register",
    "restrict",
    "return",
    "short",
    "signed",
    "sizeof",
    "static",
    "struct",
    "switch",
    "typedef",
    "union",
    "unsigned",
    "void",
    "volatile",
    "while",
    "bool",
    "true",
    "false",
    "alignas",
    "alignof",
    "noreturn",
    "static_assert",
    "thread_local",
    "complex",
    "imaginary",
    "asm",
    "fortran",
    "errno",
    "assert",
    "offsetof",
    "null",
    "nan",
    "inf",
    "isfinite",
    "isnan",
    "isinf",
    "signbit",
    "fpclassify",
    "isnormal",
    "main",
];

/// A lower-case C identifier made of `[a-z0-9_]` from any text (the rules
/// of [`snake`]: never empty, no leading digit), with a trailing `_` where
/// it would be a keyword or a standard macro. `snake` never gives a
/// leading `_`, so no name is reserved to the implementation.
pub fn c_ident(text: &str) -> String {
    let mut s = snake(text);
    // `snake` appends `_` to Rust keywords; C has its own list
    if RESERVED.contains(&s.trim_end_matches('_')) && !s.ends_with('_') {
        s.push('_');
    }
    s
}

/// The upper-case form of [`c_ident`], for macros and tables.
pub fn c_upper(text: &str) -> String {
    c_ident(text).to_ascii_uppercase()
}

/// Text that can sit inside a `/* */` or `//` comment of C: what
/// [`comment_text`] makes safe for Rust, then every `\` written as
/// `\x5c` (a backslash is never the last character of a line, so it
/// never splices) and every `?` followed by `?` written `?\x3f` (no
/// trigraph).
pub fn c_comment(text: &str) -> String {
    let safe = comment_text(text);
    let mut out = String::with_capacity(safe.len());
    let mut chars = safe.chars().peekable();
    while let Some(ch) = chars.next() {
        match ch {
            '\\' => out.push_str("\\x5c"),
            '?' if chars.peek() == Some(&'?') => {
                chars.next();
                out.push_str("?\\x3f");
            }
            _ => out.push(ch),
        }
    }
    // `comment_text` breaks `*/` as `*\/`: keep it broken without a bare `\`
    out
}

/// `text` as a C string literal: ASCII letters, digits, space and
/// `_-.,:;()[]+=<>!#%&|~^` as they are, every other byte (quotes, `\`,
/// `?`, control characters, UTF-8) as a three-digit octal escape, which
/// cannot run into the next character.
pub fn c_string(text: &str) -> String {
    let mut out = String::from("\"");
    for b in text.bytes() {
        let c = b as char;
        if c.is_ascii_alphanumeric() || " _-.,:;()[]+=<>!#%&|~^".contains(c) {
            out.push(c);
        } else {
            out.push_str(&format!("\\{b:03o}"));
        }
    }
    out.push('"');
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identifiers_avoid_c_keywords() {
        assert_eq!(c_ident("double"), "double_");
        assert_eq!(c_ident("int"), "int_");
        assert_eq!(c_ident("fn"), "fn_");
        assert_eq!(c_ident("Shoulder Pitch"), "shoulder_pitch");
        assert_eq!(c_ident("_Bool"), "bool_");
        assert_eq!(c_upper("elbow"), "ELBOW");
    }

    #[test]
    fn comments_cannot_be_left_or_spliced() {
        let t = c_comment("a */ b \\\n c ??/ d ??= e /* f ???? g");
        assert!(t.contains("?\\x3f/ d"), "{t}");
        for bad in ["*/", "/*", "??", "\n"] {
            assert!(!t.contains(bad), "{bad:?} in {t}");
        }
        assert!(!t.ends_with('\\'));
        assert!(!t.contains("\\\n"));
        assert!(t.split('\\').skip(1).all(|s| s.starts_with('x')), "{t}");
    }

    #[test]
    fn strings_escape_everything_special() {
        assert_eq!(c_string("elbow"), "\"elbow\"");
        assert_eq!(c_string("a\"b"), "\"a\\042b\"");
        assert_eq!(c_string("??/"), "\"\\077\\077\\057\"");
        assert_eq!(c_string("é"), "\"\\303\\251\"");
    }
}
