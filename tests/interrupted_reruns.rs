//! An interrupted command does not block its own re-run (issue #32 class 5,
//! acceptance 4): after SIGINT or SIGKILL of `excite --mcap`, `run --mcap`
//! and `reproduce`, the same command run again succeeds; SIGINT says
//! `interrupted` on stderr and leaves no `.partial` behind.
//!
//! On bf61382 each failed: SIGINT to `excite` exited 130 silently and left
//! `.x.mcap.partial`, and any leftover `.partial` made the next writer to
//! the path fail with "exists".

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

#[path = "common/process.rs"]
mod process;
use process::{signal, wait_for};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_bsmc"))
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("bsmc-reruns-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn partials(d: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".partial"))
        .collect();
    v.sort();
    v
}

/// Starts `args`, waits until a `.partial` of at least `min_bytes` appears
/// in `watch` (the command is writing), sends `sig` and returns what the
/// process said, or `None` when it finished before its temporary was seen
/// (then nothing was interrupted and the caller tries again).
fn interrupt_while_writing(
    args: &[&str],
    watch: &Path,
    sig: &str,
    min_bytes: u64,
) -> Option<Output> {
    let child = bin()
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    let mut child = child;
    loop {
        let big_enough =
            |p: &String| std::fs::metadata(watch.join(p)).is_ok_and(|m| m.len() >= min_bytes);
        if watch.exists() && partials(watch).iter().any(big_enough) {
            break;
        }
        if child.try_wait().unwrap().is_some() {
            return None;
        }
        assert!(start.elapsed() < Duration::from_secs(60), "no temporary");
        std::thread::sleep(Duration::from_millis(2));
    }
    signal(&child, sig);
    Some(wait_for(child, Duration::from_secs(60)))
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().unwrap()
}

#[test]
fn excite_and_run_interrupted_or_killed_run_again() {
    let d = dir("excite");
    let (out, log) = (d.join("x.csv"), d.join("x.mcap"));
    // 16 kHz: eight times the steps of the default, a second or so to write
    let excite = [
        "excite",
        "--q0",
        "0",
        "--v-limit",
        "12",
        "--out",
        out.to_str().unwrap(),
        "--mcap",
        log.to_str().unwrap(),
        "--set",
        "controller.dt_secs=6.25e-5",
        "--set",
        "plant.substep_secs=6.25e-5",
    ];
    let t_end = ["--t-end", "120"];
    let run_args = [&["run", "--mcap", log.to_str().unwrap()][..], &t_end[..]].concat();
    // the run killed once its log holds data (a flushed chunk), so that
    // there is a killed log to keep
    for (args, sig, min_bytes) in [
        (&excite[..], "-INT", 0),
        (&excite[..], "-KILL", 0),
        (&run_args[..], "-KILL", 64 << 10),
    ] {
        let mut interrupted = None;
        for _ in 0..5 {
            let _ = std::fs::remove_file(&log);
            interrupted = interrupt_while_writing(args, &d, sig, min_bytes);
            if interrupted.is_some() {
                break;
            }
        }
        let o = interrupted.expect("the command was never caught writing");
        let err = String::from_utf8_lossy(&o.stderr);
        if sig == "-INT" {
            assert_eq!(o.status.code(), Some(130), "{err}");
            assert!(err.contains("interrupted"), "{args:?}: {err}");
            assert_eq!(partials(&d), Vec::<String>::new(), "{args:?} after SIGINT");
        }
        // the same command again succeeds, and leaves no temporary of its own
        let again = run(args);
        assert!(
            again.status.success(),
            "{args:?} after {sig}: {}",
            String::from_utf8_lossy(&again.stderr)
        );
        let left: Vec<String> = partials(&d)
            .into_iter()
            .filter(|p| !p.contains(".killed-"))
            .collect();
        assert!(left.is_empty(), "{args:?}: {left:?}");
        let bytes = std::fs::read(&log).unwrap();
        assert!(mcap::read::Summary::read(&bytes).unwrap().is_some());
    }
    // a killed log was set aside, not lost (bsmc recover reads it): the
    // run's, and the excitation's when it was killed while logging
    let aside = partials(&d);
    assert!(!aside.is_empty(), "the killed run's log is gone");
    for (k, name) in aside.iter().enumerate() {
        assert_eq!(
            *name,
            format!(".x.mcap.killed-{}.partial", k + 1),
            "{aside:?}"
        );
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn reproduce_killed_while_writing_a_log_runs_again_past_it() {
    let d = dir("reproduce");
    let logs = d.join("logs");
    let args = ["reproduce", "--out", d.to_str().unwrap()];
    let o = interrupt_while_writing(&args, &logs, "-KILL", 0).expect("reproduce ended early");
    assert!(!o.status.success());
    let left = partials(&logs);
    assert!(!left.is_empty(), "the kill left its log's temporary");
    // run again: it gets past every log whose temporary was left (where it
    // used to stop at "exists"), then is stopped with SIGINT
    let mut child = bin()
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let done = |p: &String| logs.join(p.trim_start_matches('.').trim_end_matches(".partial"));
    let start = Instant::now();
    while !left.iter().all(|p| done(p).exists()) {
        if let Some(status) = child.try_wait().unwrap() {
            let o = child.wait_with_output().unwrap();
            panic!("{status}: {}", String::from_utf8_lossy(&o.stderr));
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "{left:?} never written"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    signal(&child, "-INT");
    let o = wait_for(child, Duration::from_secs(120));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(err.contains("interrupted"), "{err}");
    assert_eq!(partials(&logs), Vec::<String>::new());
    let _ = std::fs::remove_dir_all(&d);
}
