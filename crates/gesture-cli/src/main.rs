//! `gesture-cli`: speech audio in, 3D co-speech gestures out.
//!
//! Exit codes: 0 success, 1 some inputs failed (the others were processed), 2 usage or setup
//! error.

mod batch;
mod eval_cmd;
mod features_cmd;
mod generate_cmd;
mod limits;
mod memory;
mod motion_cmd;
mod output;
mod preview;
mod progress;
mod render_cmd;
mod rig_arg;
mod serve_cmd;
mod smooth_arg;
mod usage;
mod view_cmd;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use std::process::ExitCode;

/// Speech-driven 3D co-speech gesture generation (Aud2Repr2Pose and baselines) and its
/// evaluation.
#[derive(Parser, Debug)]
#[command(name = "gesture-cli", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Speech → gestures (BVH, joint positions as npy / csv / json, glTF 2.0 as glb / gltf, or
    /// VRM Animation as vrma).
    Generate(generate_cmd::GenerateArgs),
    /// Compute speech features (MFCC, mel spectrogram, prosody) at the motion frame rate.
    Features(features_cmd::FeaturesArgs),
    /// BVH motion capture to joint positions (.npy + JSON sidecar), to glTF 2.0 (.glb / .gltf) or
    /// to VRM Animation (.vrma).
    Motion(motion_cmd::MotionArgs),
    /// Compare predicted motion with a reference: APE, speed/acc/jerk, speed-histogram
    /// Hellinger distances, CCA (the paper's Tables 1–3).
    Eval(eval_cmd::EvalArgs),
    /// Draw motion as skeletons (front and side views, several side by side): MP4 with the
    /// speech (ffmpeg), animated GIF, or a PNG contact sheet.
    Render(render_cmd::RenderArgs),
    /// One self-contained HTML page that plays the 3D skeleton in sync with the speech.
    View(view_cmd::ViewArgs),
    /// Serve the model over HTTP: motion files for audio files (`POST /v1/generate`), the
    /// model's description; Ctrl-C or SIGTERM stops it after the requests in flight.
    Serve(serve_cmd::ServeArgs),
}

/// Exit code of a one-output command: 0, or 2 for usage/setup errors and 1 for a bad input.
fn single(r: anyhow::Result<()>) -> ExitCode {
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", usage::message(&e));
            ExitCode::from(usage::exit_code(&e))
        }
    }
}

fn main() -> ExitCode {
    memory::purge_at_once();
    gesture_features::decode::silence_caught_decoder_panics();
    let matches = Cli::command().get_matches();
    let cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    // A server stops on its own terms (the requests in flight finish); commands that write
    // files remove what they left half-written.
    if !matches!(cli.command, Command::Serve(_)) {
        output::remove_partial_files_on_interrupt();
    }
    // Batch commands report per-file failures themselves (exit 1); their errors are setup errors.
    let batch = |r: anyhow::Result<i32>| match r {
        Ok(code) => ExitCode::from(code as u8),
        Err(e) => {
            eprintln!("error: {}", usage::message(&e));
            ExitCode::from(2)
        }
    };
    match cli.command {
        Command::Generate(a) => batch(generate_cmd::run(a)),
        Command::Features(a) => batch(features_cmd::run(a)),
        Command::Motion(args) => single(motion_cmd::run(args)),
        Command::Render(args) => single(render_cmd::run(args)),
        Command::View(args) => single(view_cmd::run(args)),
        Command::Serve(args) => single(serve_cmd::run(args)),
        Command::Eval(mut args) => {
            if let Some(m) = matches.subcommand_matches("eval") {
                args.group_predicted(m);
            }
            match eval_cmd::run(args) {
                Ok(code) => ExitCode::from(code),
                Err(e) => {
                    eprintln!("error: {}", usage::message(&e));
                    ExitCode::from(eval_cmd::exit_code(&e))
                }
            }
        }
    }
}
