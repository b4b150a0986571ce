//! `gesture-cli motion`: a BVH file to global joint positions at a uniform frame rate, written as
//! a float32 `.npy` `[frames, joints×3 (+ joints×3 velocities)]` and a JSON sidecar describing
//! the joints, their parents and rest offsets, the frame rate, units and column layout
//! ([`gesture_core::motion::capture`] does the work). An output named `.glb` or `.gltf` gets the
//! BVH's own animation (resampled in its rotations unless `--no-resample`) as glTF 2.0 instead
//! ([`gesture_core::gltf`]).

use crate::usage::usage;
use anyhow::Result;
use clap::{Args, ValueEnum};
use gesture_core::gltf::TakeOptions;
use gesture_core::motion::capture::{self, CaptureOptions, Resampling as CoreResampling};
use gesture_core::motion::Format;
use gesture_core::postprocess::Smoothing;
use std::path::PathBuf;

/// Arguments of `gesture-cli motion`.
#[derive(Debug, Args)]
pub struct MotionArgs {
    /// Input BVH file.
    pub input: PathBuf,
    /// Output `.npy` file; the sidecar goes beside it with extension `.json`. An output named
    /// `.glb` or `.gltf` gets the capture's skeleton and animation as glTF 2.0 instead, in metres
    /// (--units cm, m or mm names the file's unit; --fps, --no-resample and --force apply). With
    /// --rig: the motion on the rig, as `.bvh`, `.glb` or `.gltf`. An output named `.vrma` gets
    /// the (processed) motion as VRM Animation, on a VRM humanoid.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Output frame rate (uniform resampling, see --resample).
    #[arg(long, default_value_t = 20.0)]
    pub fps: f64,
    /// How frames between capture frames are made: `rotations` (slerp of each joint's rotation,
    /// then FK: bones keep their lengths) or `positions` (linear interpolation of joint
    /// positions after FK, which shortens bones that turn fast).
    #[arg(long, value_enum, default_value_t = Resampling::Rotations)]
    pub resample: Resampling,
    /// Keep the file's own frame rate (no resampling; overrides --fps).
    #[arg(long)]
    pub no_resample: bool,
    /// Comma-separated joint names to keep, in the column order wanted (default: every joint,
    /// end sites only with --end-sites).
    #[arg(long, value_delimiter = ',')]
    pub joints: Option<Vec<String>>,
    /// Include BVH End Sites (named `<Parent>_End`) in the default joint set.
    #[arg(long)]
    pub end_sites: bool,
    /// Append per-frame velocities `p_t − p_{t−1}` (`v_0 = 0`) after the positions.
    #[arg(long)]
    pub velocities: bool,
    /// Subtract the hip joint's position from every joint, per frame.
    #[arg(long)]
    pub hip_center: bool,
    /// The joint --hip-center subtracts (default: the BVH ROOT; Bandai files need `Hips`, as
    /// their ROOT is a fixed dummy at the origin).
    #[arg(long)]
    pub hip_joint: Option<String>,
    /// Smoothing after resampling: none, ma5 (maN, ma:N), euro (euro:FREQ:MINCUT:BETA:DCUT),
    /// savgol (savgol:WINDOW:ORDER).
    #[arg(long, default_value = "none", value_parser = crate::smooth_arg::parse)]
    pub smooth: Smoothing,
    /// Units recorded in the sidecar; values are copied from the file unscaled.
    #[arg(long, default_value = "cm")]
    pub units: String,
    /// Also write the (processed) positions back as a BVH on the file's skeleton (retargeted:
    /// swing/twist rotations, root translation from the root joint).
    #[arg(long)]
    pub bvh_out: Option<PathBuf>,
    /// Overwrite existing outputs.
    #[arg(long)]
    pub force: bool,
    #[command(flatten)]
    pub rig: crate::rig_arg::RigArgs,
    #[command(flatten)]
    pub limits: crate::limits::BvhLimitArgs,
}

/// How `gesture-cli motion` fills frames between capture frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Resampling {
    /// Slerp of each joint's rotation, translations linearly, then FK.
    Rotations,
    /// Linear interpolation of the joint positions after FK.
    Positions,
}

/// Runs the command.
pub fn run(args: MotionArgs) -> Result<()> {
    if let Some(format @ (Format::Glb | Format::Gltf)) = Format::from_path(&args.output) {
        if args.rig.rig.is_none() {
            return run_gltf(&args, format);
        }
    }
    let options = CaptureOptions {
        fps: args.fps,
        resampling: match (args.no_resample, args.resample) {
            (true, _) => CoreResampling::None,
            (false, Resampling::Rotations) => CoreResampling::Rotations,
            (false, Resampling::Positions) => CoreResampling::Positions,
        },
        joints: args.joints.clone(),
        end_sites: args.end_sites,
        velocities: args.velocities,
        hip_center: args.hip_center,
        hip_joint: args.hip_joint.clone(),
        smooth: args.smooth,
        units: args.units.clone(),
        limits: args.limits.limits(),
    };
    if let Some(target) = args.rig.load()? {
        if args.bvh_out.is_some() {
            return Err(crate::usage::usage(
                "--bvh-out writes the file's own skeleton: with --rig, -o is the rig's animation",
            ));
        }
        crate::rig_arg::Target::check_output(&args.output, args.force)?;
        let capture = capture::load(&args.input, &options)?;
        return target.write(&capture.motion, &args.output, args.force);
    }
    if Format::from_path(&args.output) == Some(Format::Vrma) {
        return run_vrma(&args, &options);
    }
    // Every output is checked before the file is read.
    capture::check_outputs(&args.output, args.bvh_out.as_deref(), args.force)?;
    let capture = capture::load(&args.input, &options)?;
    capture.save(&args.output, args.bvh_out.as_deref(), args.force)?;
    Ok(())
}

/// `gesture-cli motion in.bvh -o out.vrma`: the capture's (processed) joint positions as VRM
/// Animation, retargeted onto a VRM humanoid.
fn run_vrma(args: &MotionArgs, options: &CaptureOptions) -> Result<()> {
    if args.bvh_out.is_some() || args.velocities {
        return Err(usage(
            "--bvh-out and --velocities do not apply to a .vrma output (it holds the motion on a \
             VRM humanoid)",
        ));
    }
    gesture_core::output::check_output(&args.output, args.force)?;
    let capture = capture::load(&args.input, options)?;
    capture
        .motion
        .save(&args.output, Some(Format::Vrma), args.force)?;
    Ok(())
}

/// `gesture-cli motion in.bvh -o out.glb`: the BVH (resampled in its rotations to `--fps`
/// unless `--no-resample`) as glTF, through the atomic output writer.
fn run_gltf(args: &MotionArgs, format: Format) -> Result<()> {
    let unsupported = [
        (args.joints.is_some(), "--joints"),
        (args.end_sites, "--end-sites"),
        (args.velocities, "--velocities"),
        (args.hip_center, "--hip-center"),
        (args.hip_joint.is_some(), "--hip-joint"),
        (args.smooth != Smoothing::None, "--smooth"),
        (
            args.resample == Resampling::Positions,
            "--resample positions",
        ),
        (args.bvh_out.is_some(), "--bvh-out"),
    ];
    if let Some((_, flag)) = unsupported.iter().find(|(set, _)| *set) {
        return Err(usage(format!(
            "{flag} does not apply to a .{format} output (it holds the BVH's skeleton and rotations)"
        )));
    }
    let Some(unit_scale) = gesture_core::gltf::unit_scale(&args.units) else {
        return Err(usage(format!(
            "--units {}: a .{format} output needs the file's unit as cm, m or mm",
            args.units
        )));
    };
    gesture_core::output::check_output(&args.output, args.force)?;
    let options = TakeOptions::new(
        unit_scale,
        (!args.no_resample).then_some(args.fps),
        args.limits.limits(),
    );
    let bytes = gesture_core::gltf::take_bytes(&args.input, format, &options)?;
    gesture_core::output::write_bytes(&args.output, &bytes, args.force)?;
    Ok(())
}
