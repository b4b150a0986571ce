//! `gesture-cli motion`: a BVH file to global joint positions at a uniform frame rate, written as
//! a float32 `.npy` `[frames, joints×3 (+ joints×3 velocities)]` and a JSON sidecar describing
//! the joints, their parents and rest offsets, the frame rate, units and column layout.

use crate::usage::usage;
use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use gesture_core::fk::{self, Positions};
use gesture_core::motion::{self, ColumnLayout};
use gesture_core::postprocess::{PostProcess, Smoothing};
use gesture_core::skeleton::Skeleton;
use gesture_core::{bvh, resample, retarget};
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Arguments of `gesture-cli motion`.
#[derive(Debug, Args)]
pub struct MotionArgs {
    /// Input BVH file.
    pub input: PathBuf,
    /// Output `.npy` file; the sidecar goes beside it with extension `.json`.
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
    #[arg(long, default_value = "none")]
    pub smooth: String,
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
    pub limits: crate::limits::BvhLimitArgs,
}

/// The JSON sidecar written beside the `.npy`.
#[derive(Debug, Serialize)]
struct Sidecar<'a> {
    format: &'static str,
    source: String,
    source_fps: f64,
    fps: f64,
    resampling: &'static str,
    frames: usize,
    units: &'a str,
    dtype: &'static str,
    shape: [usize; 2],
    /// Joint names in column order.
    joints: &'a [String],
    /// Parent of each joint as an index into `joints` (nearest kept ancestor), null for roots.
    parents: Vec<Option<usize>>,
    /// Rest offset of each joint from that parent (summed over dropped joints).
    offsets: Vec<[f64; 3]>,
    /// Whether each joint is a BVH End Site.
    end_sites: Vec<bool>,
    layout: ColumnLayout,
    postprocess: PostProcess,
    /// The joint hip-centring subtracted (null when off).
    hip_joint: Option<String>,
    /// The kept joints as a skeleton (file order, parents before children).
    skeleton: &'a Skeleton,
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
    let smooth: Smoothing = args
        .smooth
        .parse()
        .map_err(|e| usage(format!("--smooth: {e}")))?;
    let fps_ok = args.fps.is_finite() && args.fps > 0.0;
    if !args.no_resample && !fps_ok {
        return Err(usage(format!("--fps must be positive, got {}", args.fps)));
    }
    let npy_path = args.output.clone();
    let json_path = args.output.with_extension("json");
    if json_path == npy_path {
        return Err(usage(format!(
            "output {} must not end in .json (the sidecar takes that name)",
            npy_path.display()
        )));
    }
    let mut outputs = vec![npy_path.clone(), json_path.clone()];
    outputs.extend(args.bvh_out.clone());
    for p in &outputs {
        check_output(p, args.force)?;
    }

    let take = bvh::read_file_with(&args.input, &args.limits.limits())
        .with_context(|| format!("reading {}", args.input.display()))?;
    let resampling =
        |e| anyhow::Error::new(e).context(format!("resampling {}", args.input.display()));
    let fk_of = |b: &bvh::Bvh| {
        fk::forward_kinematics(b)
            .with_context(|| format!("forward kinematics of {}", args.input.display()))
    };
    let mut positions = match (args.no_resample, args.resample) {
        (true, _) => fk_of(&take)?,
        (false, Resampling::Rotations) => {
            fk_of(&resample::resample_take(&take, args.fps).map_err(resampling)?)?
        }
        (false, Resampling::Positions) => {
            resample::resample(&fk_of(&take)?, args.fps).map_err(resampling)?
        }
    };

    let skel = &take.skeleton;
    let names: Vec<String> = match &args.joints {
        Some(list) => {
            skel.indices_of(list)
                .map_err(|e| usage(format!("--joints: {e}")))?;
            list.clone()
        }
        None => skel
            .joints()
            .iter()
            .filter(|j| args.end_sites || !j.end_site)
            .map(|j| j.name.clone())
            .collect(),
    };
    let subset = skel
        .subset(&names)
        .map_err(|e| usage(format!("--joints: {e}")))?;

    let post = PostProcess {
        hip_center: args.hip_center,
        smooth,
    };
    // Hip-centre on the full set (the hips need not be among the kept joints), smooth after.
    let hip = match &args.hip_joint {
        Some(name) => skel
            .index_of(name)
            .ok_or_else(|| usage(format!("--hip-joint: no joint '{name}' in the file")))?,
        None => 0,
    };
    if post.hip_center {
        motion::hip_center(&mut positions.data, hip).context("hip-centring")?;
    }
    let mut kept = motion::select_joints(&positions, &names).context("selecting joints")?;
    post.smooth
        .apply(&mut kept.data)
        .with_context(|| format!("smoothing {}", args.input.display()))?;

    let table = if args.velocities {
        motion::with_velocities(kept.data.view())
    } else {
        kept.data.clone()
    };
    let table32 = table.mapv(|v| v as f32);

    let mut parents = Vec::with_capacity(names.len());
    let mut offsets = Vec::with_capacity(names.len());
    let mut end_sites = Vec::with_capacity(names.len());
    for n in &names {
        let j = subset.joint(n).context("joint lookup")?;
        parents.push(
            j.parent
                .and_then(|p| names.iter().position(|x| *x == subset.joints()[p].name)),
        );
        offsets.push(j.offset);
        end_sites.push(j.end_site);
    }
    let sidecar = Sidecar {
        format: "gesture-motion/1",
        source: args.input.display().to_string(),
        source_fps: take.fps(),
        fps: kept.fps,
        resampling: match (args.no_resample, args.resample) {
            (true, _) => "none",
            (false, Resampling::Rotations) => "rotations",
            (false, Resampling::Positions) => "positions",
        },
        frames: table.nrows(),
        units: &args.units,
        dtype: "float32",
        shape: [table.nrows(), table.ncols()],
        joints: &names,
        parents,
        offsets,
        end_sites,
        layout: ColumnLayout::new(names.clone(), args.velocities),
        postprocess: post,
        hip_joint: post.hip_center.then(|| skel.joints()[hip].name.clone()),
        skeleton: &subset,
    };
    let json = serde_json::to_string_pretty(&sidecar).context("encoding the sidecar")?;

    let mut npy_bytes = Vec::new();
    ndarray_npy::WriteNpyExt::write_npy(&table32, &mut npy_bytes).context("encoding npy")?;
    let bvh_text = match &args.bvh_out {
        Some(_) => Some(retargeted_bvh(&subset, &kept)?),
        None => None,
    };

    write_atomic(&npy_path, &npy_bytes, args.force)?;
    write_atomic(&json_path, json.as_bytes(), args.force)?;
    if let (Some(path), Some(text)) = (&args.bvh_out, bvh_text) {
        write_atomic(path, text.as_bytes(), args.force)?;
    }
    Ok(())
}

fn retargeted_bvh(skeleton: &Skeleton, positions: &Positions) -> Result<String> {
    let out = retarget::positions_to_bvh(skeleton, positions).context("positions to BVH")?;
    Ok(bvh::to_string(&out)?)
}

fn check_output(path: &Path, force: bool) -> Result<()> {
    if path.exists() && !force {
        return Err(usage(format!(
            "{} exists (use --force to overwrite)",
            path.display()
        )));
    }
    let dir = parent_dir(path);
    if !dir.is_dir() {
        return Err(usage(format!(
            "output directory {} does not exist",
            dir.display()
        )));
    }
    Ok(())
}

fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Writes `bytes` atomically (see [`crate::output::write_atomic`]).
fn write_atomic(path: &Path, bytes: &[u8], force: bool) -> Result<()> {
    crate::output::write_atomic(path, force, |w| Ok(w.write_all(bytes)?))
}
