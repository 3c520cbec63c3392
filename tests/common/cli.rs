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

/// `bsmc excite --q0 Q0 --v-limit V --out OUT` followed by `extra`.
#[allow(dead_code)] // not every test file that shares this module excites
pub fn excite(q0: &str, v_limit: &str, out: &str, extra: &[&str]) -> Output {
    let mut args = vec!["excite", "--q0", q0, "--v-limit", v_limit, "--out", out];
    args.extend_from_slice(extra);
    bsmc(&args)
}
