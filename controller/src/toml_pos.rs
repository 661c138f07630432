//! Positions in TOML text for error messages: every file format of the project (models, rig
//! presets, scenarios, golden metrics) names the line and column of what is wrong.

/// Line and column (1-based) of a byte offset in `text`. An offset past the end is the end.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..floor_char_boundary(text, offset.min(text.len()))];
    let line = before.matches('\n').count() + 1;
    let column = before
        .rfind('\n')
        .map_or(before.len(), |p| before.len() - p - 1)
        + 1;
    (line, column)
}

/// Line and column (1-based) where a TOML parse error starts in `text` (1:1 when the error has no
/// position).
pub fn error_line_col(text: &str, e: &toml::de::Error) -> (usize, usize) {
    e.span().map_or((1, 1), |s| line_col(text, s.start))
}

/// Line and column (1-based) of a top-level key's value in `text`, or of an element of it:
/// `field` is `name`, `name[i]` or `name[i][j]` (as model errors name them). `None` when the text
/// does not parse or has no such key.
pub fn key_line_col(text: &str, field: &str) -> Option<(usize, usize)> {
    use toml::de::{DeTable, DeValue};
    let mut parts = field.split('[');
    let name = parts.next()?;
    let root = DeTable::parse(text).ok()?;
    let (_, mut value) = root
        .get_ref()
        .iter()
        .find(|(k, _)| k.get_ref().as_ref() == name)?;
    for index in parts {
        let i: usize = index.trim_end_matches(']').parse().ok()?;
        match value.get_ref() {
            DeValue::Array(items) => value = items.get(i)?,
            _ => break,
        }
    }
    Some(line_col(text, value.span().start))
}

/// A parser's message cut to a readable length (a wrong-typed value is quoted in it in full).
pub fn short_message(message: &str) -> String {
    const MAX: usize = 200;
    let m = message.trim().replace('\n', "; ");
    if m.chars().count() <= MAX {
        return m;
    }
    let head: String = m.chars().take(MAX).collect();
    format!("{head}… ({} bytes)", m.len())
}

/// The largest char boundary at or before `i` (`str::floor_char_boundary` is unstable).
fn floor_char_boundary(text: &str, mut i: usize) -> usize {
    while !text.is_char_boundary(i) {
        i -= 1;
    }
    i
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_and_columns_are_one_based() {
        let t = "a = 1\nbb = 2\n";
        assert_eq!(line_col(t, 0), (1, 1));
        assert_eq!(line_col(t, 6), (2, 1));
        assert_eq!(line_col(t, 8), (2, 3));
        assert_eq!(line_col(t, 100), (3, 1));
        let e = toml::from_str::<toml::Table>("a = 1\nb = \n").unwrap_err();
        assert_eq!(error_line_col("a = 1\nb = \n", &e).0, 2);
    }

    #[test]
    fn keys_and_elements_are_located() {
        let t = "a = 1\ntheta = [\n  [1.0, 2.0],\n  [3.0, 4.0],\n]\n";
        assert_eq!(key_line_col(t, "a"), Some((1, 5)));
        assert_eq!(key_line_col(t, "theta[1]"), Some((4, 3)));
        assert_eq!(key_line_col(t, "theta[1][1]"), Some((4, 9)));
        assert_eq!(key_line_col(t, "nope"), None);
        assert!(short_message(&"x".repeat(1 << 20)).len() < 260);
    }
}
