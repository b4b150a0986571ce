//! `gesture-cli`: speech audio in, 3D co-speech gestures out.
//!
//! Exit codes: 0 success, 1 some inputs failed (the others were processed), 2 usage or setup error.

mod features_cmd;
mod output;

use clap::{Parser, Subcommand};

/// Speech-driven 3D gesture generation (Aud2Repr2Pose and baselines).
#[derive(Debug, Parser)]
#[command(name = "gesture-cli", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Compute speech features (MFCC, mel spectrogram, prosody) at the motion frame rate.
    Features(features_cmd::FeaturesArgs),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Features(a) => features_cmd::run(a),
    };
    match result {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::exit(2);
        }
    }
}
