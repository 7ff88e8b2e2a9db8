//! Byte offsets to LSP positions and back.
//!
//! The compiler counts bytes; LSP clients count lines and UTF-16 code units
//! (the protocol's default encoding, the only one every client speaks).
//! Lines end at `\n`, `\r\n` or a lone `\r`, as in `source::SourceFile`.

use lsp_types::Position;

/// Line starts of one text, for converting in both directions.
#[derive(Clone, Debug)]
pub struct LineIndex {
    line_starts: Vec<usize>,
    len: usize,
}

impl LineIndex {
    pub fn new(text: &str) -> Self {
        let bytes = text.as_bytes();
        let mut line_starts = vec![0];
        for (i, &b) in bytes.iter().enumerate() {
            if b == b'\n' || (b == b'\r' && bytes.get(i + 1) != Some(&b'\n')) {
                line_starts.push(i + 1);
            }
        }
        LineIndex { line_starts, len: text.len() }
    }

    /// The position of a byte offset (clamped to the text; an offset inside
    /// a character counts as the start of that character).
    pub fn position(&self, text: &str, offset: usize) -> Position {
        let offset = offset.min(self.len);
        let line = self.line_starts.partition_point(|&start| start <= offset) - 1;
        let start = self.line_starts[line];
        let mut end = offset;
        while !text.is_char_boundary(end) {
            end -= 1;
        }
        let column: usize = text.get(start..end).map_or(0, |s| s.chars().map(char::len_utf16).sum());
        Position::new(line as u32, column as u32)
    }

    /// The byte offset of a position. Past the end of a line is its end
    /// (before the line break), past the last line the end of the text, and
    /// a column inside a surrogate pair the start of that character: the
    /// protocol asks servers to be lenient.
    pub fn offset(&self, text: &str, position: Position) -> usize {
        let Some(&start) = self.line_starts.get(position.line as usize) else {
            return self.len;
        };
        let line_end = self.line_starts.get(position.line as usize + 1).copied().unwrap_or(self.len);
        let line = text.get(start..line_end).unwrap_or("");
        let content = line.trim_end_matches(['\n', '\r']);
        let mut units = 0;
        for (i, c) in content.char_indices() {
            units += c.len_utf16();
            if units > position.character as usize {
                return start + i;
            }
        }
        start + content.len()
    }

    /// The byte offset where the line holding `offset` starts.
    pub fn line_start_of(&self, offset: usize) -> usize {
        let offset = offset.min(self.len);
        self.line_starts[self.line_starts.partition_point(|&start| start <= offset) - 1]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_count_utf16_units_after_non_ascii_text() {
        // `é` is 2 bytes and 1 unit; `𝄞` is 4 bytes and 2 units.
        let text = "// é𝄞\ntask t \"é\" x\r\nend";
        let index = LineIndex::new(text);
        let x = text.find(" x").unwrap() + 1;
        assert_eq!(index.position(text, x), Position::new(1, 11));
        assert_eq!(index.offset(text, Position::new(1, 11)), x);
        let after_clef = text.find('\n').unwrap();
        assert_eq!(index.position(text, after_clef), Position::new(0, 6));
        assert_eq!(index.offset(text, Position::new(0, 6)), after_clef);
        assert_eq!(index.position(text, text.len()), Position::new(2, 3));
    }

    #[test]
    fn out_of_range_positions_are_clamped() {
        let text = "ab\ncd";
        let index = LineIndex::new(text);
        assert_eq!(index.offset(text, Position::new(0, 99)), 2);
        assert_eq!(index.offset(text, Position::new(9, 0)), text.len());
        // Inside a surrogate pair: the start of the character.
        let text = "𝄞z";
        assert_eq!(LineIndex::new(text).offset(text, Position::new(0, 1)), 0);
        assert_eq!(LineIndex::new(text).position(text, 2), Position::new(0, 0));
    }

    #[test]
    fn every_offset_round_trips_on_character_boundaries() {
        let text = "a\u{e9}\r\n\u{1d11e}b\rc\n\n\u{4e2d}\u{6587}";
        let index = LineIndex::new(text);
        // The `\n` of a `\r\n` is inside the line break, not a position.
        for (offset, _) in text.char_indices().filter(|&(o, c)| !(c == '\n' && text[..o].ends_with('\r'))) {
            assert_eq!(index.offset(text, index.position(text, offset)), offset, "offset {offset}");
        }
    }
}
