//! The three generation pipelines: audio → features → speech network → (motion decoder) →
//! de-normalised joint positions → post-processing → [`Motion`].

use crate::bundle::{Bundle, System};
use crate::motion::{Motion, MotionError, Provenance};
use crate::network::NetworkError;
use crate::postprocess::{PostProcess, PostProcessError, Smoothing};
use gesture_features::bandfill::{fill_empty_band, BandFilled, DEFAULT_LEVEL_DB};
use gesture_features::resample::{resample, Resampled};
use gesture_features::source::{Kept, Source};
use gesture_features::FileSource;
use gesture_features::{extract_from, Audio, AudioLimits, Extractor, FeatureError, Features};
use ndarray::{s, Array2, ArrayView2, Axis};
use std::path::Path;

/// Errors of generation.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum GenerateError {
    /// Decoding or feature extraction failed (a bad file, audio too short, …).
    #[error(transparent)]
    Features(#[from] FeatureError),
    /// Feature rows given directly do not have the model's width.
    #[error("{got} feature columns, the model takes {expected}")]
    FeatureWidth {
        /// The model's feature dimensions.
        expected: usize,
        /// Columns given.
        got: usize,
    },
    /// A network failed to run.
    #[error("model: {0}")]
    Network(#[from] NetworkError),
    /// The built-in model's networks, prepared while its first input's features were
    /// computed, could not be prepared (a damaged build).
    #[error("model: {0}")]
    Model(#[from] std::sync::Arc<crate::bundle::BundleError>),
    /// Post-processing failed (bad parameters, too few frames for the smoother).
    #[error(transparent)]
    PostProcess(#[from] PostProcessError),
    /// The positions do not fit the model's skeleton.
    #[error("the model's motion: {0}")]
    Motion(#[from] MotionError),
}

impl GenerateError {
    /// The file the error is about, when it names one (decoding errors do).
    pub fn path(&self) -> Option<&Path> {
        match self {
            GenerateError::Features(f) => f.path(),
            _ => None,
        }
    }
}

/// What to generate from.
#[non_exhaustive]
pub enum Speech<'a> {
    /// An audio file, read in passes so that memory does not grow with its length.
    File {
        /// The file (WAV, FLAC, MP3, Ogg, …; the format is read from the content).
        path: &'a Path,
        /// Limits the file is checked against before anything is allocated from it.
        limits: AudioLimits,
    },
    /// Decoded mono audio.
    Audio(&'a Audio),
    /// A re-readable source of audio ([`gesture_features::source`]), read in passes.
    Source(&'a mut dyn Source),
    /// Features already computed with the model's configuration (`[frames, dims]`).
    Features(ArrayView2<'a, f32>),
}

impl std::fmt::Debug for Speech<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Speech::File { path, .. } => f.debug_tuple("File").field(path).finish(),
            Speech::Audio(a) => f.debug_tuple("Audio").field(&a.sample_rate).finish(),
            Speech::Source(_) => f.write_str("Source"),
            Speech::Features(x) => f.debug_tuple("Features").field(&x.dim()).finish(),
        }
    }
}

impl<'a> From<&'a Path> for Speech<'a> {
    fn from(path: &'a Path) -> Self {
        Speech::File {
            path,
            limits: AudioLimits::DEFAULT,
        }
    }
}

impl<'a> From<&'a std::path::PathBuf> for Speech<'a> {
    fn from(path: &'a std::path::PathBuf) -> Self {
        Speech::from(path.as_path())
    }
}

impl<'a> From<&'a Audio> for Speech<'a> {
    fn from(audio: &'a Audio) -> Self {
        Speech::Audio(audio)
    }
}

/// How [`Generator::generate`] runs. The defaults give what the model's authors intended: the
/// bundle's own post-processing, a noise floor in the empty band of band-limited audio.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GenerateOptions {
    /// Hip-centring on or off, overriding the bundle's default (default `None`: the bundle's).
    pub hip_center: Option<bool>,
    /// Smoothing, overriding the bundle's default (default `None`: the bundle's).
    pub smooth: Option<Smoothing>,
    /// Whether audio below the model's sample rate gets a noise floor in its empty band after
    /// upsampling (default true; see [`gesture_features::bandfill`] and the model card).
    pub band_fill: bool,
    /// Give the de-normalised network output with no post-processing at all, for checks
    /// (default false).
    pub raw: bool,
}

impl Default for GenerateOptions {
    fn default() -> Self {
        Self {
            hip_center: None,
            smooth: None,
            band_fill: true,
            raw: false,
        }
    }
}

impl GenerateOptions {
    /// The post-processing to apply on a model whose default is `model`: `None` when `raw`.
    pub fn postprocess(&self, model: &PostProcess) -> Option<PostProcess> {
        if self.raw {
            return None;
        }
        let mut p = *model;
        if let Some(h) = self.hip_center {
            p.hip_center = h;
        }
        if let Some(s) = self.smooth {
            p.smooth = s;
        }
        Some(p)
    }
}

/// Runs a bundle on speech. Holds no per-call state: share one across threads (or hand an
/// `Arc<Generator>` to each [`crate::Stream`]).
///
/// ```
/// use gesture_core::{GenerateOptions, Generator};
/// use gesture_features::Audio;
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// let generator = Generator::builtin()?;
/// // Two seconds of a 44.1 kHz tone with a pitch glide stand in for speech here.
/// let samples: Vec<f32> = (0..88_200)
///     .map(|i| {
///         let t = i as f32 / 44_100.0;
///         0.3 * (2.0 * std::f32::consts::PI * (120.0 + 40.0 * t) * t).sin()
///     })
///     .collect();
/// let audio = Audio::new(samples, 44_100);
/// let motion = generator.generate(&audio, &GenerateOptions::default())?;
/// assert_eq!(motion.joint_count(), 46); // the Trinity upper body, cm
/// assert!((motion.frames() as i64 - 40).abs() <= 1); // 20 frames per second
/// let bvh = gesture_core::bvh::to_string(&gesture_core::motion::bvh::to_bvh(&motion)?)?;
/// assert!(bvh.starts_with("HIERARCHY"));
/// # Ok(()) }
/// ```
pub struct Generator {
    bundle: Bundle,
}

impl std::fmt::Debug for Generator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Generator")
            .field("bundle", &self.bundle)
            .finish()
    }
}

impl Generator {
    /// Wraps a loaded bundle.
    pub fn new(bundle: Bundle) -> Self {
        Self { bundle }
    }

    /// The model built into the library (the authors' English Aud2Repr2Pose model; cargo
    /// feature `builtin-model`, on by default): no files are needed at run time.
    #[cfg(feature = "builtin-model")]
    pub fn builtin() -> Result<Self, crate::bundle::BundleError> {
        Ok(Self::new(crate::builtin::bundle()?))
    }

    /// The bundle.
    pub fn bundle(&self) -> &Bundle {
        &self.bundle
    }

    /// Warnings about speech recorded at `sample_rate` Hz being unlike the model's training
    /// audio (empty for a match).
    pub fn input_warnings(&self, sample_rate: u32, options: &GenerateOptions) -> Vec<String> {
        let mut w = Vec::new();
        if let Some(sr) = self.bundle.manifest().features.sample_rate {
            if sample_rate < sr {
                w.push(format!(
                    "the audio is {} Hz but the model was trained on {sr} Hz speech: the band \
                     above {} Hz is missing, which changes the motion{} (see the model card)",
                    sample_rate,
                    sample_rate / 2,
                    if options.band_fill {
                        "; a noise floor stands in for it"
                    } else {
                        ""
                    }
                ));
            }
        }
        w
    }

    /// Motion for `speech`: features, networks, de-normalisation and post-processing as
    /// `options` say, on the model's skeleton at its frame rate (one frame per feature frame).
    pub fn generate<'a>(
        &self,
        speech: impl Into<Speech<'a>>,
        options: &GenerateOptions,
    ) -> Result<Motion, GenerateError> {
        let (positions, rate) = match speech.into() {
            Speech::File { path, limits } => {
                let mut file = FileSource::new(path, &limits);
                let (f, info) = self.features_from(&mut file, options)?;
                (
                    self.positions_from_features(f.data.view())?,
                    Some(info.source_rate),
                )
            }
            Speech::Source(source) => {
                let (f, info) = self.features_from(source, options)?;
                (
                    self.positions_from_features(f.data.view())?,
                    Some(info.source_rate),
                )
            }
            Speech::Audio(audio) => {
                let f = self.features(audio, options)?;
                (
                    self.positions_from_features(f.data.view())?,
                    Some(audio.sample_rate),
                )
            }
            Speech::Features(feats) => {
                let expected = self.bundle.manifest().features.dims();
                if feats.ncols() != expected {
                    return Err(GenerateError::FeatureWidth {
                        expected,
                        got: feats.ncols(),
                    });
                }
                (self.positions_from_features(feats)?, None)
            }
        };
        self.to_motion(positions, rate, options)
    }

    /// Motion from de-normalised network positions (`[frames, joints·3]`, as a [`crate::Stream`]
    /// gives them), post-processed as `options` say. `source_rate` is the speech's own sample
    /// rate, when known.
    pub fn to_motion(
        &self,
        positions: Array2<f32>,
        source_rate: Option<u32>,
        options: &GenerateOptions,
    ) -> Result<Motion, GenerateError> {
        let m = &self.bundle.manifest();
        let mut data = positions.mapv(f64::from);
        drop(positions);
        if let Some(post) = options.postprocess(&m.postprocess) {
            post.apply(&mut data, 0)?;
            // Post-processing runs in f64 on the network's f32 output; the result is f32 again.
            data.mapv_inplace(|v| v as f32 as f64);
        }
        let mut motion = Motion::on_joints(data, m.fps, &m.motion.joints)?;
        if let Some(rest) = &m.motion.rest {
            motion = motion.with_typical_offsets(rest.offsets.clone())?;
        }
        Ok(motion
            .with_units(m.motion.units.clone())
            .with_provenance(Provenance::Generated {
                model: m.name.clone(),
                source_rate,
            }))
    }

    /// The bundle's features of `audio` (what its networks see).
    pub fn features(
        &self,
        audio: &Audio,
        options: &GenerateOptions,
    ) -> Result<Features, GenerateError> {
        let mut extractor = self.extractor(audio.sample_rate, options)?;
        self.features_with(&mut extractor, audio, options)
    }

    /// Whether audio at `rate` is upsampled and band-filled before analysis.
    fn band_filled_rate(&self, rate: u32, options: &GenerateOptions) -> Option<u32> {
        self.bundle
            .manifest()
            .features
            .sample_rate
            .filter(|&sr| options.band_fill && rate < sr)
    }

    /// The bundle's feature analysis planned once for speech at `rate` Hz (for
    /// [`features_with`](Self::features_with); a stream keeps one).
    pub fn extractor(
        &self,
        rate: u32,
        options: &GenerateOptions,
    ) -> Result<Extractor, GenerateError> {
        let at = self.band_filled_rate(rate, options).unwrap_or(rate);
        Ok(Extractor::new(&self.bundle.manifest().features, at)?)
    }

    /// [`features`](Self::features) with an analysis planned by [`extractor`](Self::extractor)
    /// for `audio`'s rate and the same options: the same features, bit for bit.
    pub fn features_with(
        &self,
        extractor: &mut Extractor,
        audio: &Audio,
        options: &GenerateOptions,
    ) -> Result<Features, GenerateError> {
        if let Some(sr) = self.band_filled_rate(audio.sample_rate, options) {
            let mut up = resample(audio, sr)?;
            fill_empty_band(
                &mut up.samples,
                sr,
                audio.sample_rate as f64 / 2.0,
                DEFAULT_LEVEL_DB,
            );
            return Ok(extractor.extract(&up)?);
        }
        Ok(extractor.extract(audio)?)
    }

    /// The bundle's features of the recording `source` reads, computed in passes over it
    /// ([`gesture_features::passes`]) so that memory does not grow with its length: the result
    /// of [`features`](Self::features) on the decoded audio, bit for bit, and what the source
    /// said of itself.
    pub fn features_from(
        &self,
        source: &mut dyn Source,
        options: &GenerateOptions,
    ) -> Result<(Features, gesture_features::source::SignalInfo), GenerateError> {
        let cfg = &self.bundle.manifest().features;
        match cfg.sample_rate {
            Some(sr) if options.band_fill => {
                // The floor is measured on one pass (which counts the signal too) and added on the
                // next: resample once.
                let resampled = Kept::new(Resampled::new(source, sr));
                let mut filled = BandFilled::new(resampled, DEFAULT_LEVEL_DB)?;
                Ok(extract_from(&mut filled, cfg)?)
            }
            _ => Ok(extract_from(source, cfg)?),
        }
    }

    /// De-normalised joint positions (`[frames, joints·3]`, cm, not post-processed) from
    /// features computed with the bundle's configuration.
    pub(crate) fn positions_from_features(
        &self,
        feats: ArrayView2<f32>,
    ) -> Result<Array2<f32>, GenerateError> {
        let raw = self.network_output(feats)?;
        Ok(self.denormalise(raw))
    }

    /// The networks' normalised output for features computed with the bundle's configuration.
    pub fn network_output(&self, feats: ArrayView2<f32>) -> Result<Array2<f32>, GenerateError> {
        let mut x = feats.to_owned();
        self.normalise(&mut x);
        match self.bundle.manifest().system {
            System::Aud2motion => self.run_networks(x.view(), None),
            System::Aud2pose | System::Aud2repr2pose => {
                self.run_networks(self.pad(&x).view(), None)
            }
        }
    }

    /// [`network_output`](Self::network_output) with every window recomputed from scratch:
    /// the reference the shared computation must equal (cargo feature `naive-reference`, for
    /// tests and benchmarks).
    #[cfg(feature = "naive-reference")]
    pub fn network_output_naive(
        &self,
        feats: ArrayView2<f32>,
    ) -> Result<Array2<f32>, GenerateError> {
        let m = &self.bundle.manifest();
        let mut x = feats.to_owned();
        self.normalise(&mut x);
        match m.system {
            System::Aud2motion => self.run_networks(x.view(), None),
            System::Aud2pose | System::Aud2repr2pose => {
                let code = self
                    .bundle
                    .speech()?
                    .windows_naive(self.pad(&x).view(), 2 * m.context + 1)?;
                self.decode(code)
            }
        }
    }

    /// The one network dispatch of offline and streaming generation. Window systems take
    /// normalised features already padded with `C` frames of context on each side (one output
    /// per window of `2C + 1`); Aud2Motion takes the frames themselves and, when streaming,
    /// the recurrent state it carries from piece to piece.
    pub(crate) fn run_networks(
        &self,
        x: ArrayView2<f32>,
        state: Option<&mut [f32]>,
    ) -> Result<Array2<f32>, GenerateError> {
        let m = &self.bundle.manifest();
        let speech = self.bundle.speech()?;
        match m.system {
            System::Aud2motion => Ok(match state {
                Some(state) => speech.sequence_from(x, state)?,
                None => speech.sequence(x)?,
            }),
            System::Aud2pose | System::Aud2repr2pose => {
                let code = speech.windows(x, 2 * m.context + 1)?;
                self.decode(code)
            }
        }
    }

    /// The speech network's frame-wise part and GRU input projections of normalised feature
    /// rows (window systems), per direction: what a stream keeps per frame.
    pub(crate) fn project(&self, x: ArrayView2<f32>) -> Result<Vec<Array2<f32>>, GenerateError> {
        Ok(self.bundle.speech()?.project(x)?)
    }

    /// [`run_networks`](Self::run_networks) of a window system on frames already
    /// [projected](Self::project), the `C` frames of context on each side included.
    pub(crate) fn run_projected(&self, gx: &[Array2<f32>]) -> Result<Array2<f32>, GenerateError> {
        let len = 2 * self.bundle.manifest().context + 1;
        let code = self.bundle.speech()?.windows_of_projected(gx, len)?;
        self.decode(code)
    }

    /// The motion decoder on speech-encoder codes (Aud2Repr2Pose), or the codes themselves.
    fn decode(&self, code: Array2<f32>) -> Result<Array2<f32>, GenerateError> {
        match self.bundle.decoder()? {
            Some(dec) => Ok(dec.run(code.view())?),
            None => Ok(code),
        }
    }

    /// Applies the bundle's input normalisation (if any) to feature rows in place.
    pub(crate) fn normalise(&self, x: &mut Array2<f32>) {
        if let Some(n) = &self.bundle.manifest().input_norm {
            for mut row in x.axis_iter_mut(Axis(0)) {
                for ((v, mu), sc) in row.iter_mut().zip(&n.mean).zip(&n.scale) {
                    *v = (*v - mu) / sc;
                }
            }
        }
    }

    /// The silence feature vector the windows are padded with, normalised.
    pub(crate) fn padding_row(&self) -> Vec<f32> {
        let mut pad = Array2::from_shape_vec(
            (1, self.bundle.manifest().padding.len()),
            self.bundle.manifest().padding.clone(),
        )
        .expect("one row");
        self.normalise(&mut pad);
        pad.into_raw_vec_and_offset().0
    }

    /// `C` frames of (normalised) silence on each side of `x`.
    fn pad(&self, x: &Array2<f32>) -> Array2<f32> {
        let c = self.bundle.manifest().context;
        let pad = self.padding_row();
        let (t, d) = x.dim();
        let mut p = Array2::<f32>::zeros((t + 2 * c, d));
        for i in 0..c {
            p.row_mut(i).assign(&ndarray::ArrayView1::from(&pad));
            p.row_mut(t + c + i)
                .assign(&ndarray::ArrayView1::from(&pad));
        }
        p.slice_mut(s![c..c + t, ..]).assign(x);
        p
    }

    /// `y = y_n · scale + mean`, keeping the position columns only.
    pub(crate) fn denormalise(&self, raw: Array2<f32>) -> Array2<f32> {
        let m = &self.bundle.manifest();
        let norm = &m.output_norm;
        let k = m.motion.position_dims();
        // In place when the output is positions only (an hour of them is 40 MB).
        let mut out = if raw.ncols() == k && raw.is_standard_layout() {
            raw
        } else {
            raw.slice(s![.., ..k]).to_owned()
        };
        for mut row in out.axis_iter_mut(Axis(0)) {
            for (j, v) in row.iter_mut().enumerate() {
                *v = *v * norm.scale[j] + norm.mean[j];
            }
        }
        out
    }
}
