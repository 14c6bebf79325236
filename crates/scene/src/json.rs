//! A small pull parser for JSON read against a known schema (the Argoverse 2
//! map): keys and strings borrow from the text, numbers go straight into the
//! caller's vectors, and whatever the reader does not ask for is skipped without
//! being built. Faster than deriving `Deserialize` for the same structs, and
//! map parsing is most of an Argoverse 2 scenario's read time (measured in
//! docs/performance.md).

use std::borrow::Cow;

/// A syntax or schema error at a byte offset.
#[derive(Debug)]
pub(crate) struct JsonError {
    /// Byte offset in the text.
    pub pos: usize,
    /// What was wrong.
    pub message: String,
}

pub(crate) type JResult<T> = std::result::Result<T, JsonError>;

/// Deepest nesting accepted: hostile input cannot overflow the stack.
const MAX_DEPTH: usize = 64;

/// The parser: a position in the text.
pub(crate) struct Json<'a> {
    text: &'a str,
    pos: usize,
    depth: usize,
}

impl<'a> Json<'a> {
    pub(crate) fn new(text: &'a str) -> Self {
        Self {
            text,
            pos: 0,
            depth: 0,
        }
    }

    /// 1-based line of byte offset `pos`.
    pub(crate) fn line_of(&self, pos: usize) -> usize {
        1 + self.text.as_bytes()[..pos.min(self.text.len())]
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
    }

    /// An error at the current position.
    pub(crate) fn error<T>(&self, message: impl Into<String>) -> JResult<T> {
        Err(JsonError {
            pos: self.pos,
            message: message.into(),
        })
    }

    fn ws(&mut self) {
        let b = self.text.as_bytes();
        while self.pos < b.len() && matches!(b[self.pos], b' ' | b'\n' | b'\r' | b'\t') {
            self.pos += 1;
        }
    }

    fn peek(&mut self) -> Option<u8> {
        self.ws();
        self.text.as_bytes().get(self.pos).copied()
    }

    fn eat(&mut self, c: u8) -> JResult<()> {
        match self.peek() {
            Some(x) if x == c => {
                self.pos += 1;
                Ok(())
            }
            Some(x) => self.error(format!("expected '{}', found '{}'", c as char, x as char)),
            None => self.error(format!("expected '{}', found the end", c as char)),
        }
    }

    /// A string; borrowed unless it holds escapes.
    pub(crate) fn string(&mut self) -> JResult<Cow<'a, str>> {
        self.eat(b'"')?;
        let b = self.text.as_bytes();
        let start = self.pos;
        while self.pos < b.len() && b[self.pos] != b'"' && b[self.pos] != b'\\' {
            self.pos += 1;
        }
        if self.pos >= b.len() {
            return self.error("unterminated string");
        }
        if b[self.pos] == b'"' {
            self.pos += 1;
            return Ok(Cow::Borrowed(&self.text[start..self.pos - 1]));
        }
        let mut out = String::from(&self.text[start..self.pos]);
        while self.pos < b.len() {
            match b[self.pos] {
                b'"' => {
                    self.pos += 1;
                    return Ok(Cow::Owned(out));
                }
                b'\\' => {
                    let Some(&e) = b.get(self.pos + 1) else {
                        return self.error("unterminated escape");
                    };
                    self.pos += 2;
                    match e {
                        b'"' => out.push('"'),
                        b'\\' => out.push('\\'),
                        b'/' => out.push('/'),
                        b'b' => out.push('\u{8}'),
                        b'f' => out.push('\u{c}'),
                        b'n' => out.push('\n'),
                        b'r' => out.push('\r'),
                        b't' => out.push('\t'),
                        b'u' => {
                            let hex = self.text.get(self.pos..self.pos + 4).unwrap_or("");
                            let Ok(code) = u32::from_str_radix(hex, 16) else {
                                return self.error("bad \\u escape");
                            };
                            self.pos += 4;
                            out.push(char::from_u32(code).unwrap_or('\u{fffd}'));
                        }
                        _ => return self.error("bad escape"),
                    }
                }
                _ => {
                    let rest = &self.text[self.pos..];
                    let next = rest.find(['"', '\\']).unwrap_or(rest.len());
                    out.push_str(&rest[..next]);
                    self.pos += next;
                }
            }
        }
        self.error("unterminated string")
    }

    fn number_text(&mut self) -> JResult<&'a str> {
        self.ws();
        let b = self.text.as_bytes();
        let start = self.pos;
        while self.pos < b.len()
            && matches!(b[self.pos], b'0'..=b'9' | b'-' | b'+' | b'.' | b'e' | b'E')
        {
            self.pos += 1;
        }
        if self.pos == start {
            return self.error("expected a number");
        }
        Ok(&self.text[start..self.pos])
    }

    /// A number as `f64`, correctly rounded.
    pub(crate) fn number(&mut self) -> JResult<f64> {
        let t = self.number_text()?;
        if let Some(v) = fast_decimal(t) {
            return Ok(v);
        }
        match t.parse::<f64>() {
            Ok(v) => Ok(v),
            Err(_) => self.error(format!("'{t}' is not a number")),
        }
    }

    /// An integer (`12`, or a float with no fraction such as `12.0`).
    pub(crate) fn int(&mut self) -> JResult<i64> {
        let t = self.number_text()?;
        if let Ok(v) = t.parse::<i64>() {
            return Ok(v);
        }
        match t.parse::<f64>() {
            Ok(v) if v.fract() == 0.0 && v.abs() < 9.0e15 => Ok(v as i64),
            _ => self.error(format!("'{t}' is not an integer")),
        }
    }

    /// `true` or `false`.
    pub(crate) fn bool(&mut self) -> JResult<bool> {
        self.ws();
        let rest = &self.text[self.pos..];
        if rest.starts_with("true") {
            self.pos += 4;
            Ok(true)
        } else if rest.starts_with("false") {
            self.pos += 5;
            Ok(false)
        } else {
            self.error("expected true or false")
        }
    }

    /// Consumes `null` if it is next.
    pub(crate) fn null(&mut self) -> bool {
        self.ws();
        if self.text[self.pos..].starts_with("null") {
            self.pos += 4;
            true
        } else {
            false
        }
    }

    fn enter(&mut self) -> JResult<()> {
        self.depth += 1;
        if self.depth > MAX_DEPTH {
            return self.error(format!("nested deeper than {MAX_DEPTH}"));
        }
        Ok(())
    }

    /// An object: `f(parser, key)` must read (or skip) each value.
    pub(crate) fn object(
        &mut self,
        mut f: impl FnMut(&mut Self, &str) -> JResult<()>,
    ) -> JResult<()> {
        self.eat(b'{')?;
        self.enter()?;
        if self.peek() == Some(b'}') {
            self.pos += 1;
            self.depth -= 1;
            return Ok(());
        }
        loop {
            let key = self.string()?;
            self.eat(b':')?;
            f(self, &key)?;
            match self.peek() {
                Some(b',') => self.pos += 1,
                Some(b'}') => {
                    self.pos += 1;
                    self.depth -= 1;
                    return Ok(());
                }
                _ => return self.error("expected ',' or '}' in an object"),
            }
        }
    }

    /// An array: `f(parser)` must read (or skip) each element.
    pub(crate) fn array(&mut self, mut f: impl FnMut(&mut Self) -> JResult<()>) -> JResult<()> {
        self.eat(b'[')?;
        self.enter()?;
        if self.peek() == Some(b']') {
            self.pos += 1;
            self.depth -= 1;
            return Ok(());
        }
        loop {
            f(self)?;
            match self.peek() {
                Some(b',') => self.pos += 1,
                Some(b']') => {
                    self.pos += 1;
                    self.depth -= 1;
                    return Ok(());
                }
                _ => return self.error("expected ',' or ']' in an array"),
            }
        }
    }

    /// Skips one value of any kind.
    pub(crate) fn skip(&mut self) -> JResult<()> {
        match self.peek() {
            Some(b'{') => self.object(|p, _| p.skip()),
            Some(b'[') => self.array(Self::skip),
            Some(b'"') => self.string().map(drop),
            Some(b't' | b'f') => self.bool().map(drop),
            Some(b'n') if self.null() => Ok(()),
            // A skipped number is checked for its characters, not converted.
            Some(_) => self.number_text().map(drop),
            None => self.error("expected a value, found the end"),
        }
    }

    /// Only whitespace may follow.
    pub(crate) fn end(&mut self) -> JResult<()> {
        match self.peek() {
            None => Ok(()),
            Some(_) => self.error("trailing characters after the JSON value"),
        }
    }
}

/// Powers of ten that are exact in `f64`.
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// Clinger's fast path for plain decimals (`-1560.88`): at most 15 significant
/// digits and at most 22 after the point, so the digits and the power of ten
/// are both exact and one IEEE division rounds correctly. `None` for anything
/// else (exponents, long mantissas), which the standard parser handles.
fn fast_decimal(t: &str) -> Option<f64> {
    let b = t.as_bytes();
    let (negative, digits) = match b.first()? {
        b'-' => (true, &b[1..]),
        _ => (false, b),
    };
    let (mut mantissa, mut count, mut scale, mut seen_point) = (0u64, 0usize, 0usize, false);
    for &c in digits {
        match c {
            b'0'..=b'9' => {
                mantissa = mantissa * 10 + u64::from(c - b'0');
                count += 1;
                scale += usize::from(seen_point);
            }
            b'.' if !seen_point => seen_point = true,
            _ => return None,
        }
    }
    if count == 0 || count > 15 || scale > 22 || (seen_point && scale == 0) {
        return None;
    }
    let v = mantissa as f64 / POW10[scale];
    Some(if negative { -v } else { v })
}

#[cfg(test)]
mod tests {
    use super::fast_decimal;

    #[test]
    fn fast_path_matches_the_standard_parser() {
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        for _ in 0..200_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let digits = (x % 15) as u32 + 1;
            let scale = ((x >> 8) % u64::from(digits + 1)) as usize;
            let m = (x >> 16) % 10u64.pow(digits);
            let s = m.to_string();
            let text = if scale == 0 || scale >= s.len() {
                s
            } else {
                format!("{}.{}", &s[..s.len() - scale], &s[s.len() - scale..])
            };
            for t in [text.clone(), format!("-{text}")] {
                let want: f64 = t.parse().expect("number");
                assert_eq!(
                    fast_decimal(&t).map(f64::to_bits),
                    Some(want.to_bits()),
                    "{t}"
                );
            }
        }
        for t in ["1e5", "1.", "12345678901234567", "-", "1.2.3", ""] {
            assert_eq!(fast_decimal(t), None, "{t}");
        }
    }
}
