//! Bounded echoes of user text in messages: a long line or value is cut to a window, so that an
//! error about an 18 MB one-line file prints a line, not the file.

/// The most chars of one quoted value a message repeats (longer ones keep their head and tail).
pub const MAX_QUOTED_CHARS: usize = 60;

/// The most chars of a source line an error's snippet shows.
pub const MAX_SNIPPET_CHARS: usize = 100;

/// `s` itself when it has at most `max` chars; otherwise its head and tail around `…`, `max`
/// chars in all (at least 3).
#[must_use]
pub fn clip(s: &str, max: usize) -> String {
    let max = max.max(3);
    let n = s.chars().count();
    if n <= max {
        return s.to_string();
    }
    let head = (max - 1) / 2;
    let tail = max - 1 - head;
    let mut out: String = s.chars().take(head).collect();
    out.push('…');
    out.extend(s.chars().skip(n - tail));
    out
}

/// Every `` `quoted` `` span of `message` clipped to [`MAX_QUOTED_CHARS`].
#[must_use]
pub fn clip_quoted(message: &str) -> String {
    let mut out = String::with_capacity(message.len().min(4096));
    let mut parts = message.split('`');
    if let Some(first) = parts.next() {
        out.push_str(first);
    }
    for (i, part) in parts.enumerate() {
        out.push('`');
        // Odd pieces (0, 2, … after the first) sit between an opening and a closing backtick.
        if i % 2 == 0 {
            out.push_str(&clip(part, MAX_QUOTED_CHARS));
        } else {
            out.push_str(part);
        }
    }
    out
}

/// A window of at most about [`MAX_SNIPPET_CHARS`] chars of `line` around the 0-based char
/// `column`, marked with `…` where cut; returns it with the column and underline length
/// (`len` chars from `column`, at least 1) inside the window.
#[must_use]
pub fn window(line: &str, column: usize, len: usize) -> (String, usize, usize) {
    let n = line.chars().count();
    let column = column.min(n);
    if n <= MAX_SNIPPET_CHARS + 20 {
        let room = n.saturating_sub(column).max(1);
        return (line.to_string(), column, len.clamp(1, room));
    }
    // A little context before the column, the rest after it.
    let start = column.saturating_sub(MAX_SNIPPET_CHARS / 3);
    let end = (start + MAX_SNIPPET_CHARS).min(n);
    let start = end.saturating_sub(MAX_SNIPPET_CHARS).min(start);
    let mut text = String::new();
    let mut caret = column - start;
    if start > 0 {
        text.push('…');
        caret += 1;
    }
    text.extend(line.chars().skip(start).take(end - start));
    if end < n {
        text.push('…');
    }
    let room = end.saturating_sub(column).max(1);
    (text, caret, len.clamp(1, room))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_text_is_kept() {
        assert_eq!(clip("abc", 60), "abc");
        assert_eq!(clip_quoted("unknown `a` (allowed: `b`)"), "unknown `a` (allowed: `b`)");
        assert_eq!(window("radius = -1.5", 9, 4), ("radius = -1.5".to_string(), 9, 4));
    }

    #[test]
    fn long_text_keeps_head_and_tail() {
        let s: String = ('a'..='z').cycle().take(1000).collect();
        let c = clip(&s, 11);
        assert_eq!(c.chars().count(), 11);
        assert!(c.starts_with("abcde…") && c.ends_with(&s[995..]), "{c}");
        let m = clip_quoted(&format!("bad `{s}` here"));
        assert!(m.len() < 100 && m.starts_with("bad `") && m.ends_with("` here"), "{m}");
    }

    #[test]
    fn a_long_line_shows_a_window_with_the_caret_on_the_same_char() {
        let line: String = (0..100_000).map(|i| char::from(b'a' + (i % 26) as u8)).collect();
        for column in [0, 10, 5000, 99_990, 100_000] {
            let (text, caret, len) = window(&line, column, 7);
            assert!(text.chars().count() <= MAX_SNIPPET_CHARS + 2, "{column}");
            assert!(len >= 1 && caret + len <= text.chars().count() + 1, "{column}");
            if column < line.len() {
                let shown = text.chars().nth(caret).unwrap();
                assert_eq!(shown, line.chars().nth(column).unwrap(), "{column}");
            }
        }
    }
}
