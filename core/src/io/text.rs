//! Byte-level text helpers shared by the readers: lines, tokens and numbers without requiring
//! the file to be UTF-8 (comments in scanned meshes are often Latin-1).

use alloc::string::String;

/// Lines of a byte buffer, `\n` or `\r\n` terminated, with 1-based numbers and the byte offset
/// of what follows.
pub(crate) struct Lines<'a> {
    data: &'a [u8],
    pos: usize,
    line: usize,
}

impl<'a> Lines<'a> {
    pub(crate) fn new(data: &'a [u8]) -> Self {
        Lines {
            data,
            pos: 0,
            line: 0,
        }
    }

    /// Byte offset of the first byte not yet returned.
    pub(crate) fn offset(&self) -> usize {
        self.pos
    }
}

impl<'a> Iterator for Lines<'a> {
    /// `(line number, line without its terminator)`.
    type Item = (usize, &'a [u8]);

    fn next(&mut self) -> Option<Self::Item> {
        if self.pos >= self.data.len() {
            return None;
        }
        let rest = &self.data[self.pos..];
        let (mut line, used) = match memchr(b'\n', rest) {
            Some(i) => (&rest[..i], i + 1),
            None => (rest, rest.len()),
        };
        if let [head @ .., b'\r'] = line {
            line = head;
        }
        self.pos += used;
        self.line += 1;
        Some((self.line, line))
    }
}

fn memchr(c: u8, s: &[u8]) -> Option<usize> {
    s.iter().position(|&b| b == c)
}

/// Whitespace-separated tokens of a line.
pub(crate) fn tokens(line: &[u8]) -> impl Iterator<Item = &[u8]> {
    line.split(|c| c.is_ascii_whitespace())
        .filter(|t| !t.is_empty())
}

/// The line without leading and trailing ASCII whitespace.
pub(crate) fn trim(line: &[u8]) -> &[u8] {
    let s = line
        .iter()
        .position(|c| !c.is_ascii_whitespace())
        .unwrap_or(line.len());
    let e = line
        .iter()
        .rposition(|c| !c.is_ascii_whitespace())
        .map_or(s, |i| i + 1);
    &line[s..e.max(s)]
}

/// A float from a token (`nan`, `inf` accepted in any case, as `str::parse` does).
pub(crate) fn parse_f64(tok: &[u8]) -> Option<f64> {
    core::str::from_utf8(tok).ok()?.parse::<f64>().ok()
}

/// An `f32` from a token, rounded once from the decimal text.
pub(crate) fn parse_f32(tok: &[u8]) -> Option<f32> {
    core::str::from_utf8(tok).ok()?.parse::<f32>().ok()
}

/// An integer from a token.
pub(crate) fn parse_i64(tok: &[u8]) -> Option<i64> {
    core::str::from_utf8(tok).ok()?.parse::<i64>().ok()
}

/// An unsigned integer from a token.
pub(crate) fn parse_u64(tok: &[u8]) -> Option<u64> {
    core::str::from_utf8(tok).ok()?.parse::<u64>().ok()
}

/// A token for an error message: lossy, at most 40 characters.
pub(crate) fn show(tok: &[u8]) -> String {
    let mut s = String::new();
    for (i, &c) in tok.iter().enumerate() {
        if i == 40 {
            s.push_str("...");
            break;
        }
        if c.is_ascii_graphic() || c == b' ' {
            s.push(c as char);
        } else {
            s.push('?');
        }
    }
    s
}

/// Whether `a` equals `b` ignoring ASCII case.
pub(crate) fn eq_ic(a: &[u8], b: &str) -> bool {
    a.eq_ignore_ascii_case(b.as_bytes())
}

/// A stream of whitespace-separated tokens over a whole buffer, tracking line numbers.
pub(crate) struct Tokens<'a> {
    data: &'a [u8],
    pos: usize,
    line: usize,
}

impl<'a> Tokens<'a> {
    /// Tokens of `data`, whose first byte is on line `line`.
    pub(crate) fn new(data: &'a [u8], line: usize) -> Self {
        Tokens { data, pos: 0, line }
    }

    /// The line of the last token returned (or of the current position).
    pub(crate) fn line(&self) -> usize {
        self.line
    }

    /// Byte offset of the current position.
    pub(crate) fn pos(&self) -> usize {
        self.pos
    }

    /// The next token, or None at the end.
    pub(crate) fn next_token(&mut self) -> Option<&'a [u8]> {
        let d = self.data;
        while self.pos < d.len() && d[self.pos].is_ascii_whitespace() {
            if d[self.pos] == b'\n' {
                self.line += 1;
            }
            self.pos += 1;
        }
        if self.pos >= d.len() {
            return None;
        }
        let s = self.pos;
        while self.pos < d.len() && !d[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
        Some(&d[s..self.pos])
    }

    /// Skip to the start of the next line.
    pub(crate) fn skip_line(&mut self) {
        let d = self.data;
        while self.pos < d.len() && d[self.pos] != b'\n' {
            self.pos += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use alloc::vec::Vec;

    #[test]
    fn lines_and_tokens() {
        let d = b"a b\r\n\n  c\td  \nlast";
        let l: Vec<_> = Lines::new(d).collect();
        assert_eq!(l.len(), 4);
        assert_eq!(l[0], (1, &b"a b"[..]));
        assert_eq!(l[1], (2, &b""[..]));
        assert_eq!(tokens(l[2].1).collect::<Vec<_>>(), [&b"c"[..], b"d"]);
        assert_eq!(l[3], (4, &b"last"[..]));
        assert_eq!(trim(b"  x y \r"), b"x y");
        assert_eq!(trim(b"   "), b"");
        let mut t = Tokens::new(b"1 2\n 3\n\n4", 1);
        assert_eq!(t.next_token(), Some(&b"1"[..]));
        t.skip_line();
        assert_eq!(t.next_token(), Some(&b"3"[..]));
        assert_eq!(t.line(), 2);
        assert_eq!(t.next_token(), Some(&b"4"[..]));
        assert_eq!(t.line(), 4);
        assert_eq!(t.next_token(), None);
        assert!(parse_f64(b"NaN").unwrap().is_nan());
        assert_eq!(parse_f64(b"-1e3"), Some(-1000.0));
        assert_eq!(parse_f64(b"1,5"), None);
        assert_eq!(parse_f64(b"\xff"), None);
        assert_eq!(show(b"a\x00b"), "a?b");
    }
}
