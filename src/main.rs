//! The `bsmc` command line: run, compare, sweep and reproduce closed-loop
//! simulations of the Han & Lee (2013) controller on the Scorbot link.

use std::process::ExitCode;

use clap::Parser;

mod cli;

fn main() -> ExitCode {
    let args = cli::Cli::parse();
    match cli::execute(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
