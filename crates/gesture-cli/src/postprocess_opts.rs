//! The post-processing and BVH options of `generate`: the model's defaults, overridden by flags.

use crate::generate_cmd::{GenerateArgs, Smooth};
use crate::output::write_atomic;
use anyhow::Result;
use gesture_core::postprocess::{PostProcess, Smoothing};
use gesture_core::Generator;
use ndarray::Array2;
use std::io::Write;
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
        p.smooth = match s {
            Smooth::None => Smoothing::None,
            Smooth::Ma5 => Smoothing::MovingAverage { window: 5 },
            Smooth::Euro => Smoothing::OneEuro(Default::default()),
            Smooth::Savgol => Smoothing::Savgol {
                window: 9,
                order: 3,
            },
        };
    }
    p
}

/// Applies the chosen post-processing.
pub fn apply(gen: &Generator, positions: Array2<f32>, args: &GenerateArgs) -> Result<Array2<f32>> {
    let post = choose(&gen.bundle().manifest.postprocess, args);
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
    let text = gesture_core::bvh::to_string(&bvh)?;
    write_atomic(output, force, |w| Ok(w.write_all(text.as_bytes())?))
}
