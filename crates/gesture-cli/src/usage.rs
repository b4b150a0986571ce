//! Usage/setup errors (exit code 2), told apart from failed inputs (exit code 1).

use std::fmt;

/// An error in how the tool was called or set up (bad flag values, an output that exists).
#[derive(Debug)]
pub struct UsageError(pub String);

impl fmt::Display for UsageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UsageError {}

/// A usage error as an `anyhow::Error`.
pub fn usage(msg: impl Into<String>) -> anyhow::Error {
    anyhow::Error::new(UsageError(msg.into()))
}

/// 2 when the chain holds a [`UsageError`] or a drawing's usage error, else 1.
pub fn exit_code(e: &anyhow::Error) -> u8 {
    let drawing_usage = |c: &(dyn std::error::Error + 'static)| {
        c.downcast_ref::<gesture_render::RenderError>()
            .is_some_and(gesture_render::RenderError::is_usage)
    };
    if e.chain().any(|c| c.is::<UsageError>() || drawing_usage(c)) {
        2
    } else {
        1
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use gesture_render::RenderError;

    #[test]
    fn drawing_errors_keep_their_exit_codes() {
        let rows = anyhow::Error::new(RenderError::NoSheetFrames).context("rendering a.png");
        assert_eq!(exit_code(&rows), 2);
        let empty = RenderError::EmptyMotion {
            path: "a.npy".into(),
        };
        assert_eq!(exit_code(&anyhow::Error::new(empty)), 1);
        assert_eq!(exit_code(&usage("--force")), 2);
    }
}
