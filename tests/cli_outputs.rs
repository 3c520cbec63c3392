//! Outputs of the `bsmc` binary (issue 18): every output's writes are
//! checked (a full device is a non-zero exit naming the path and keeping the
//! OS error), files appear whole or not at all (a temporary renamed into
//! place; a second writer to a path in use fails), SIGINT/SIGTERM finish
//! the MCAP log with its summary marked interrupted, `reproduce` leaves a
//! directory marked incomplete, and `bsmc recover` turns a killed log into
//! a complete file.

use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

#[path = "common/process.rs"]
mod process;
use process::{signal, wait_for};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_bsmc"))
}

fn bsmc(args: &[&str]) -> Output {
    bin().args(args).output().unwrap()
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("bsmc-outputs-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Exit status 1, one line on stderr with every needle.
fn assert_failed(o: &Output, needles: &[&str]) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(1), "stderr: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    for n in needles {
        assert!(err.contains(n), "`{n}` missing in: {err}");
    }
}

fn files_in(d: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn every_output_to_a_full_device_exits_non_zero_naming_it() {
    let full = || Stdio::from(File::create("/dev/full").unwrap());
    for args in [
        &["run", "--t-end", "0.2", "--json"][..],
        &["run", "--t-end", "0.2"],
        &["compare", "--t-end", "0.2", "--json"],
        &[
            "sweep", "--t-end", "0.2", "--param", "gains.c1", "--values", "10,20",
        ],
        &["scenarios", "keys"],
        &["--help"],
        &["--version"],
        &["run", "--help"],
    ] {
        let o = bin().args(args).stdout(full()).output().unwrap();
        assert_failed(&o, &["stdout", "No space left on device"]);
    }
    for (args, name) in [
        (
            &["run", "--t-end", "0.2", "--csv", "/dev/full"][..],
            "--csv /dev/full",
        ),
        (
            &["run", "--t-end", "0.2", "--mcap", "/dev/full"],
            "--mcap /dev/full",
        ),
        (
            &[
                "analyze",
                "--grid",
                "gains.c1=5:50:3",
                "--grid",
                "gains.c2=5:50:3",
                "--out",
                "/dev/full",
            ],
            "--out /dev/full",
        ),
    ] {
        let o = bsmc(args);
        assert_failed(&o, &[name, "No space left on device (os error 28)"]);
    }
}

#[test]
fn a_closed_stdout_is_not_an_error() {
    // documented: a broken pipe (e.g. `| head`) ends the output quietly, status 0
    let mut child = bin()
        .args(["scenarios", "keys"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let o = wait_for(child, Duration::from_secs(30));
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(o.stderr.is_empty(), "{}", stderr(&o));
}

#[test]
fn a_realtime_run_stops_at_its_first_log_failure() {
    let start = Instant::now();
    let o = bsmc(&["run", "--t-end", "600", "--realtime", "--mcap", "/dev/full"]);
    let secs = start.elapsed().as_secs_f64();
    assert_failed(&o, &["--mcap /dev/full", "No space left on device"]);
    assert!(
        secs < 3.0,
        "the run went on for {secs:.2} s after its log failed"
    );
}

#[test]
fn the_same_file_for_two_outputs_is_refused_before_the_run() {
    let d = dir("same");
    let p = d.join("x");
    let other = d.join(".").join("x");
    let o = bsmc(&[
        "run",
        "--csv",
        p.to_str().unwrap(),
        "--mcap",
        other.to_str().unwrap(),
    ]);
    assert_failed(&o, &["--csv", "--mcap", "same file"]);
    assert!(
        files_in(&d).is_empty(),
        "nothing written: {:?}",
        files_in(&d)
    );
}

#[test]
fn of_two_concurrent_writers_to_one_path_exactly_one_succeeds() {
    let d = dir("concurrent");
    let p = d.join("run.mcap");
    std::fs::write(&p, b"old").unwrap();
    let args = [
        "run",
        "--t-end",
        "1.5",
        "--realtime",
        "--mcap",
        p.to_str().unwrap(),
    ];
    let first = bin()
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // the second starts once the first holds the temporary (not after a
    // fixed delay, which a loaded machine can outlast)
    let partial = bsmc_log::partial_path(&p);
    let start = Instant::now();
    while !partial.exists() {
        assert!(start.elapsed() < Duration::from_secs(20), "no temporary");
        std::thread::sleep(Duration::from_millis(5));
    }
    let second = bin().args(args).output().unwrap();
    // the old file is untouched while the first writes
    assert_eq!(std::fs::read(&p).unwrap(), b"old");
    let first = wait_for(first, Duration::from_secs(30));
    assert!(first.status.success(), "{}", stderr(&first));
    assert_failed(&second, &[".run.mcap.partial", "bsmc recover"]);
    let bytes = std::fs::read(&p).unwrap();
    let summary = mcap::read::Summary::read(&bytes).unwrap().unwrap();
    assert_eq!(summary.stats.unwrap().message_count, 5 * 750);
    assert_eq!(files_in(&d), ["run.mcap"]);
}

fn metadata(bytes: &[u8]) -> BTreeMap<String, BTreeMap<String, String>> {
    let summary = mcap::read::Summary::read(bytes).unwrap().expect("summary");
    summary
        .metadata_indexes
        .iter()
        .map(|i| {
            let m = mcap::read::metadata(bytes, i).unwrap();
            (m.name, m.metadata)
        })
        .collect()
}

/// A run with --mcap stopped by `sig` after `after`: status 130, the file
/// complete (summary section, footer) with every step on every channel and
/// `interrupted = true`; returns the steps.
fn interrupted_run(name: &str, extra: &[&str], sig: &str, after: Duration) -> u64 {
    let d = dir(name);
    let p = d.join("run.mcap");
    let mut args = vec!["run", "--t-end", "3600", "--mcap", p.to_str().unwrap()];
    args.extend_from_slice(extra);
    let child = bin()
        .args(&args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(after);
    let sent = Instant::now();
    signal(&child, sig);
    let o = wait_for(child, Duration::from_secs(20));
    let stop_secs = sent.elapsed().as_secs_f64();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(
        err.contains("interrupted") && err.contains("run.mcap"),
        "{err}"
    );
    assert!(
        o.stdout.is_empty(),
        "no metrics printed for a part of a run"
    );
    assert_eq!(files_in(&d), ["run.mcap"], "no temporary left");

    let bytes = std::fs::read(&p).unwrap();
    let meta = metadata(&bytes);
    let s = &meta["bsmc.summary"];
    assert_eq!(s["interrupted"], "true");
    let steps: u64 = s["steps"].parse().unwrap();
    assert!(steps > 0 && steps < 1_800_000, "{steps}");
    let summary = mcap::read::Summary::read(&bytes).unwrap().unwrap();
    assert_eq!(summary.stats.unwrap().message_count, 5 * steps);
    let n = mcap::MessageStream::new(&bytes).unwrap().count() as u64;
    assert_eq!(n, 5 * steps);
    eprintln!(
        "{name}: {sig} after {after:?}: {steps} steps, stopped {stop_secs:.3} s after the signal"
    );
    assert!(stop_secs < 2.0, "stopped {stop_secs:.3} s after the signal");
    steps
}

#[test]
fn sigint_to_a_realtime_mcap_run_finishes_the_file_marked_interrupted() {
    let steps = interrupted_run(
        "sigint-realtime",
        &["--realtime"],
        "-INT",
        Duration::from_millis(1500),
    );
    // real time: about 1.5 s of 2 ms steps
    assert!((500..=1000).contains(&steps), "{steps}");
}

#[test]
fn sigterm_to_a_simulated_mcap_run_finishes_the_file_marked_interrupted() {
    interrupted_run("sigterm", &[], "-TERM", Duration::from_millis(700));
}

#[test]
fn a_finished_run_has_no_interrupted_mark() {
    let d = dir("finished");
    let p = d.join("run.mcap");
    let o = bsmc(&["run", "--t-end", "0.2", "--mcap", p.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let meta = metadata(&std::fs::read(&p).unwrap());
    assert!(!meta["bsmc.summary"].contains_key("interrupted"));
    assert_eq!(meta["bsmc.summary"]["steps"], "100");
}

#[cfg(target_os = "linux")]
#[test]
fn a_live_run_whose_disk_fills_keeps_what_it_flushed() {
    let d = dir("efbig");
    let p = d.join("run.mcap");
    // 400 KiB (bash counts `ulimit -f` in 1 KiB blocks): a few 0.5 s flushes fit, then the write
    // fails with EFBIG (SIGXFSZ ignored); a simulated run would have removed
    // its temporary, a live one keeps it for `bsmc recover`
    let cmd = format!(
        "trap '' XFSZ; ulimit -f 400; exec '{}' run --t-end 60 --realtime --mcap '{}'",
        env!("CARGO_BIN_EXE_bsmc"),
        p.display()
    );
    let o = Command::new("bash").args(["-c", &cmd]).output().unwrap();
    assert_failed(
        &o,
        &["--mcap", "run.mcap", ".run.mcap.partial", "bsmc recover"],
    );
    assert_eq!(files_in(&d), [".run.mcap.partial"]);
    let partial = d.join(".run.mcap.partial");
    let o = bsmc(&["recover", partial.to_str().unwrap(), p.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let bytes = std::fs::read(&p).unwrap();
    let summary = mcap::read::Summary::read(&bytes).unwrap().expect("summary");
    let n = summary.stats.unwrap().message_count;
    // at least one 0.5 s flush of 2 ms steps, five channels
    assert!(n >= 5 * 250, "{n} messages");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn mcap_and_live_together_write_the_file_while_serving() {
    let d = dir("mcap-live");
    let p = d.join("run.mcap");
    let o = bsmc(&[
        "run",
        "--t-end",
        "0.2",
        "--realtime",
        "--live",
        "127.0.0.1:0",
        "--mcap",
        p.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("live: serving on ws://127.0.0.1:"),
        "{}",
        stderr(&o)
    );
    let bytes = std::fs::read(&p).unwrap();
    let summary = mcap::read::Summary::read(&bytes).unwrap().expect("summary");
    assert_eq!(summary.stats.unwrap().message_count, 5 * 100);
    // --log-start still needs one of them (clap's group `sink`)
    let o = bsmc(&["run", "--t-end", "0.2", "--log-start", "0"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--mcap"), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn recover_makes_a_killed_log_a_complete_file() {
    let d = dir("recover");
    let p = d.join("run.mcap");
    let child = bin()
        .args(["run", "--t-end", "600", "--realtime", "--mcap"])
        .arg(&p)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1800));
    let partial = d.join(".run.mcap.partial");
    // while the run writes it (#32 class 3): recover refuses its temporary
    // and leaves it, and a second run to the path is refused
    let o = bsmc(&["recover", partial.to_str().unwrap(), p.to_str().unwrap()]);
    assert_failed(
        &o,
        &[".run.mcap.partial", "being written by a running process"],
    );
    let o = bsmc(&["run", "--t-end", "0.2", "--mcap", p.to_str().unwrap()]);
    assert_failed(
        &o,
        &[".run.mcap.partial", "being written by another process"],
    );
    assert_eq!(files_in(&d), [".run.mcap.partial"]);
    signal(&child, "-KILL");
    let _ = wait_for(child, Duration::from_secs(10));
    // the killed run's data is in the temporary; the path was never written
    assert_eq!(files_in(&d), [".run.mcap.partial"]);
    assert!(mcap::read::Summary::read(&std::fs::read(&partial).unwrap()).is_err());
    // the same command again succeeds (#32 acceptance 4): the killed log
    // is set aside, named on stderr, not lost
    let o = bsmc(&["run", "--t-end", "0.2", "--mcap", p.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains(".run.mcap.killed-1.partial"),
        "{}",
        stderr(&o)
    );
    assert_eq!(files_in(&d), [".run.mcap.killed-1.partial", "run.mcap"]);
    std::fs::remove_file(&p).unwrap();
    let partial = d.join(".run.mcap.killed-1.partial");

    let o = bsmc(&["recover", partial.to_str().unwrap(), p.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        files_in(&d),
        [".run.mcap.killed-1.partial", "run.mcap"],
        "a set-aside log is kept"
    );
    let bytes = std::fs::read(&p).unwrap();
    let summary = mcap::read::Summary::read(&bytes).unwrap().expect("summary");
    let n = summary.stats.unwrap().message_count;
    // killed 1.8 s after the spawn, start-up on a loaded machine included,
    // with at most 0.5 s lost: at least 0.6 s of 2 ms steps, five channels
    assert!(n >= 5 * 300, "{n} messages");
    let topics: Vec<_> = summary.channels.values().map(|c| c.topic.clone()).collect();
    assert_eq!(topics.len(), 5, "{topics:?}");
    let msgs: Vec<_> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(msgs.len() as u64, n);
    let mut seq: BTreeMap<String, u32> = BTreeMap::new();
    for m in &msgs {
        let next = seq.entry(m.channel.topic.clone()).or_insert(0);
        assert_eq!(m.sequence, *next, "in order, none missing");
        *next += 1;
        bsmc_log::AnyRecord::decode(&m.channel.topic, &m.channel.message_encoding, &m.data)
            .unwrap();
    }
    let meta = metadata(&bytes);
    assert!(meta.contains_key("bsmc.run") && meta.contains_key("bsmc.config"));
    assert_eq!(meta["bsmc.recovered"]["messages"], n.to_string());
    // the path can be written again
    let o = bsmc(&["run", "--t-end", "0.2", "--mcap", p.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn sigint_to_reproduce_leaves_a_directory_marked_incomplete() {
    let d = dir("reproduce");
    std::fs::write(d.join("REPORT.md"), "an earlier, complete report").unwrap();
    let child = bin()
        .args(["reproduce", "--out"])
        .arg(&d)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // until it has started (the marker is its first file)
    let start = Instant::now();
    while !d.join("INCOMPLETE").exists() && start.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(500));
    signal(&child, "-INT");
    let o = wait_for(child, Duration::from_secs(60));
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(
        err.contains("interrupted") && err.contains("INCOMPLETE"),
        "{err}"
    );
    let marker = std::fs::read_to_string(d.join("INCOMPLETE")).unwrap();
    assert!(marker.contains("interrupted"), "{marker}");
    assert!(
        !d.join("REPORT.md").exists() && !d.join("results.json").exists(),
        "no report presented as complete: {:?}",
        files_in(&d)
    );
    for sub in ["logs", "figures"] {
        if d.join(sub).exists() {
            let left: Vec<_> = files_in(&d.join(sub))
                .into_iter()
                .filter(|f| f.ends_with(".partial"))
                .collect();
            assert!(left.is_empty(), "{sub}: {left:?}");
        }
    }
}

/// A write that fails at the very end (the last buffered bytes, beyond a
/// file-size limit) still removes the temporary: the path keeps its old
/// content and the next writer is not blocked by a stale `.partial`.
#[cfg(target_os = "linux")]
#[test]
fn an_output_failing_at_its_last_flush_leaves_no_temporary() {
    let d = dir("last-flush");
    let csv = d.join("a.csv");
    std::fs::write(&csv, "old").unwrap();
    // 49 KiB (bash counts `ulimit -f` in 1 KiB blocks): the 0.2 s CSV (~60 KB) cannot fit; SIGXFSZ ignored
    // so the write fails with EFBIG instead of killing the process
    let cmd = format!(
        "trap '' XFSZ; ulimit -f 49; exec '{}' run --t-end 0.2 --csv '{}'",
        env!("CARGO_BIN_EXE_bsmc"),
        csv.display()
    );
    let o = Command::new("bash").args(["-c", &cmd]).output().unwrap();
    assert_failed(&o, &["--csv", "a.csv"]);
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), "old");
    assert!(
        !bsmc_log::partial_path(&csv).exists(),
        "temporary left behind"
    );
    // and the path can be written again
    let o = bsmc(&["run", "--t-end", "0.2", "--csv", csv.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&d);
}
