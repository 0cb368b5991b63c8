//! [`CliError`]: the one error of the command line and its engine — what it is about (a file,
//! an output, `<stdin>`) and what went wrong, shown as `SUBJECT: error: MESSAGE`.

use std::fmt;

use softex::SceneError;

/// A failure, with the file or output it is about.
///
/// Displays as `SUBJECT: error: MESSAGE`, or `error: MESSAGE` where there is no subject (the
/// process itself: standard output, the interrupt handler). The binary prints it to standard
/// error and exits with status 1.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CliError {
    subject: Option<String>,
    message: String,
    cancelled: bool,
}

impl CliError {
    /// An error about `subject` (a file name, an output, `<stdin>:LINE`).
    pub fn new(subject: impl fmt::Display, message: impl Into<String>) -> CliError {
        CliError { subject: Some(subject.to_string()), message: message.into(), cancelled: false }
    }

    /// An error about nothing in particular (`error: MESSAGE`).
    pub fn general(message: impl Into<String>) -> CliError {
        CliError { subject: None, message: message.into(), cancelled: false }
    }

    /// Work on `subject` stopped because the caller asked (a cancel flag); `message` says what
    /// was kept.
    pub fn cancelled(subject: impl fmt::Display, message: impl Into<String>) -> CliError {
        CliError { cancelled: true, ..CliError::new(subject, message) }
    }

    /// What the error is about, if anything.
    #[must_use]
    pub fn subject(&self) -> Option<&str> {
        self.subject.as_deref()
    }

    /// What went wrong (may span several lines).
    #[must_use]
    pub fn message(&self) -> &str {
        &self.message
    }

    /// Whether the work was cancelled rather than failed ([`CliError::cancelled`]).
    #[must_use]
    pub fn is_cancelled(&self) -> bool {
        self.cancelled
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.subject {
            Some(subject) => write!(f, "{subject}: error: {}", self.message),
            None => write!(f, "error: {}", self.message),
        }
    }
}

impl std::error::Error for CliError {}

/// A scene file's error, located: the subject is `FILE:LINE:COLUMN` (or `FILE`), the message
/// the field, the reason and the quoted source, exactly as [`SceneError`] displays them.
impl From<SceneError> for CliError {
    fn from(e: SceneError) -> CliError {
        let subject =
            if e.line > 0 { format!("{}:{}:{}", e.origin, e.line, e.column) } else { e.origin.clone() };
        let text = e.to_string();
        match text.strip_prefix(&subject).and_then(|rest| rest.strip_prefix(": error: ")) {
            Some(message) => CliError::new(subject, message),
            // Not the documented form: keep the subject-less text rather than repeat a prefix.
            None => CliError::general(text),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_forms() {
        assert_eq!(CliError::new("out.ply", "it broke").to_string(), "out.ply: error: it broke");
        assert_eq!(CliError::general("no stdout").to_string(), "error: no stdout");
        let c = CliError::cancelled("x.gif", "interrupted: no output written");
        assert!(c.is_cancelled());
        assert_eq!(c.to_string(), "x.gif: error: interrupted: no output written");
    }

    #[test]
    fn scene_errors_keep_their_text() {
        for src in ["[[key]]\nposition = [0.0, 0.8\nradius = 1.5\n", "[[key]]\nradius = -1\n", "magic = -1\n"]
        {
            let e = softex::Animation::parse(src, "s.toml", softex::SceneSyntax::Toml).err().unwrap();
            let text = e.to_string();
            let c = CliError::from(e);
            assert_eq!(c.to_string(), text);
            assert!(c.subject().unwrap().starts_with("s.toml"), "{c:?}");
        }
    }
}
