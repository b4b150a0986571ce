//! `gesture-cli`: speech audio in, 3D co-speech gestures out.
//!
//! Exit codes: 0 ok, 1 some inputs failed, 2 usage or setup error.

mod eval_cmd;
mod eval_plot;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use std::process::ExitCode;

/// Speech-driven 3D co-speech gesture generation (Aud2Repr2Pose) and its evaluation.
#[derive(Parser, Debug)]
#[command(name = "gesture-cli", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Compare predicted motion with a reference: APE, speed/acc/jerk, speed-histogram Hellinger
    /// distances, CCA (the paper's Tables 1–3).
    Eval(eval_cmd::EvalArgs),
}

fn main() -> ExitCode {
    let matches = Cli::command().get_matches();
    let cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    let result = match cli.command {
        Command::Eval(mut args) => {
            if let Some(m) = matches.subcommand_matches("eval") {
                args.group_predicted(m);
            }
            eval_cmd::run(args)
        }
    };
    match result {
        Ok(code) => ExitCode::from(code),
        Err(err) => {
            eprintln!("error: {err:#}");
            ExitCode::from(eval_cmd::exit_code(&err))
        }
    }
}
