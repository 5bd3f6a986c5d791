//! Names from a description cannot inject code: link and joint names full of
//! quotes, comment terminators, newlines, braces and Unicode line separators
//! give a module that parses and is token-for-token the module of the benign
//! names once string literals and doc text are set aside; hostile robot
//! names and header paths are rejected or escaped.

use std::path::Path;

use jointgen::pipeline::{GenerateOptions, generate};
use jointgen::robot::{self, MemFiles};
use proc_macro2::{TokenStream, TokenTree};

const HOSTILE_SHOULDER: &str = "sh\\\"oul*/der} fn evil() { panic!() } /*";
const HOSTILE_ELBOW: &str = "el'bow\\u2028// injected\\u2029#![no_std] `}` \\\\";

fn planar2_with(shoulder: &str, elbow: &str) -> Vec<u8> {
    let text = std::fs::read_to_string(jointgen_tests::workspace_dir().join("robots/planar2.toml"))
        .unwrap();
    text.replace("\"shoulder\"", &format!("\"{shoulder}\""))
        .replace("\"elbow\"", &format!("\"{elbow}\""))
        .replace("drive.shoulder", &format!("drive.\"{shoulder}\""))
        .replace("drive.elbow", &format!("drive.\"{elbow}\""))
        .replace("joint.shoulder", &format!("joint.\"{shoulder}\""))
        .replace("joint.elbow", &format!("joint.\"{elbow}\""))
        .replace("\"upper\"", "\"up*/per\\\"\"")
        .replace("\"fore\"", "\"fo\\u2028re\"")
        .into_bytes()
}

fn module(bytes: &[u8], header: &str) -> String {
    let path = Path::new("planar2.toml");
    let robot = robot::parse(path, bytes, &MemFiles::new()).unwrap_or_else(|e| panic!("{e}"));
    let options = GenerateOptions::new().header_path(header);
    generate(&robot, &options).unwrap().module.source
}

/// The tokens of a file with string literals and doc attributes replaced by
/// a placeholder.
fn skeleton(ts: TokenStream, out: &mut Vec<String>) {
    let mut prev_hash = false;
    for tt in ts {
        match tt {
            TokenTree::Group(g) => {
                // `#[doc = "..."]`
                let text = g.stream().to_string();
                if prev_hash && text.starts_with("doc =") {
                    out.push("#[doc]".into());
                } else {
                    out.push(format!("{:?}(", g.delimiter()));
                    skeleton(g.stream(), out);
                    // a trailing comma is layout (prettyplease adds one when a
                    // long literal wraps the list), not code
                    if out.last().is_some_and(|t| t == ",") {
                        out.pop();
                    }
                    out.push(")".into());
                }
                prev_hash = false;
            }
            TokenTree::Literal(l) => {
                let s = l.to_string();
                out.push(if s.starts_with('"') || s.starts_with('r') {
                    "\"..\"".into()
                } else {
                    s
                });
                prev_hash = false;
            }
            TokenTree::Punct(p) => {
                prev_hash = p.as_char() == '#';
                out.push(p.as_char().to_string());
            }
            TokenTree::Ident(i) => {
                prev_hash = false;
                out.push(i.to_string());
            }
        }
    }
}

fn tokens(source: &str) -> Vec<String> {
    let file =
        syn::parse_file(source).unwrap_or_else(|e| panic!("generated code does not parse: {e}"));
    let mut out = Vec::new();
    skeleton(quote::quote!(#file), &mut out);
    out
}

#[test]
fn hostile_names_yield_equivalent_code() {
    let benign = module(&planar2_with("shoulder", "elbow"), "robots/planar2.toml");
    let hostile = module(
        &planar2_with(HOSTILE_SHOULDER, HOSTILE_ELBOW),
        "robots/planar2.toml",
    );
    // the names do appear, escaped, in the docs and string literals
    assert!(
        hostile.contains("oul*\\/der"),
        "escaped name missing from docs"
    );
    // the injected text only ever appears inside doc comments or string literals
    for line in hostile.lines().filter(|l| l.contains("fn evil")) {
        let t = line.trim_start();
        let before = &line[..line.find("fn evil").unwrap_or(0)];
        assert!(
            t.starts_with("///") || before.contains('"'),
            "injected text outside a literal: {line}"
        );
    }
    assert!(
        !hostile
            .lines()
            .any(|l| l.trim_start().starts_with("// injected")),
        "an injected comment line reached the source"
    );
    assert!(
        !hostile.contains('\u{2028}') && !hostile.contains('\u{2029}'),
        "a line separator reached the source"
    );
    let (a, b) = (tokens(&benign), tokens(&hostile));
    if let Some(k) = (0..a.len().min(b.len())).find(|&k| a[k] != b[k]) {
        let lo = k.saturating_sub(12);
        panic!(
            "hostile names changed the code, not only its text, at token {k}:\n benign  {:?}\n hostile {:?}",
            &a[lo..(k + 12).min(a.len())],
            &b[lo..(k + 12).min(b.len())]
        );
    }
    assert_eq!(
        a.len(),
        b.len(),
        "hostile names changed the number of tokens"
    );
}

#[test]
fn hostile_header_path_stays_in_its_comment() {
    let source = module(
        &planar2_with("shoulder", "elbow"),
        "robots/x.toml\nfn evil() {}\n// */",
    );
    let mut lines = source.lines();
    let first = lines.next().unwrap();
    assert!(first.starts_with("// @generated by jointgen from robots/x.toml\\nfn evil"));
    assert!(lines.next().unwrap().starts_with("// Regenerate: "));
    assert!(!source.contains("\nfn evil"));
    tokens(&source);
}

#[test]
fn hostile_robot_names_are_rejected() {
    let text = std::fs::read_to_string(jointgen_tests::workspace_dir().join("robots/planar2.toml"))
        .unwrap();
    for bad in ["pla\\\"nar2", "planar2 */", "Planar2", "self", "crate"] {
        let bytes = text
            .replace("name = \"planar2\"", &format!("name = \"{bad}\""))
            .into_bytes();
        let err = robot::parse(Path::new("planar2.toml"), &bytes, &MemFiles::new()).unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.contains("planar2.toml") && msg.contains("name"),
            "{bad}: {msg}"
        );
    }
}

#[test]
fn control_characters_in_names_are_a_clear_error() {
    let bytes = planar2_with("sho\\nulder", "elbow");
    let err = robot::parse(Path::new("planar2.toml"), &bytes, &MemFiles::new()).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("planar2.toml:") && msg.contains("control characters"),
        "{msg}"
    );
}
