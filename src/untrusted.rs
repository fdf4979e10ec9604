//! Text that came from outside (a file's header, a user's flag, a server's reply) as a message
//! may repeat it: control characters escaped, so that no input can move the terminal's cursor,
//! clear it or hide what follows; and, where quoted, capped. Pure CPU.

/// `text` with every control character escaped (`\u{0}`, `\n`, `\u{1b}` …).
pub fn escape(text: &str) -> String {
    if !text.chars().any(char::is_control) {
        return text.to_string();
    }
    text.chars()
        .flat_map(|c| match c {
            c if c.is_control() => c.escape_default().collect::<Vec<_>>(),
            c => vec![c],
        })
        .collect()
}

/// `escape`, but line breaks kept: for a whole message that may span lines.
pub fn escape_lines(text: &str) -> String {
    text.split('\n').map(escape).collect::<Vec<_>>().join("\n")
}

/// The most characters of input an error quotes.
pub const QUOTE_LIMIT: usize = 200;

/// `text` as an error quotes it: control characters escaped (`\0`, `\n`, `\u{1b}` …, so a
/// hostile file cannot move the terminal's cursor or hide text), at most `QUOTE_LIMIT`
/// characters, with how many were left out. Every message that repeats what a file or a user
/// wrote goes through it.
pub fn quote(text: &str) -> String {
    let count = text.chars().count();
    let head: String = text.chars().take(QUOTE_LIMIT).collect();
    let escaped = escape(&head);
    match count <= QUOTE_LIMIT {
        true => escaped,
        false => format!("{escaped}… ({} more characters)", count - QUOTE_LIMIT),
    }
}

/// `bytes` as an error quotes them: decoded as UTF-8 where they are (invalid sequences as
/// U+FFFD), then as `quote`.
pub fn quote_bytes(bytes: &[u8]) -> String {
    quote(&String::from_utf8_lossy(bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quotes_escape_what_a_terminal_would_obey() {
        assert_eq!(quote("a\0b\x1b[2Jc"), "a\\u{0}b\\u{1b}[2Jc");
        assert_eq!(quote_bytes(b"ok\xff\n"), "ok\u{fffd}\\n");
    }

    #[test]
    fn quotes_are_capped() {
        assert_eq!(quote("short"), "short");
        let long = "x".repeat(10_000);
        let q = quote(&long);
        assert!(
            q.len() < 300 && q.ends_with("(9800 more characters)"),
            "{q}"
        );
    }

    #[test]
    fn plain_text_is_left_as_it_is() {
        assert_eq!(
            escape("dim[0] = 8: a rank in 1..=7 × ü"),
            "dim[0] = 8: a rank in 1..=7 × ü"
        );
    }
}
