//! A bundle's networks, prepared at load or on a thread of their own while the caller goes on.

use std::path::PathBuf;
use std::sync::{Arc, Mutex, OnceLock};
use std::thread::JoinHandle;

use super::BundleError;
use crate::network::{Dense, NetworkError, SpeechNet};

/// The speech network and the motion decoder, ready to run.
pub(crate) struct Networks {
    pub speech: SpeechNet,
    pub decoder: Option<Dense>,
}

type Made<T = Networks> = Result<T, BundleError>;

/// Networks already prepared, or being prepared on a thread of their own.
pub(crate) enum Prepared {
    Ready(Networks),
    Later {
        /// The preparing thread, until the first use joins it.
        thread: Mutex<Option<JoinHandle<Made>>>,
        networks: OnceLock<Result<Networks, Arc<BundleError>>>,
        /// Named in the error of a thread that did not finish.
        path: PathBuf,
    },
}

impl Prepared {
    /// Networks `make` prepares on a new thread, so that the caller can go on (the first use
    /// waits for them); prepared here if no thread can be started. The thread is an operating
    /// system thread, not a task on the pool: a pool thread waiting for the networks in
    /// `rayon::join` could take up the very task that waits for them. So `make` must not use the
    /// pool either. `path` names the bundle in the error of a thread that panicked.
    pub fn on_a_thread(
        make: impl Fn() -> Made + Send + Sync + 'static,
        path: PathBuf,
    ) -> Made<Self> {
        let make = Arc::new(make);
        let task = Arc::clone(&make);
        match std::thread::Builder::new()
            .name("gesture-model".into())
            .spawn(move || task())
        {
            Ok(thread) => Ok(Self::Later {
                thread: Mutex::new(Some(thread)),
                networks: OnceLock::new(),
                path,
            }),
            Err(_) => make().map(Self::Ready),
        }
    }

    /// The networks, once prepared (the first use waits for the preparing thread).
    pub fn get(&self) -> Result<&Networks, Arc<BundleError>> {
        match self {
            Self::Ready(n) => Ok(n),
            Self::Later {
                thread,
                networks,
                path,
            } => networks
                .get_or_init(|| {
                    let handle = thread.lock().ok().and_then(|mut t| t.take());
                    let made = match handle.map(JoinHandle::join) {
                        Some(Ok(made)) => made,
                        _ => Err(BundleError::Network {
                            path: path.clone(),
                            source: NetworkError::Tract(
                                "the thread preparing the networks stopped".into(),
                            ),
                        }),
                    };
                    made.map_err(Arc::new)
                })
                .as_ref()
                .map_err(Arc::clone),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn failing() -> Made {
        Err(BundleError::Missing {
            path: PathBuf::from("<built-in model>/speech_encoder.onnx"),
        })
    }

    #[test]
    fn an_error_of_the_preparing_thread_is_met_at_every_use() {
        let prepared = Prepared::on_a_thread(failing, PathBuf::from("x")).unwrap();
        assert!(matches!(prepared, Prepared::Later { .. }));
        for _ in 0..2 {
            let e = prepared.get().err().expect("the thread's error");
            assert!(matches!(*e, BundleError::Missing { .. }), "{e}");
            assert!(e.to_string().contains("speech_encoder.onnx"), "{e}");
        }
    }

    #[test]
    fn a_thread_that_panicked_is_an_error_naming_the_bundle() {
        let make = || -> Made { panic!("preparing failed") };
        let prepared =
            Prepared::on_a_thread(make, PathBuf::from("<built-in model>/bundle.json")).unwrap();
        let e = prepared.get().err().expect("an error");
        let text = e.to_string();
        assert!(
            text.contains("<built-in model>/bundle.json") && text.contains("stopped"),
            "{text}"
        );
    }
}
