//! The `bsmc` command line: run, compare, sweep and reproduce closed-loop
//! simulations of the Han & Lee (2013) controller on the Scorbot link.

use std::process::ExitCode;

use clap::Parser as _;

mod cli;

fn main() -> ExitCode {
    let args = match cli::Cli::try_parse() {
        Ok(a) => a,
        Err(e) if !e.use_stderr() => {
            // --help and --version: on stdout, whose failure is an error as
            // for every other output (a closed pipe, e.g. `| head`, is not)
            use std::io::Write as _;
            return match e.print().and_then(|()| std::io::stdout().flush()) {
                Ok(()) => ExitCode::SUCCESS,
                Err(w) if w.kind() == std::io::ErrorKind::BrokenPipe => ExitCode::SUCCESS,
                Err(w) => {
                    eprintln!("error: stdout: {w}");
                    ExitCode::FAILURE
                }
            };
        }
        Err(e) => {
            // clap's whole message: what is wrong, the flag or argument it is
            // about, a suggestion for a misspelling, the usage; a bare `bsmc`
            // prints the command list. Exit status 2, as for every argument error.
            let _ = e.print();
            return ExitCode::from(2);
        }
    };
    if let Err(e) = bsmc::interrupt::install() {
        eprintln!("error: {e}");
        return ExitCode::FAILURE;
    }
    match cli::execute(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            if e.is::<bsmc::interrupt::Interrupted>() {
                ExitCode::from(bsmc::interrupt::EXIT_STATUS)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}
