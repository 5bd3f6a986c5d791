//! Pretty-printing the module: the frame and its large items apart, the
//! items on the available cores.
//!
//! `syn::parse_file` and `prettyplease::unparse` of a 31-joint module
//! (189 253 lines) take 0.8 s, most of it in a handful of graph functions
//! of 8 000 to 45 000 lines each. prettyplease prints a file's items one
//! after another, each ending in a hard line break, without blank lines
//! between them: the printed file is the concatenation of its items printed
//! alone. So the large items (the *pieces*) are parsed and printed on
//! worker threads, and the frame, with a marker item where each piece
//! goes, on the calling one; the markers' lines are then replaced by the
//! printed pieces. The text is the same whatever the thread count
//! (the unit tests below compare it with the whole file printed at once;
//! the checked-in modules, printed whole before this split, are compared
//! with the generator's output by the snapshot tests).
//!
//! syn's and proc-macro2's types are not `Send`, so each thread starts
//! from text: a piece is the `String` of its tokens.

use crate::error::{Error, Result};

/// The item the frame holds in place of piece `k`, as written into the
/// frame and as prettyplease prints it (a line of its own). The name
/// starts with two underscores, which no emitted name does
/// (`emit/names.rs`); [`format_pieces`] also checks that each marker's
/// line occurs exactly once.
pub(super) fn marker(k: usize) -> String {
    format!("struct __JointgenPiece{k};")
}

/// `syn::parse_file` + `prettyplease::unparse` of one text.
pub(super) fn format_text(text: &str) -> Result<String> {
    let file = syn::parse_file(text)
        .map_err(|e| Error::Internal(format!("emitted code does not parse: {e}")))?;
    Ok(prettyplease::unparse(&file))
}

/// The pretty-printed module: `frame` (with [`marker`]`(k)` where piece k
/// goes) and `pieces` (each one or more whole items) printed apart, the
/// pieces spread over up to `available_parallelism` threads, largest
/// first onto the least loaded.
pub(super) fn format_pieces(frame: &str, pieces: &[String]) -> Result<String> {
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .clamp(1, 8)
        .min(pieces.len().max(1));
    let bins = balanced_bins(pieces, threads);
    let (frame_text, mut printed) = std::thread::scope(|scope| {
        let workers: Vec<_> = bins
            .iter()
            .map(|bin| {
                scope.spawn(move || {
                    bin.iter()
                        .map(|&k| (k, format_text(&pieces[k])))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        let frame_text = format_text(frame);
        let mut printed: Vec<Option<Result<String>>> = (0..pieces.len()).map(|_| None).collect();
        for w in workers {
            let done = w
                .join()
                .map_err(|_| Error::Internal("a formatting thread panicked".into()))?;
            for (k, text) in done {
                printed[k] = Some(text);
            }
        }
        Ok::<_, Error>((frame_text, printed))
    })?;
    let frame_text = frame_text?;
    let mut out =
        String::with_capacity(frame_text.len() + pieces.iter().map(|p| p.len()).sum::<usize>());
    let mut seen = vec![false; pieces.len()];
    for line in frame_text.split_inclusive('\n') {
        let piece = line
            .strip_suffix('\n')
            .and_then(|l| l.strip_prefix("struct __JointgenPiece"))
            .and_then(|l| l.strip_suffix(';'))
            .and_then(|k| k.parse::<usize>().ok())
            .filter(|&k| k < pieces.len());
        match piece {
            Some(k) if !seen[k] => {
                seen[k] = true;
                let text = printed[k]
                    .take()
                    .ok_or_else(|| Error::Internal(format!("piece {k} was not printed")))??;
                out.push_str(&text);
            }
            Some(k) => return Err(Error::Internal(format!("piece {k}'s marker occurs twice"))),
            None => out.push_str(line),
        }
    }
    if let Some(k) = seen.iter().position(|s| !s) {
        return Err(Error::Internal(format!("piece {k}'s marker is missing")));
    }
    Ok(out)
}

/// Piece indices in `threads` bins of about equal text length: longest
/// piece first, each onto the bin with the least text so far (ties to the
/// lower bin), so the split depends only on the lengths.
fn balanced_bins(pieces: &[String], threads: usize) -> Vec<Vec<usize>> {
    let mut order: Vec<usize> = (0..pieces.len()).collect();
    order.sort_by(|&a, &b| pieces[b].len().cmp(&pieces[a].len()).then(a.cmp(&b)));
    let mut bins = vec![Vec::new(); threads];
    let mut load = vec![0usize; threads];
    for k in order {
        let at = (0..threads).min_by_key(|&b| (load[b], b)).unwrap_or(0);
        load[at] += pieces[k].len();
        bins[at].push(k);
    }
    bins.retain(|b| !b.is_empty());
    bins
}

#[cfg(test)]
mod tests {
    use super::*;

    const ITEMS: [&str; 4] = [
        "pub fn a(x: f64) -> f64 { let t = x * x; t + 1.0 }",
        "/// doc\n#[inline] pub fn b() -> [f64; 3] { [1.0, 2.0, 3.0] }",
        "pub struct S { pub v: f64 } impl S { pub fn get(&self) -> f64 { self.v } }",
        "const C: f64 = 2.5;",
    ];

    #[test]
    fn pieces_print_as_the_whole_file_does() {
        let whole = format_text(&format!(
            "use x::y;\n{}\n{}\nfn tail() {{}}\n{}\n{}",
            ITEMS[0], ITEMS[1], ITEMS[2], ITEMS[3]
        ))
        .unwrap();
        let frame = format!(
            "use x::y;\n{}\n{}\nfn tail() {{}}\n{}",
            marker(0),
            marker(1),
            marker(2)
        );
        let pieces = vec![
            ITEMS[0].to_string(),
            ITEMS[1].to_string(),
            format!("{}\n{}", ITEMS[2], ITEMS[3]),
        ];
        assert_eq!(format_pieces(&frame, &pieces).unwrap(), whole);
    }

    #[test]
    fn a_missing_or_repeated_marker_is_an_error() {
        let pieces = vec![ITEMS[0].to_string(), ITEMS[3].to_string()];
        let missing = format!("{}\nfn f() {{}}", marker(0));
        assert!(format_pieces(&missing, &pieces).is_err());
        let twice = format!("{}\n{}\n{}", marker(0), marker(1), marker(1));
        assert!(format_pieces(&twice, &pieces).is_err());
    }

    #[test]
    fn a_piece_that_does_not_parse_is_an_error() {
        let pieces = vec!["fn broken( {".to_string()];
        let err = format_pieces(&marker(0), &pieces).unwrap_err();
        assert!(err.to_string().contains("does not parse"), "{err}");
    }

    #[test]
    fn bins_balance_by_length() {
        let pieces: Vec<String> = [9, 1, 5, 4, 3].iter().map(|&n| "x".repeat(n)).collect();
        assert_eq!(balanced_bins(&pieces, 2), vec![vec![0, 4], vec![2, 3, 1]]);
        assert_eq!(balanced_bins(&pieces, 1), vec![vec![0, 2, 3, 4, 1]]);
    }
}
