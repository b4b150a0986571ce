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

/// Whether one error of a chain is about how the tool was called: ours, or a library error that
/// says so of itself.
fn is_usage(e: &(dyn std::error::Error + 'static)) -> bool {
    use gesture_core::eval::EvalError;
    use gesture_core::motion::capture::CaptureError;
    use gesture_core::motion::SaveError;
    use gesture_core::output::OutputError;
    e.is::<UsageError>()
        || e.downcast_ref::<OutputError>()
            .is_some_and(OutputError::is_usage)
        || e.downcast_ref::<SaveError>()
            .is_some_and(SaveError::is_usage)
        || e.downcast_ref::<CaptureError>()
            .is_some_and(CaptureError::is_usage)
        || e.downcast_ref::<gesture_core::rig::RigError>()
            .is_some_and(gesture_core::rig::RigError::is_usage)
        || e.downcast_ref::<EvalError>()
            .is_some_and(EvalError::is_usage)
        || e.downcast_ref::<gesture_render::RenderError>()
            .is_some_and(gesture_render::RenderError::is_usage)
        || e.downcast_ref::<gesture_server::ServerError>()
            .is_some_and(gesture_server::ServerError::is_usage)
}

/// 2 when the chain holds a usage error, else 1.
pub fn exit_code(e: &anyhow::Error) -> u8 {
    if e.chain().any(is_usage) {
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
