//! Description text as read: the size limit, UTF-8 decoding with a located
//! error, and byte offsets turned into 1-based line:column (column counted
//! in characters, as editors do).
//!
//! This is deliberately not a parser: the TOML and URDF readers use it to
//! place their diagnostics.

use std::path::{Path, PathBuf};

use crate::diagnostic::Diagnostic;

/// Largest description or URDF file accepted, in bytes (16 MiB). Larger
/// files are refused before parsing.
pub const MAX_FILE_BYTES: usize = 16 * 1024 * 1024;

/// A decoded text file with a line index.
#[derive(Debug)]
pub(crate) struct Source {
    /// The file, as given (messages print it).
    pub file: PathBuf,
    /// The text.
    pub text: String,
    /// Byte offset of the start of every line.
    line_starts: Vec<usize>,
    /// Start of every multi-byte character and the number of extra bytes
    /// (beyond one per character) up to and including it: columns in
    /// characters in O(log n), even on a megabyte-long line.
    multibyte: Vec<(usize, usize)>,
}

impl Source {
    /// Checks the size and decodes UTF-8; the error gives the position of
    /// the first bad byte.
    pub fn decode(file: &Path, bytes: &[u8]) -> Result<Source, Diagnostic> {
        if bytes.len() > MAX_FILE_BYTES {
            return Err(Diagnostic::new(
                file,
                "",
                format!(
                    "file is too large: {} bytes, the limit is {} bytes (16 MiB)",
                    bytes.len(),
                    MAX_FILE_BYTES
                ),
            ));
        }
        match std::str::from_utf8(bytes) {
            Ok(text) => Ok(Source::new(file, text.to_owned())),
            Err(e) => {
                let good = e.valid_up_to();
                // The prefix is valid UTF-8 by construction.
                let prefix = String::from_utf8_lossy(bytes.get(..good).unwrap_or_default());
                let (line, column) = Source::new(file, prefix.into_owned()).position(good);
                let byte = bytes.get(good).copied().unwrap_or_default();
                // a UTF-16 byte-order mark: say what the file is and what to do
                let utf16 = if bytes.starts_with(&[0xff, 0xfe]) || bytes.starts_with(&[0xfe, 0xff])
                {
                    " (it starts with a UTF-16 byte-order mark: save it as UTF-8)"
                } else {
                    ""
                };
                Err(Diagnostic::new(
                    file,
                    "",
                    format!("file is not valid UTF-8: byte 0x{byte:02x} at offset {good}{utf16}"),
                )
                .at(line, column))
            }
        }
    }

    /// A source from text already decoded.
    pub fn new(file: &Path, text: String) -> Source {
        let mut line_starts = vec![0];
        line_starts.extend(
            text.bytes()
                .enumerate()
                .filter(|&(_, b)| b == b'\n')
                .map(|(i, _)| i + 1),
        );
        let mut extra = 0;
        let mut multibyte = Vec::new();
        for (i, c) in text.char_indices() {
            if c.len_utf8() > 1 {
                extra += c.len_utf8() - 1;
                multibyte.push((i, extra));
            }
        }
        Source {
            file: file.to_path_buf(),
            text,
            line_starts,
            multibyte,
        }
    }

    /// Extra bytes of the multi-byte characters that start before `offset`.
    fn extra_before(&self, offset: usize) -> usize {
        let n = self.multibyte.partition_point(|&(i, _)| i < offset);
        n.checked_sub(1)
            .and_then(|k| self.multibyte.get(k))
            .map_or(0, |&(_, e)| e)
    }

    /// 1-based line and column (in characters) of a byte offset (a
    /// character boundary); offsets past the end clamp to the end.
    pub fn position(&self, offset: usize) -> (u32, u32) {
        let offset = offset.min(self.text.len());
        let line = self.line_starts.partition_point(|&s| s <= offset).max(1) - 1;
        let start = self.line_starts.get(line).copied().unwrap_or(0);
        let bytes = offset - start;
        let column = bytes.saturating_sub(self.extra_before(offset) - self.extra_before(start));
        (to_u32(line + 1), to_u32(column + 1))
    }

    /// A diagnostic at a byte offset of this file.
    pub fn diag(
        &self,
        offset: usize,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> Diagnostic {
        let (line, column) = self.position(offset);
        Diagnostic::new(&self.file, field, message).at(line, column)
    }
}

fn to_u32(x: usize) -> u32 {
    u32::try_from(x).unwrap_or(u32::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn positions_count_characters() {
        let s = Source::new(Path::new("f"), "ab\nçd\n\nx".to_owned());
        assert_eq!(s.position(0), (1, 1));
        assert_eq!(s.position(2), (1, 3));
        assert_eq!(s.position(3), (2, 1));
        // 'ç' is two bytes: 'd' is the second character.
        assert_eq!(s.position(5), (2, 2));
        assert_eq!(s.position(8), (4, 1));
        assert_eq!(s.position(999), (4, 2));
    }

    #[test]
    fn bad_utf8_is_located() {
        let e = Source::decode(Path::new("f.toml"), b"a = 1\nb = \"\xff\"\n").unwrap_err();
        assert_eq!(e.position, Some((2, 6)));
    }
}
