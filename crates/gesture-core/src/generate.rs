//! The three generation pipelines: audio → features → speech network → (motion decoder) →
//! de-normalised joint positions.

use crate::bundle::{Bundle, System};
use crate::bvh::Bvh;
use crate::network::NetworkError;
use crate::postprocess::{PostProcess, PostProcessError};
use crate::retarget::{rows_to_bvh, RetargetError};
use crate::skeleton::SkeletonError;
use gesture_features::bandfill::{fill_empty_band, BandFilled, DEFAULT_LEVEL_DB};
use gesture_features::resample::{resample, Resampled};
use gesture_features::source::{SignalInfo, Source};
use gesture_features::{extract, extract_from, Audio, FeatureError, Features};
use ndarray::{s, Array2, Axis};

/// Errors of generation.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum GenerateError {
    /// Feature extraction failed (audio too short, bad configuration, …).
    #[error(transparent)]
    Features(#[from] FeatureError),
    /// A network failed to run.
    #[error("model: {0}")]
    Network(#[from] NetworkError),
    /// Post-processing failed (bad parameters).
    #[error(transparent)]
    PostProcess(#[from] PostProcessError),
    /// The model's skeleton is unusable for BVH.
    #[error("the model's skeleton: {0}")]
    Skeleton(#[from] SkeletonError),
    /// Positions could not be turned into joint rotations.
    #[error(transparent)]
    Retarget(#[from] RetargetError),
}

/// Runs a bundle on speech. Holds no per-call state: share one across threads.
///
/// ```
/// use gesture_core::{Bundle, Generator};
/// use gesture_features::Audio;
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// let bundle = Bundle::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/default"))?;
/// let generator = Generator::new(bundle);
/// // Two seconds of a 44.1 kHz tone with a pitch glide stand in for speech here.
/// let samples: Vec<f32> = (0..88_200)
///     .map(|i| {
///         let t = i as f32 / 44_100.0;
///         0.3 * (2.0 * std::f32::consts::PI * (120.0 + 40.0 * t) * t).sin()
///     })
///     .collect();
/// let positions = generator.positions(&Audio::new(samples, 44_100))?;
/// assert_eq!(positions.ncols(), 46 * 3); // 46 joints, x y z, cm
/// assert!((positions.nrows() as i64 - 40).abs() <= 1); // 20 frames per second
/// let smooth = generator.postprocess(&positions, &generator.bundle().manifest().postprocess)?;
/// let bvh = gesture_core::bvh::to_string(&generator.to_bvh(&smooth)?)?;
/// assert!(bvh.starts_with("HIERARCHY"));
/// # Ok(()) }
/// ```
pub struct Generator {
    bundle: Bundle,
    band_fill: bool,
}

impl Generator {
    /// Wraps a loaded bundle.
    pub fn new(bundle: Bundle) -> Self {
        Self {
            bundle,
            band_fill: true,
        }
    }

    /// Whether audio below the model's sample rate gets a noise floor in its empty band after
    /// upsampling (default true; see [`gesture_features::bandfill`] and the model card).
    pub fn with_band_fill(mut self, on: bool) -> Self {
        self.band_fill = on;
        self
    }

    /// The bundle.
    pub fn bundle(&self) -> &Bundle {
        &self.bundle
    }

    /// Warnings about `audio` being unlike the model's training audio (empty for a match).
    pub fn input_warnings(&self, audio: &Audio) -> Vec<String> {
        self.input_warnings_at(audio.sample_rate)
    }

    /// [`input_warnings`](Self::input_warnings) for a recording at `sample_rate` Hz.
    pub fn input_warnings_at(&self, sample_rate: u32) -> Vec<String> {
        let mut w = Vec::new();
        if let Some(sr) = self.bundle.manifest().features.sample_rate {
            if sample_rate < sr {
                w.push(format!(
                    "the audio is {} Hz but the model was trained on {sr} Hz speech: the band \
                     above {} Hz is missing, which changes the motion{} (see the model card)",
                    sample_rate,
                    sample_rate / 2,
                    if self.band_fill {
                        "; a noise floor stands in for it"
                    } else {
                        ""
                    }
                ));
            }
        }
        w
    }

    /// The bundle's features of `audio`.
    pub fn features(&self, audio: &Audio) -> Result<Features, GenerateError> {
        let cfg = &self.bundle.manifest().features;
        if let Some(sr) = cfg
            .sample_rate
            .filter(|&sr| self.band_fill && audio.sample_rate < sr)
        {
            let mut up = resample(audio, sr)?;
            fill_empty_band(
                &mut up.samples,
                sr,
                audio.sample_rate as f64 / 2.0,
                DEFAULT_LEVEL_DB,
            );
            return Ok(extract(&up, cfg)?);
        }
        Ok(extract(audio, cfg)?)
    }

    /// Joint positions (`[frames, joints·3]`, cm, de-normalised, not post-processed) for
    /// `audio`: one frame per feature frame.
    pub fn positions(&self, audio: &Audio) -> Result<Array2<f32>, GenerateError> {
        let f = self.features(audio)?;
        self.positions_from_features(&f.data)
    }

    /// The bundle's features of the recording `source` reads, computed in passes over it
    /// ([`gesture_features::passes`]) so that memory does not grow with its length: the result
    /// of [`features`](Self::features) on the decoded audio, bit for bit, and what the source
    /// said of itself ([`SignalInfo::source_rate`] for [`input_warnings_at`](Self::input_warnings_at)).
    pub fn features_from(
        &self,
        source: &mut dyn Source,
    ) -> Result<(Features, SignalInfo), GenerateError> {
        let cfg = &self.bundle.manifest().features;
        match cfg.sample_rate {
            Some(sr) if self.band_fill => {
                let mut filled = BandFilled::new(Resampled::new(source, sr), DEFAULT_LEVEL_DB)?;
                Ok(extract_from(&mut filled, cfg)?)
            }
            _ => Ok(extract_from(source, cfg)?),
        }
    }

    /// [`positions`](Self::positions) of the recording `source` reads, in bounded memory (see
    /// [`features_from`](Self::features_from)).
    pub fn positions_from(
        &self,
        source: &mut dyn Source,
    ) -> Result<(Array2<f32>, SignalInfo), GenerateError> {
        let (f, info) = self.features_from(source)?;
        Ok((self.positions_from_features(&f.data)?, info))
    }

    /// Joint positions from features already computed with the bundle's configuration.
    pub fn positions_from_features(
        &self,
        feats: &Array2<f32>,
    ) -> Result<Array2<f32>, GenerateError> {
        let raw = self.network_output(feats, false)?;
        Ok(self.denormalise(raw))
    }

    /// The networks' normalised output for `feats`; `naive` recomputes every window from
    /// scratch (the reference the shared computation must equal).
    pub fn network_output(
        &self,
        feats: &Array2<f32>,
        naive: bool,
    ) -> Result<Array2<f32>, GenerateError> {
        let m = self.bundle.manifest();
        let mut x = feats.clone();
        self.normalise(&mut x);
        let out = match m.system {
            System::Aud2motion => self.bundle.speech().sequence(x.view())?,
            System::Aud2pose | System::Aud2repr2pose => {
                let padded = self.pad(&x);
                let len = 2 * m.context + 1;
                let code = if naive {
                    self.bundle.speech().windows_naive(padded.view(), len)?
                } else {
                    self.bundle.speech().windows(padded.view(), len)?
                };
                match self.bundle.decoder() {
                    Some(dec) => dec.run(code.view())?,
                    None => code,
                }
            }
        };
        Ok(out)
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

    /// Applies `post` (hip-centring about the root, then smoothing) to positions.
    pub fn postprocess(
        &self,
        positions: &Array2<f32>,
        post: &PostProcess,
    ) -> Result<Array2<f32>, GenerateError> {
        let mut data = positions.mapv(f64::from);
        post.apply(&mut data, 0)?;
        Ok(data.mapv(|v| v as f32))
    }

    /// Positions as an animated BVH on the model's skeleton.
    pub fn to_bvh(&self, positions: &Array2<f32>) -> Result<Bvh, GenerateError> {
        let m = self.bundle.manifest();
        let skeleton = m.motion.skeleton()?;
        // Order the position columns as the BVH skeleton orders its joints.
        let names = skeleton.names();
        let src: Vec<Option<usize>> = names
            .iter()
            .map(|name| m.motion.joints.iter().position(|j| &j.name == name))
            .collect();
        let joints = skeleton.joints();
        // A frame at a time: an hour of f64 positions for every joint would be 120 MB.
        Ok(rows_to_bvh(
            &skeleton,
            &names,
            m.fps,
            positions.nrows(),
            |t, row| {
                for (k, s) in src.iter().enumerate() {
                    for a in 0..3 {
                        row[3 * k + a] = match s {
                            Some(j) => positions[[t, 3 * j + a]] as f64,
                            None => f64::NAN,
                        };
                    }
                }
                // End sites are not generated: place them along their parent's bone.
                for (k, joint) in joints.iter().enumerate() {
                    if joint.end_site {
                        let p = joint.parent.expect("end sites have parents");
                        let gp = joints[p].parent.expect("leaf joints have parents");
                        for a in 0..3 {
                            let (pp, gpp) = (row[3 * p + a], row[3 * gp + a]);
                            row[3 * k + a] = pp + (pp - gpp) / 3.0;
                        }
                    }
                }
            },
        )?)
    }

    /// `y = y_n · scale + mean`, keeping the position columns only.
    pub(crate) fn denormalise(&self, raw: Array2<f32>) -> Array2<f32> {
        let m = self.bundle.manifest();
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
