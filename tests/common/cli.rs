//! The `bsmc` binary as the CLI tests run it (shared by the test files that
//! name it with `#[path = "common/cli.rs"] mod cli;`).

use std::process::{Command, Output};

/// Runs the `bsmc` binary built for the tests with `args`, a backtrace on panic.
pub fn bsmc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_bsmc"))
        .args(args)
        .env("RUST_BACKTRACE", "1")
        .output()
        .unwrap()
}
