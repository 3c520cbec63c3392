//! Signals to a spawned `bsmc` and waiting for it with a limit (shared by
//! the test files that name it with `#[path = "common/process.rs"] mod process;`).

use std::process::{Child, Command, Output};
use std::time::{Duration, Instant};

/// Sends `sig` (`-INT`, `-KILL`, ...) to `child` with kill(1).
pub fn signal(child: &Child, sig: &str) {
    let ok = Command::new("kill")
        .args([sig, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(ok.success());
}

/// Waits for `child` to exit, killing it (and failing) after `limit`.
pub fn wait_for(mut child: Child, limit: Duration) -> Output {
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > limit {
            let _ = child.kill();
            panic!("still running after {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    child.wait_with_output().unwrap()
}
