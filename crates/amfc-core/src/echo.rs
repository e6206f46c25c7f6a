//! A user's text as a message repeats it: a CSV header or cell, an unknown key or kind, a path.
//! Whatever its length, a message repeats at most [`MAX_ECHO_CHARS`] characters of it and says
//! how long it was ([`clip`], [`quoted`]), so a message stays one readable line and never pours
//! out a file it was given by mistake (a binary, `/proc/self/environ`).

use std::borrow::Cow;

/// The most characters of a user's text a message repeats.
pub const MAX_ECHO_CHARS: usize = 200;

/// `text` whole when it has at most [`MAX_ECHO_CHARS`] characters, else its first
/// [`MAX_ECHO_CHARS`] and its length: `xxx... (1000 characters)`.
///
/// ```
/// use amfc_core::echo::clip;
/// assert_eq!(clip("plant.mass_kg"), "plant.mass_kg");
/// let long = "x".repeat(1000);
/// assert_eq!(clip(&long), format!("{}... (1000 characters)", "x".repeat(200)));
/// ```
pub fn clip(text: &str) -> Cow<'_, str> {
    match text.char_indices().nth(MAX_ECHO_CHARS) {
        None => Cow::Borrowed(text),
        Some((end, _)) => Cow::Owned(format!(
            "{}... ({} characters)",
            &text[..end],
            text.chars().count()
        )),
    }
}

/// `text` quoted as Rust's `{:?}` quotes it (`"abc"`, with escapes), clipped like [`clip`]:
/// `"xxx"... (1000 characters)`.
///
/// ```
/// use amfc_core::echo::quoted;
/// assert_eq!(quoted("a\"b"), r#""a\"b""#);
/// assert!(quoted(&"y".repeat(500)).ends_with("\"... (500 characters)"));
/// ```
pub fn quoted(text: &str) -> String {
    match text.char_indices().nth(MAX_ECHO_CHARS) {
        None => format!("{text:?}"),
        Some((end, _)) => format!(
            "{:?}... ({} characters)",
            &text[..end],
            text.chars().count()
        ),
    }
}

/// `message` with every span between backticks (how serde names a key: ``unknown field
/// `mas_kg` ``) longer than [`MAX_ECHO_CHARS`] clipped like [`clip`]; the rest as it is.
pub fn clip_backticked(message: &str) -> Cow<'_, str> {
    let mut parts = message.split('`');
    let long = message
        .split('`')
        .skip(1)
        .step_by(2)
        .any(|s| s.chars().nth(MAX_ECHO_CHARS).is_some());
    if !long {
        return Cow::Borrowed(message);
    }
    let mut out = String::from(parts.next().unwrap_or(""));
    for (i, part) in parts.enumerate() {
        out.push('`');
        if i % 2 == 0 {
            out.push_str(&clip(part));
        } else {
            out.push_str(part);
        }
    }
    Cow::Owned(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_text_is_cut_to_the_bound_with_its_length_and_short_text_kept() {
        let exact = "z".repeat(MAX_ECHO_CHARS);
        assert_eq!(clip(&exact), exact);
        assert_eq!(quoted(&exact), format!("{exact:?}"));
        let over = "é".repeat(MAX_ECHO_CHARS + 1);
        assert_eq!(
            clip(&over),
            format!("{}... (201 characters)", "é".repeat(200))
        );
        let message = format!("unknown field `{}`, expected `mass_kg`", "k".repeat(300));
        assert_eq!(
            clip_backticked(&message),
            format!(
                "unknown field `{}... (300 characters)`, expected `mass_kg`",
                "k".repeat(200)
            )
        );
        assert_eq!(clip_backticked("unknown field `a`"), "unknown field `a`");
    }
}
