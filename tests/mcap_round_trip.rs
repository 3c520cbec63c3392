//! MCAP logs of simulated runs, read back with the `mcap` crate, hold every
//! message of every channel, in order, with its schema, and values equal to
//! the run's recorded columns, in both encodings (protobuf, the default, and
//! JSON); every compression round-trips, and the default log of a 20 s run
//! is smaller than the JSON one (0.93x: the 0.5x is out of reach of
//! a lossless encoding, BENCHMARKS.md "Log size").

use std::collections::BTreeMap;
use std::io::Cursor;
use std::process::Command;

use bsmc::Preset;
use bsmc_log::{
    topics, AnyRecord, BackgroundLogger, Compression, Encoding, Kind, LogOptions, LogStart, Logger,
};
use bsmc_sim::run_logged;
use bsmc_sim::{Metrics, Recording, RunOptions, Scenario};
use serde_json::Value;

const TOPICS: [&str; 5] = [
    topics::REFERENCE,
    topics::MEASUREMENT,
    topics::CONTROL,
    topics::ESTIMATES,
    topics::PLANT,
];

/// Where each recorded column is in the log: (topic, JSON path).
/// `t` is the log time; every other column must be listed here.
fn field_of(column: &str) -> Option<(&'static str, Vec<&'static str>)> {
    let (topic, path): (&str, &[&str]) = match column {
        "y" => (topics::MEASUREMENT, &["y"]),
        "y_d" => (topics::REFERENCE, &["y_d"]),
        "e" => (topics::CONTROL, &["w1"]),
        "q" => (topics::PLANT, &["q"]),
        "v" => (topics::PLANT, &["v"]),
        "z" => (topics::PLANT, &["z"]),
        "friction" => (topics::PLANT, &["friction"]),
        "d_v" => (topics::PLANT, &["d_v"]),
        "v_dist" => (topics::PLANT, &["v_dist"]),
        "voltage" => (topics::CONTROL, &["voltage"]),
        "v_d" => (topics::CONTROL, &["v_desired"]),
        "v_unsat" => (topics::CONTROL, &["v_unsaturated"]),
        "friction_hat" => (topics::CONTROL, &["friction_hat"]),
        "w2" => (topics::CONTROL, &["w2"]),
        "s" => (topics::CONTROL, &["s"]),
        "term_backstepping" => (topics::CONTROL, &["terms", "backstepping"]),
        "term_sliding_mode" => (topics::CONTROL, &["terms", "sliding_mode"]),
        "term_fwnn" => (topics::CONTROL, &["terms", "fwnn"]),
        "term_friction" => (topics::CONTROL, &["terms", "friction"]),
        "term_deadzone" => (topics::CONTROL, &["terms", "deadzone"]),
        "saturated" => (topics::CONTROL, &["faults", "saturated"]),
        "fault" => (topics::CONTROL, &["faults", "rejected"]),
        "x1_hat" => (topics::ESTIMATES, &["x1_hat"]),
        "x2_hat" => (topics::ESTIMATES, &["x2_hat"]),
        "theta2_norm" => (topics::ESTIMATES, &["theta2_norm"]),
        "mr" => (topics::ESTIMATES, &["deadzone", "mr"]),
        "ml" => (topics::ESTIMATES, &["deadzone", "ml"]),
        "dmr" => (topics::ESTIMATES, &["deadzone", "dmr"]),
        "dml" => (topics::ESTIMATES, &["deadzone", "dml"]),
        "sigma0" => (topics::ESTIMATES, &["friction", "sigma0"]),
        "sigma3" => (topics::ESTIMATES, &["friction", "sigma3"]),
        "sigma4" => (topics::ESTIMATES, &["friction", "sigma4"]),
        "alpha" => (topics::ESTIMATES, &["friction", "alpha"]),
        "z_hat" => (topics::ESTIMATES, &["friction", "z"]),
        // the order-n plants' own columns
        "x3_hat" => (topics::ESTIMATES, &["x3_hat"]),
        "x4_hat" => (topics::ESTIMATES, &["x4_hat"]),
        "w3" => (topics::CONTROL, &["w3"]),
        "w4" => (topics::CONTROL, &["w4"]),
        "current" => (topics::PLANT, &["current"]),
        "q_drive" => (topics::PLANT, &["q_drive"]),
        "v_drive" => (topics::PLANT, &["v_drive"]),
        "theta3_norm" => (topics::ESTIMATES, &["theta3_norm"]),
        "theta4_norm" => (topics::ESTIMATES, &["theta4_norm"]),
        _ => return None,
    };
    Some((topic, path.to_vec()))
}

/// A JSON value with each number kept as its text: serde_json's default
/// float parser may be 1 ulp off, `str::parse::<f64>` is correctly rounded,
/// so the exact comparison parses the text.
#[derive(Debug, PartialEq)]
enum Exact {
    Num(f64),
    Bool(bool),
    Null,
    Obj(BTreeMap<String, Exact>),
}

fn exact(text: &str) -> Exact {
    fn value(s: &mut &str) -> Exact {
        *s = s.trim_start();
        if let Some(rest) = s.strip_prefix('{') {
            *s = rest;
            let mut m = BTreeMap::new();
            loop {
                *s = s.trim_start().trim_start_matches(',').trim_start();
                if let Some(rest) = s.strip_prefix('}') {
                    *s = rest;
                    return Exact::Obj(m);
                }
                let rest = s.strip_prefix('"').expect("key");
                let end = rest.find('"').expect("key end");
                let key = rest[..end].to_string();
                *s = rest[end + 1..]
                    .trim_start()
                    .strip_prefix(':')
                    .expect("colon");
                m.insert(key, value(s));
            }
        }
        for (word, v) in [
            ("true", Exact::Bool(true)),
            ("false", Exact::Bool(false)),
            ("null", Exact::Null),
        ] {
            if let Some(rest) = s.strip_prefix(word) {
                *s = rest;
                return v;
            }
        }
        let end = s.find([',', '}']).unwrap_or(s.len());
        let n = s[..end].trim().parse::<f64>().expect("number");
        *s = &s[end..];
        Exact::Num(n)
    }
    let mut s = text;
    value(&mut s)
}

/// A decoded protobuf record's JSON (numbers held as `f64`, exactly).
fn exact_value(v: &Value) -> Exact {
    match v {
        Value::Number(n) => Exact::Num(n.as_f64().expect("f64")),
        Value::Bool(b) => Exact::Bool(*b),
        Value::Null => Exact::Null,
        Value::Object(o) => {
            Exact::Obj(o.iter().map(|(k, v)| (k.clone(), exact_value(v))).collect())
        }
        other => panic!("unexpected {other}"),
    }
}

/// A recorded value as it must appear in JSON (non-finite numbers are null).
fn as_json(x: f64) -> Exact {
    if x.is_finite() {
        Exact::Num(x)
    } else {
        Exact::Null
    }
}

/// A fixed log start (2023-11-14T22:13:20Z): identical runs log identical messages.
const FIXED_START: LogStart = LogStart::UnixNs(1_700_000_000_000_000_000);

fn logged_run(
    scenario: &str,
    t_end: f64,
    options: LogOptions,
    background: bool,
) -> (Vec<u8>, Recording, Metrics) {
    let scenario = Scenario::load(scenario).unwrap();
    let opts = RunOptions {
        t_end: Some(t_end),
        record: false,
    };
    let mut rec = Recording::default();
    let (bytes, metrics) = if background {
        let mut log = BackgroundLogger::new(Cursor::new(Vec::new()), options).unwrap();
        let m = run_logged(&scenario, Preset::Bsdfc, opts, &mut log, |s| rec.push(s)).unwrap();
        (log.finish().unwrap().into_inner(), m)
    } else {
        let mut log = Logger::new(Cursor::new(Vec::new()), options).unwrap();
        let m = run_logged(&scenario, Preset::Bsdfc, opts, &mut log, |s| rec.push(s)).unwrap();
        (log.finish().unwrap().into_inner(), m)
    };
    (bytes, rec, metrics)
}

struct Decoded {
    topic: String,
    sequence: u32,
    log_time: u64,
    publish_time: u64,
    data: Vec<u8>,
    value: Value,
    exact: Exact,
}

fn decode(bytes: &[u8]) -> Vec<Decoded> {
    mcap::MessageStream::new(bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            let schema = m
                .channel
                .schema
                .as_ref()
                .expect("every channel has a schema");
            let (value, exact) = match m.channel.message_encoding.as_str() {
                "json" => {
                    assert_eq!(schema.encoding, "jsonschema");
                    (
                        serde_json::from_slice(&m.data).expect("JSON message"),
                        exact(std::str::from_utf8(&m.data).expect("UTF-8")),
                    )
                }
                "protobuf" => {
                    assert_eq!(schema.encoding, "protobuf");
                    let r = AnyRecord::decode(&m.channel.topic, "protobuf", &m.data)
                        .expect("a bsmc protobuf message");
                    // non-finite values compared as JSON has them (null)
                    let v = r.to_json();
                    let e = exact_value(&v);
                    (v, e)
                }
                other => panic!("message encoding {other}"),
            };
            Decoded {
                topic: m.channel.topic.clone(),
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.publish_time,
                value,
                exact,
                data: m.data.into_owned(),
            }
        })
        .collect()
}

fn metadata(bytes: &[u8]) -> BTreeMap<String, BTreeMap<String, String>> {
    let summary = mcap::read::Summary::read(bytes)
        .unwrap()
        .expect("summary section");
    summary
        .metadata_indexes
        .iter()
        .map(|ix| {
            let m = mcap::read::metadata(bytes, ix).unwrap();
            (m.name, m.metadata)
        })
        .collect()
}

/// Every recorded column (but `t`) equals its field in every message of its topic.
fn assert_every_column(by_topic: &BTreeMap<&str, Vec<&Decoded>>, rec: &Recording) {
    for col in rec.column_names() {
        if col == "t" {
            continue;
        }
        let (topic, path) =
            field_of(col).unwrap_or_else(|| panic!("column `{col}` has no MCAP field"));
        let values = rec.column(col).unwrap();
        for (k, m) in by_topic[topic].iter().enumerate() {
            let mut v = &m.exact;
            for p in &path {
                v = match v {
                    Exact::Obj(o) => &o[*p],
                    other => panic!("{col}: {other:?} is not an object"),
                };
            }
            let want = if path[0] == "faults" {
                Exact::Bool(values[k] != 0.0)
            } else {
                as_json(values[k])
            };
            assert_eq!(*v, want, "{col} at step {k} ({topic}.{})", path.join("."));
        }
    }
}

#[test]
fn an_order_n_run_logs_every_recorded_column_and_its_configuration() {
    // the flexible joint (n = 4) with its payload change: the plant, the
    // observer's link states and the drive-side friction estimates
    let (bytes, rec, metrics) = logged_run(
        "flexible-joint-vertical-disturbed",
        0.5,
        LogOptions::new(),
        false,
    );
    assert_eq!(rec.t.len(), 1000);
    assert_eq!(metrics.steps, 1000);
    let msgs = decode(&bytes);
    assert_eq!(msgs.len(), 5 * 1000);
    let mut by_topic: BTreeMap<&str, Vec<&Decoded>> = BTreeMap::new();
    for m in &msgs {
        let topic = TOPICS.iter().find(|t| **t == m.topic).unwrap();
        by_topic.entry(topic).or_default().push(m);
    }
    assert_eq!(
        rec.extra_names,
        [
            "x3_hat",
            "x4_hat",
            "w3",
            "w4",
            "q_drive",
            "v_drive",
            "theta4_norm"
        ]
    );
    assert_every_column(&by_topic, &rec);
    // the paper's link records none of them, and its messages carry none
    assert!(by_topic[topics::PLANT][0].value.get("q_drive").is_some());
    let (bytes2, rec2, _) = logged_run("paper-sim", 0.1, LogOptions::new(), false);
    assert!(rec2.extra_names.is_empty());
    let plain = decode(&bytes2);
    assert!(plain.iter().all(|m| ["w3", "x3_hat", "q_drive", "current"]
        .iter()
        .all(|k| m.value.get(k).is_none())));
    // the bsmc.config record holds the order-4 configuration it ran
    let meta = metadata(&bytes);
    let cfg: Value = serde_json::from_str(&meta["bsmc.config"]["controller"]).unwrap();
    assert_eq!(cfg["order"], 4);
    assert_eq!(cfg["derivatives"], "exact");
    assert_eq!(cfg["gains"]["c"].as_array().unwrap().len(), 4);
    assert!(cfg["friction"][3]["velocity_scale"].as_f64().unwrap() > 0.0);
    assert!(cfg["friction"][1].is_null());
}

#[test]
fn every_message_of_every_channel_in_order_equals_the_recorded_columns() {
    every_message_equals_the_recorded_columns(Encoding::Protobuf);
}

#[test]
fn every_json_message_of_every_channel_in_order_equals_the_recorded_columns() {
    every_message_equals_the_recorded_columns(Encoding::Json);
}

fn every_message_equals_the_recorded_columns(encoding: Encoding) {
    // disturbed: the voltage pulse at 5 s exercises v_dist
    let (bytes, rec, metrics) = logged_run(
        "paper-sim-disturbed",
        6.0,
        LogOptions::new().encoding(encoding),
        false,
    );
    let steps = rec.t.len();
    assert_eq!(steps as u64, metrics.steps);
    assert_eq!(steps, 3000);

    // schemas: one per channel, named, a FileDescriptorSet or JSON Schema each
    let summary = mcap::read::Summary::read(&bytes).unwrap().unwrap();
    let mut channel_topics: Vec<_> = summary.channels.values().map(|c| c.topic.clone()).collect();
    channel_topics.sort();
    let mut expected: Vec<_> = TOPICS.iter().map(|t| t.to_string()).collect();
    expected.sort();
    assert_eq!(channel_topics, expected);
    for c in summary.channels.values() {
        let kind = Kind::ALL
            .into_iter()
            .find(|k| k.topic() == c.topic)
            .unwrap();
        let schema = c.schema.as_ref().unwrap();
        assert_eq!(schema.name, kind.schema_name());
        assert_eq!(schema.encoding, encoding.schema_encoding());
        assert_eq!(c.message_encoding, encoding.message_encoding());
        if encoding == Encoding::Json {
            let doc: Value = serde_json::from_slice(&schema.data).unwrap();
            assert_eq!(doc, kind.json_schema());
            assert_eq!(doc["type"], "object");
        } else {
            let set: prost_types::FileDescriptorSet =
                prost::Message::decode(schema.data.as_ref()).unwrap();
            assert_eq!(set, kind.protobuf_schema());
            let file = &set.file[0];
            // the schema's name is the message's full name
            assert_eq!(
                format!("{}.{}", file.package(), file.message_type[0].name()),
                kind.schema_name()
            );
        }
    }
    let stats = summary.stats.as_ref().unwrap();
    assert_eq!(stats.message_count, 5 * steps as u64);
    assert!(stats
        .channel_message_counts
        .values()
        .all(|&n| n == steps as u64));

    // messages: in file order, each step's five at the same log time, sequences 0..steps
    let msgs = decode(&bytes);
    assert_eq!(msgs.len(), 5 * steps);
    let mut next_seq: BTreeMap<&str, u32> = BTreeMap::new();
    let mut by_topic: BTreeMap<&str, Vec<&Decoded>> = BTreeMap::new();
    let meta = metadata(&bytes);
    let start: u64 = meta["bsmc.run"]["log_start_ns"].parse().unwrap();
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64;
    assert!(
        start <= now && now - start < 3_600_000_000_000,
        "the log starts at the wall-clock time of the run ({start} ns)"
    );
    let mut last_time = 0;
    for m in &msgs {
        let topic = TOPICS.iter().find(|t| **t == m.topic).unwrap();
        let seq = next_seq.entry(topic).or_insert(0);
        assert_eq!(m.sequence, *seq, "{topic}: sequence");
        *seq += 1;
        let t = rec.t[m.sequence as usize];
        assert_eq!(
            m.log_time - start,
            (t * 1e9).round() as u64,
            "log time = start + t in ns"
        );
        assert_eq!(m.publish_time, m.log_time);
        assert!(m.log_time >= last_time, "messages in time order");
        last_time = m.log_time;
        by_topic.entry(topic).or_default().push(m);
    }
    assert!(by_topic.values().all(|v| v.len() == steps));

    // values: every recorded column, exactly
    assert_every_column(&by_topic, &rec);
    // and the fields the recording does not have
    let r = Scenario::load("paper-sim-disturbed")
        .unwrap()
        .reference_at(rec.t[700]);
    let Exact::Obj(m) = &by_topic[topics::REFERENCE][700].exact else {
        panic!("object")
    };
    assert_eq!(m["y_d_dot"], as_json(r.y_d_dot));
    assert_eq!(m["y_d_ddot"], as_json(r.y_d_ddot));
    assert!(by_topic[topics::ESTIMATES][0]
        .value
        .get("theta1_norm")
        .is_none());
    assert!(
        rec.v_dist.iter().any(|v| *v != 0.0),
        "the disturbance is on"
    );

    // metadata: run, configuration, summary metrics
    let md = metadata(&bytes);
    assert_eq!(
        md.keys().collect::<Vec<_>>(),
        ["bsmc.config", "bsmc.run", "bsmc.summary"]
    );
    let run = &md["bsmc.run"];
    assert_eq!(run["scenario"], "paper-sim-disturbed");
    assert_eq!(run["preset"], "bsdfc");
    assert_eq!(
        run["application"],
        concat!("bsmc ", env!("CARGO_PKG_VERSION"))
    );
    assert_eq!(run["bsmc_log_version"], bsmc_log::VERSION);
    assert_eq!(run["dt_secs"], "0.002");
    assert_eq!(run["encoding"], encoding.name());
    let config = &md["bsmc.config"];
    let controller: Value = serde_json::from_str(&config["controller"]).unwrap();
    assert_eq!(controller["dt_secs"], 0.002);
    assert_eq!(controller["switches"]["deadzone_compensation"], true);
    let scenario: Value = serde_json::from_str(&config["scenario"]).unwrap();
    assert_eq!(scenario["name"], "paper-sim-disturbed");
    assert!(config["controller_debug"].starts_with("ControllerConfig"));
    let summary_md = &md["bsmc.summary"];
    // compared as parsed from text on both sides (serde_json's parser may be 1 ulp off)
    let logged: Value = serde_json::from_str(&summary_md["metrics"]).unwrap();
    let direct: Value = serde_json::from_str(&serde_json::to_string(&metrics).unwrap()).unwrap();
    assert_eq!(logged, direct);
    assert_eq!(summary_md["steps"], steps.to_string());
    assert_eq!(summary_md["preset"], "bsdfc");
}

#[test]
fn every_compression_round_trips_and_the_default_log_is_smaller_than_the_json_one() {
    let mut sizes = Vec::new();
    let mut reference: Option<Vec<Decoded>> = None;
    for c in Compression::ALL {
        let (bytes, rec, _) = logged_run(
            "paper-sim",
            20.0,
            LogOptions::new().compression(c).start(FIXED_START),
            false,
        );
        assert_eq!(rec.t.len(), 10_000);
        // every chunk names the codec and stays within the default size uncompressed
        let mut chunks = 0;
        for r in mcap::read::LinearReader::new(&bytes).unwrap() {
            if let mcap::records::Record::Chunk { header, .. } = r.unwrap() {
                let name = if c == Compression::None { "" } else { c.name() };
                assert_eq!(header.compression, name);
                assert!(
                    header.uncompressed_size <= bsmc_log::DEFAULT_CHUNK_SIZE_BYTES,
                    "{}",
                    header.uncompressed_size
                );
                chunks += 1;
            }
        }
        // about 73 of the default 64 KiB (18 of 256 KiB)
        assert!(chunks > 60, "{chunks} chunks");
        let msgs = decode(&bytes);
        assert_eq!(msgs.len(), 5 * 10_000);
        match &reference {
            None => reference = Some(msgs),
            Some(r) => {
                assert_eq!(r.len(), msgs.len());
                for (a, b) in r.iter().zip(&msgs) {
                    assert_eq!(
                        (&a.topic, a.sequence, a.log_time),
                        (&b.topic, b.sequence, b.log_time)
                    );
                    assert_eq!(a.data, b.data, "{c}: identical payloads");
                }
            }
        }
        sizes.push((c, bytes.len()));
    }
    let (json, _, _) = logged_run(
        "paper-sim",
        20.0,
        LogOptions::new()
            .encoding(Encoding::Json)
            .start(FIXED_START),
        false,
    );
    for (c, n) in &sizes {
        eprintln!("20 s paper-sim run, protobuf, {c}: {n} bytes");
    }
    eprintln!("20 s paper-sim run, json, zstd: {} bytes", json.len());
    let none = sizes[0].1 as f64;
    let zstd = sizes[2].1 as f64;
    assert!(none / zstd >= 1.5, "zstd {zstd} vs none {none}");
    // The default log (protobuf, zstd) against the JSON one (zstd), measured
    // 3.46 MB against 3.72 MB (0.93x). Both carry the same full-precision
    // doubles, which no lossless coding of these messages gets much below
    // ~2 MB (zstd -19 of the whole uncompressed file: 2.08 MB; each column
    // alone: 7.5 bytes a value, measured once), and the same 0.8 MB of MCAP message
    // indexes: BENCHMARKS.md, "Log size".
    assert!(
        zstd <= 0.95 * json.len() as f64,
        "protobuf {zstd} bytes vs json {} bytes",
        json.len()
    );
    assert_eq!(
        LogOptions::new().get_compression(),
        Compression::Zstd,
        "zstd is the default"
    );
    assert_eq!(LogOptions::new().get_encoding(), Encoding::Protobuf);
}

#[test]
fn the_background_logger_writes_the_same_messages() {
    let (a, _, _) = logged_run(
        "paper-sim-vertical",
        2.0,
        LogOptions::new().start(FIXED_START),
        false,
    );
    let (b, _, _) = logged_run(
        "paper-sim-vertical",
        2.0,
        LogOptions::new().start(FIXED_START),
        true,
    );
    let (a, b) = (decode(&a), decode(&b));
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(
            (&x.topic, x.sequence, x.log_time, &x.data),
            (&y.topic, y.sequence, y.log_time, &y.data)
        );
    }
}

#[test]
fn cli_run_writes_a_finished_log_with_one_message_per_step_per_channel() {
    let dir = std::env::temp_dir().join(format!("bsmc-mcap-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for codec in ["zstd", "lz4", "none"] {
        let path = dir.join(format!("run-{codec}.mcap"));
        let out = Command::new(env!("CARGO_BIN_EXE_bsmc"))
            .args([
                "run",
                "-s",
                "paper-experiment",
                "-p",
                "bsc",
                "--t-end",
                "1",
                "--json",
            ])
            .args(["--mcap-compression", codec, "--mcap"])
            .arg(&path)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let metrics: Value = serde_json::from_slice(&out.stdout).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::read::Summary::read(&bytes)
            .unwrap()
            .expect("finished file");
        let stats = summary.stats.unwrap();
        assert_eq!(stats.message_count, 5 * 500);
        assert!(stats.channel_message_counts.values().all(|&n| n == 500));
        let md = metadata(&bytes);
        assert_eq!(md["bsmc.run"]["preset"], "bsc");
        assert_eq!(md["bsmc.run"]["compression"], codec);
        let logged: Value = serde_json::from_str(&md["bsmc.summary"]["metrics"]).unwrap();
        assert_eq!(logged, metrics);
    }
    let bad = Command::new(env!("CARGO_BIN_EXE_bsmc"))
        .args([
            "run",
            "--t-end",
            "0.1",
            "--mcap-compression",
            "gzip",
            "--mcap",
        ])
        .arg(dir.join("bad.mcap"))
        .output()
        .unwrap();
    // an argument error: exit status 2, naming the flag, the value and the choices
    assert_eq!(bad.status.code(), Some(2));
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        err.contains("gzip") && err.contains("--mcap-compression") && err.contains("zstd"),
        "{err}"
    );
    assert!(!dir.join("bad.mcap").exists(), "nothing written");
    let _ = std::fs::remove_dir_all(&dir);
}
