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

/// The error and its causes in one line, `outer: cause: …`, as `{:#}` prints them, except that a
/// cause already written into an outer message (the libraries' `{path}: cannot read: {source}`)
/// is not printed a second time.
pub fn message(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if out.is_empty() {
            out = text;
        } else if !out.contains(&text) {
            out.push_str(": ");
            out.push_str(&text);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use gesture_render::RenderError;

    #[test]
    fn a_cause_in_the_outer_message_is_printed_once() {
        let read = gesture_features::FeatureError::Io {
            path: "talk.wav".into(),
            source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"),
        };
        let e = anyhow::Error::new(read).context("1 of 1 inputs");
        assert_eq!(
            message(&e),
            "1 of 1 inputs: talk.wav: cannot read: no such file"
        );
        let plain = anyhow::anyhow!("disk full").context("writing out.bvh");
        assert_eq!(message(&plain), "writing out.bvh: disk full");
    }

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
