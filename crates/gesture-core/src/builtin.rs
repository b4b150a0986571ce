//! The model compiled into the library: the bundle in `models/default/` (the authors' English
//! Aud2Repr2Pose model, imported; see its MODEL_CARD.md). Cargo feature `builtin-model`.

use crate::bundle::{Bundle, BundleError};

macro_rules! model_file {
    ($name:literal) => {
        (
            $name,
            include_bytes!(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../models/default/",
                $name
            )) as &[u8],
        )
    };
}

static FILES: &[(&str, &[u8])] = &[
    model_file!("bundle.json"),
    model_file!("speech_encoder.onnx"),
    model_file!("motion_decoder.onnx"),
];

/// Loads the built-in model (validated like any bundle; an error means a damaged build).
pub(crate) fn bundle() -> Result<Bundle, BundleError> {
    Bundle::from_embedded(FILES)
}

impl Bundle {
    /// The model built into the library (cargo feature `builtin-model`, on by default).
    pub fn builtin() -> Result<Bundle, BundleError> {
        bundle()
    }
}

#[cfg(test)]
mod tests {
    use crate::bundle::Bundle;
    use crate::generate::{GenerateOptions, Generator, Speech};
    use crate::test_pool as pool;
    use ndarray::Array2;
    use std::sync::mpsc;
    use std::time::Duration;

    /// Feature rows of the model's width, varied so that the motion is not still.
    fn features(frames: usize) -> Array2<f32> {
        Array2::from_shape_fn((frames, 30), |(i, j)| {
            ((i * 7 + j * 13) as f32 * 0.37).sin() * if j == 0 { 8.0 } else { 1.5 }
        })
    }

    fn positions(generator: &Generator, feats: &Array2<f32>) -> Vec<u64> {
        let motion = generator
            .generate(Speech::Features(feats.view()), &GenerateOptions::default())
            .expect("motion");
        motion.rows().iter().map(|v| v.to_bits()).collect()
    }

    #[test]
    fn networks_prepared_on_their_own_thread_give_the_motion_of_networks_prepared_at_load() {
        let feats = features(150);
        // Outside a pool (and in a pool of one thread) the networks are prepared at load.
        let at_load = Bundle::builtin().expect("the built-in model");
        assert!(!at_load.prepared_later());
        assert!(!pool(1).install(|| Bundle::builtin()
            .expect("the built-in model")
            .prepared_later()));
        let want = positions(&Generator::new(at_load), &feats);
        let got = pool(2).install(|| {
            let bundle = Bundle::builtin().expect("the built-in model");
            assert!(bundle.prepared_later());
            positions(&Generator::new(bundle), &feats)
        });
        assert_eq!(got, want);
    }

    #[test]
    fn first_uses_racing_the_preparing_thread_do_not_wait_for_ever() {
        // As the CLI does: the model loaded in one call into the pool, the inputs handed to it in
        // the next, two at a time, while the networks may still be in preparation. A thread that
        // prepares them must never take up a task that waits for them. On a watchdog, so that a
        // deadlock fails the test instead of hanging it.
        let (done, finished) = mpsc::channel();
        std::thread::spawn(move || {
            let feats = features(70);
            let threads = pool(2);
            for _ in 0..400 {
                let generator = threads
                    .install(|| Generator::new(Bundle::builtin().expect("the built-in model")));
                let (a, b) = threads.install(|| {
                    rayon::join(
                        || positions(&generator, &feats),
                        || positions(&generator, &feats),
                    )
                });
                assert_eq!(a, b);
            }
            let _ = done.send(());
        });
        finished
            .recv_timeout(Duration::from_secs(240))
            .expect("400 loads and first uses within four minutes");
    }
}
