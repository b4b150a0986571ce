//! `gesture-cli`: speech audio in, 3D co-speech gestures out.
//!
//! Exit codes: 0 ok, 1 some inputs failed, 2 usage or setup error.

mod motion_cmd;
mod usage;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Speech-driven 3D co-speech gesture generation (Aud2Repr2Pose).
#[derive(Parser)]
#[command(name = "gesture-cli", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// BVH motion capture to joint positions (.npy + JSON sidecar).
    Motion(motion_cmd::MotionArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Motion(args) => motion_cmd::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(usage::exit_code(&e))
        }
    }
}
