//! Damaged MCAP logs (issue #32 class 1): `recover` and `identify` over
//! 2,000 logs with flipped bits, overwritten length fields and truncations
//! never panic, never abort, never reserve more than a bound tied to the
//! file's size, and leave no temporary behind; a sample of them through the
//! real binary exits 0 or 1 with one line.
//!
//! Before the scanner (`bsmc_log::scan_records`), one flipped bit in a
//! chunk's record length made both reserve up to 9e18 bytes (SIGABRT) or
//! overflow a capacity (exit 101): 10 of the first 200 cases here.

// A global allocator is an `unsafe impl`, forwarding to the system
// allocator (zstd's own C allocations are not counted).
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};

#[path = "common/cli.rs"]
mod cli;
use cli::bsmc;

/// The system allocator, counting the bytes live and their peak.
struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            let now = LIVE.fetch_add(layout.size(), Relaxed) + layout.size();
            PEAK.fetch_max(now, Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, layout: Layout) {
        unsafe { System.dealloc(p, layout) };
        LIVE.fetch_sub(layout.size(), Relaxed);
    }
    unsafe fn realloc(&self, p: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let q = unsafe { System.realloc(p, layout, new_size) };
        if !q.is_null() {
            if new_size >= layout.size() {
                let now =
                    LIVE.fetch_add(new_size - layout.size(), Relaxed) + new_size - layout.size();
                PEAK.fetch_max(now, Relaxed);
            } else {
                LIVE.fetch_sub(layout.size() - new_size, Relaxed);
            }
        }
        q
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// xorshift64*: the cases are the same on every machine.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// Damage number `i` to `log`: flipped bits, a length-sized field
/// overwritten with a random u64, or both; a third of them also cut short.
fn damage(log: &[u8], rng: &mut Rng) -> Vec<u8> {
    let mut b = log.to_vec();
    match rng.below(3) {
        0 => {
            for _ in 0..1 + rng.below(8) {
                let at = rng.below(b.len());
                b[at] ^= 1 << rng.below(8);
            }
        }
        1 => {
            let at = rng.below(b.len() - 8);
            let v = rng.next() >> rng.below(64);
            b[at..at + 8].copy_from_slice(&v.to_le_bytes());
        }
        _ => {
            let at = rng.below(b.len());
            b[at] ^= 1 << rng.below(8);
            let at = rng.below(b.len() - 8);
            b[at..at + 8].copy_from_slice(&rng.next().to_le_bytes());
        }
    }
    if rng.below(3) == 0 {
        b.truncate(rng.below(b.len()));
    }
    b
}

fn temporaries(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("partial"))
        .collect()
}

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("bsmc-damaged-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn damaged_logs_are_read_as_far_as_they_are_intact() {
    let d = dir();
    // a protobuf log and a JSON one, each 1 s of the paper's link
    let mut logs = Vec::new();
    for (name, encoding) in [("p.mcap", "protobuf"), ("j.mcap", "json")] {
        let p = d.join(name);
        let o = bsmc(&[
            "run",
            "--t-end",
            "1",
            "--mcap",
            p.to_str().unwrap(),
            "--log-encoding",
            encoding,
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        logs.push(std::fs::read(&p).unwrap());
    }
    let (input, output) = (d.join("in.mcap"), d.join("out.mcap"));
    let columns = bsmc_sim::CsvColumns::default();
    let mut rng = Rng(0x5eed_0032);
    let (mut recovered, mut read, mut worst) = (0usize, 0usize, 0usize);
    const CASES: usize = 2000;
    for case in 0..CASES {
        let log = &logs[case % 2];
        let bytes = damage(log, &mut rng);
        std::fs::write(&input, &bytes).unwrap();
        let bound = 4 * bytes.len() + bsmc_log::record_length_limit(bytes.len());
        let _ = std::fs::remove_file(&output);

        let base = LIVE.load(Relaxed);
        PEAK.store(base, Relaxed);
        let r = std::panic::catch_unwind(|| bsmc_log::recover(&input, &output));
        let used = PEAK.load(Relaxed) - base;
        let r = r.unwrap_or_else(|_| panic!("case {case}: recover panicked"));
        assert!(used <= bound, "case {case}: recover reserved {used} bytes");
        worst = worst.max(used);
        if r.is_ok() {
            recovered += 1;
            // what it wrote is a whole log
            let whole = std::fs::read(&output).unwrap();
            assert_eq!(
                bsmc_log::scan_records::<()>(&whole, |_| Ok(())).unwrap(),
                None,
                "case {case}: the recovered file is not whole"
            );
        }
        assert_eq!(temporaries(&d), Vec::<String>::new(), "case {case}");

        let base = LIVE.load(Relaxed);
        PEAK.store(base, Relaxed);
        let r = std::panic::catch_unwind(|| bsmc_sim::RunData::load(&input, &columns));
        let used = PEAK.load(Relaxed) - base;
        let r = r.unwrap_or_else(|_| panic!("case {case}: identify's reader panicked"));
        assert!(used <= bound, "case {case}: identify reserved {used} bytes");
        read += usize::from(r.is_ok());
    }
    // most damage is in a chunk: a damaged chunk and all after it are lost,
    // but the header is rarely hit
    assert!(recovered > CASES / 2, "{recovered} of {CASES} recovered");
    eprintln!(
        "{recovered} of {CASES} damaged logs recovered, {read} read whole by identify; \
         at most {:.1} MB reserved at once (logs of {:.0} kB)",
        worst as f64 / 1e6,
        logs[0].len().max(logs[1].len()) as f64 / 1e3
    );

    // the whole commands on a sample: exit 0 or 1, one line on failure, no
    // temporary left, and the command run again answers the same way
    let mut rng = Rng(0x5eed_0033);
    for case in 0..60 {
        let bytes = damage(&logs[case % 2], &mut rng);
        std::fs::write(&input, &bytes).unwrap();
        let (i, o) = (input.to_str().unwrap(), output.to_str().unwrap());
        for args in [vec!["recover", i, o], vec!["identify", i]] {
            let first = bsmc(&args);
            let code = first.status.code();
            assert!(
                matches!(code, Some(0 | 1)),
                "case {case}: {args:?} exited {:?}: {}",
                first.status,
                String::from_utf8_lossy(&first.stderr)
            );
            if code == Some(1) {
                let err = String::from_utf8_lossy(&first.stderr);
                assert_eq!(err.trim_end().lines().count(), 1, "case {case}: {err}");
            }
            assert_eq!(temporaries(&d), Vec::<String>::new(), "case {case}");
            assert_eq!(
                bsmc(&args).status.code(),
                code,
                "case {case}: {args:?} again"
            );
        }
    }
    std::fs::remove_dir_all(&d).unwrap();
}
