//! Untrusted text made safe for a terminal: strings that come from outside (an endpoint's answer, a bag's frame
//! ids and topic names, a table cell) may hold control characters that move the cursor, recolour or clear the
//! screen (ANSI escapes), or reorder what is shown (bidi overrides). [`printable`] writes each as a visible
//! escape, `\u{1b}` style, keeping newlines and tabs where a message has them. [`number`] keeps a number a
//! message quotes short.

use std::borrow::Cow;
use std::fmt::Write as _;

/// Whether `c` is a character a terminal acts on rather than shows: C0 controls (but newline and tab), DEL, C1
/// controls, and the bidi embeddings, overrides and isolates (U+202A–U+202E, U+2066–U+2069), and the line and
/// paragraph separators.
pub fn is_unsafe(c: char) -> bool {
    (c.is_control() && c != '\n' && c != '\t')
        || matches!(c, '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}' | '\u{2028}' | '\u{2029}')
}

/// A number for a message: plain when it reads well, in scientific notation when it would run to many digits
/// (`1e300`, not three hundred of them).
pub fn number(x: f64) -> String {
    if x.is_finite() && (x == 0.0 || (1e-6..1e9).contains(&x.abs())) { format!("{x}") } else { format!("{x:e}") }
}

/// `text` with every [`is_unsafe`] character written as `\u{XX}` (borrowed when there is none).
pub fn printable(text: &str) -> Cow<'_, str> {
    if !text.chars().any(is_unsafe) {
        return Cow::Borrowed(text);
    }
    let mut out = String::with_capacity(text.len() + 8);
    for c in text.chars() {
        if is_unsafe(c) {
            let _ = write!(out, "\\u{{{:x}}}", u32::from(c));
        } else {
            out.push(c);
        }
    }
    Cow::Owned(out)
}

/// [`printable`] for a single-line value (a table cell): newlines and tabs are escaped too.
pub fn printable_cell(text: &str) -> Cow<'_, str> {
    if !text.chars().any(|c| is_unsafe(c) || c == '\n' || c == '\t') {
        return Cow::Borrowed(text);
    }
    let mut out = String::with_capacity(text.len() + 8);
    for c in text.chars() {
        match c {
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            c if is_unsafe(c) => {
                let _ = write!(out, "\\u{{{:x}}}", u32::from(c));
            }
            c => out.push(c),
        }
    }
    Cow::Owned(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_ansi_c1_and_bidi_and_keeps_plain_text() {
        assert!(matches!(printable("a plain line\nand\ttab"), Cow::Borrowed(_)));
        assert_eq!(printable("red \u{1b}[31mtext\u{7}"), "red \\u{1b}[31mtext\\u{7}");
        assert_eq!(printable("x\u{9b}2Jy"), "x\\u{9b}2Jy");
        assert_eq!(printable("abc\u{202e}fed"), "abc\\u{202e}fed");
        assert_eq!(printable_cell("two\nlines\u{2067}"), "two\\nlines\\u{2067}");
    }

    #[test]
    fn a_number_stays_short() {
        assert_eq!(number(1e300), "1e300");
        assert_eq!(number(-1.5), "-1.5");
        assert_eq!(number(0.0), "0");
        assert_eq!(number(2.5e-9), "2.5e-9");
        assert_eq!(number(f64::NAN), "NaN");
    }
}
