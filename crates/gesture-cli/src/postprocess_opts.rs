//! The post-processing and BVH options of `generate`: the model's defaults, overridden by flags.

use crate::generate_cmd::GenerateArgs;
use crate::output::write_atomic;
use anyhow::Result;
use clap::ValueEnum;
use gesture_core::postprocess::{PostProcess, Smoothing};
use gesture_core::Generator;
use ndarray::Array2;
use std::path::Path;

/// The post-processing to apply: the bundle's, with `--smooth` / `--hip-center` on top.
pub fn choose(default: &PostProcess, args: &GenerateArgs) -> PostProcess {
    let mut p = *default;
    if args.hip_center {
        p.hip_center = true;
    }
    if args.no_hip_center {
        p.hip_center = false;
    }
    if let Some(s) = args.smooth {
        // The flag's names are Smoothing's short names, so its defaults live in one place.
        let name = s.to_possible_value().expect("no skipped values");
        p.smooth = name
            .get_name()
            .parse::<Smoothing>()
            .expect("every --smooth value is a Smoothing short name");
    }
    p
}

/// Applies the chosen post-processing.
pub fn apply(gen: &Generator, positions: Array2<f32>, args: &GenerateArgs) -> Result<Array2<f32>> {
    let post = choose(&gen.bundle().manifest().postprocess, args);
    Ok(gen.postprocess(&positions, &post)?)
}

/// Writes positions as a BVH on the model's skeleton.
pub fn write_bvh(
    gen: &Generator,
    positions: &Array2<f32>,
    output: &Path,
    force: bool,
) -> Result<()> {
    let bvh = gen.to_bvh(positions)?;
    // A frame at a time into the temporary file (removed if the motion is refused).
    write_atomic(output, force, |w| Ok(gesture_core::bvh::write_to(&bvh, w)?))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate_cmd::Smooth;

    #[test]
    fn every_smooth_flag_is_a_smoothing_name() {
        for s in Smooth::value_variants() {
            let name = s.to_possible_value().expect("shown");
            let parsed: Smoothing = name.get_name().parse().expect("a short name");
            assert_eq!(parsed == Smoothing::None, *s == Smooth::None, "{s:?}");
        }
        assert_eq!(
            "savgol".parse::<Smoothing>().expect("savgol"),
            Smoothing::Savgol {
                window: 9,
                order: 3
            }
        );
    }
}
