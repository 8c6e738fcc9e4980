//! The error type shared by the file formats.

use std::path::PathBuf;

/// Why a file could not be read or written; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// The file could not be opened or read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The file could not be created, written or renamed into place.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The file was read but its content is not what was expected.
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong, in words.
        message: String,
    },
}

impl IoError {
    /// A format error for `path`.
    pub fn format(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Self::Format {
            path: path.into(),
            message: message.into(),
        }
    }
}

/// The message of `err` followed by those of its causes, each said once: the form the
/// command-line tools print. Errors here name their cause in their own message and also
/// return it as their `source` (so that callers can inspect it), and `anyhow`'s contexts
/// name only what failed; printing every link of the chain would repeat the first kind, and
/// printing only the top would lose the second kind's cause.
pub fn chain_message(err: &(dyn std::error::Error + 'static)) -> String {
    let mut message = err.to_string();
    let mut cause = err.source();
    while let Some(c) = cause {
        let text = c.to_string();
        if !message.contains(&text) {
            message.push_str(": ");
            message.push_str(&text);
        }
        cause = c.source();
    }
    message
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cause_already_in_the_message_is_not_repeated_and_one_that_is_not_is_added() {
        let read = IoError::Read { path: "a.ply".into(), source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such file") };
        assert_eq!(chain_message(&read), "cannot read a.ply: no such file");
        let wrapped = anyhow::Error::new(std::io::Error::new(std::io::ErrorKind::NotFound, "no such file")).context("cannot read b.json");
        assert_eq!(chain_message(wrapped.as_ref()), "cannot read b.json: no such file");
    }
}
