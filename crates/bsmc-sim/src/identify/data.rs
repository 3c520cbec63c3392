//! The recorded runs `identify` reads: time, applied voltage and angle, from
//! CSV (named columns) or bsmc's MCAP logs.

use super::*;

/// One recorded run: time, applied voltage and measured angle per sample.
#[derive(Clone, Debug, PartialEq)]
pub struct RunData {
    /// A name for messages (the file).
    pub name: String,
    /// Sample times (s), strictly increasing.
    pub t: Vec<f64>,
    /// Voltage applied over `[t_i, t_(i+1))` (V).
    pub volts: Vec<f64>,
    /// Measured angle at `t_i` (rad).
    pub y: Vec<f64>,
}

/// The column names of a CSV run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CsvColumns {
    /// Time (s). Default `t`.
    pub time: String,
    /// Applied voltage (V). Default `voltage`.
    pub voltage: String,
    /// Angle (rad). Default `y`.
    pub angle: String,
}

impl Default for CsvColumns {
    /// The columns of `bsmc run --csv`: `t`, `voltage`, `y`.
    fn default() -> Self {
        Self {
            time: "t".into(),
            voltage: "voltage".into(),
            angle: "y".into(),
        }
    }
}

impl RunData {
    /// A run from arrays, checked: equal lengths, finite values, strictly
    /// increasing time.
    pub fn new(
        name: impl Into<String>,
        t: Vec<f64>,
        volts: Vec<f64>,
        y: Vec<f64>,
    ) -> Result<Self, IdentifyError> {
        let name = name.into();
        if t.len() != volts.len() || t.len() != y.len() {
            return Err(IdentifyError::LengthMismatch {
                source_name: name,
                t: t.len(),
                volts: volts.len(),
                y: y.len(),
            });
        }
        for (column, xs) in [("t", &t), ("volts", &volts), ("y", &y)] {
            if let Some(row) = xs.iter().position(|x| !x.is_finite()) {
                return Err(IdentifyError::NonFinite {
                    source_name: name,
                    column,
                    row,
                });
            }
        }
        if let Some(i) = t.windows(2).position(|w| w[1] <= w[0]) {
            return Err(IdentifyError::TimeNotIncreasing {
                source_name: name,
                row: i + 1,
                previous: t[i],
                time: t[i + 1],
            });
        }
        Ok(Self { name, t, volts, y })
    }

    /// Reads a run: a bsmc MCAP log (`.mcap`, or any file that starts with
    /// MCAP's magic, such as a killed run's `.NAME.partial`) or else a CSV
    /// file.
    pub fn load(path: &Path, columns: &CsvColumns) -> Result<Self, IdentifyError> {
        let by_name = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("mcap"));
        if by_name || starts_with_mcap_magic(path) {
            Self::from_mcap(path)
        } else {
            Self::from_csv(path, columns)
        }
    }

    /// Reads a CSV run with a header row (`#` starts a comment line).
    pub fn from_csv(path: &Path, columns: &CsvColumns) -> Result<Self, IdentifyError> {
        let name = path.display().to_string();
        let text = String::from_utf8(read_recording(path)?).map_err(|_| IdentifyError::Read {
            source_name: name.clone(),
            message: "not UTF-8 text".to_string(),
        })?;
        Self::from_csv_text(&name, &text, columns)
    }

    /// Parses CSV text (see [`RunData::from_csv`]).
    pub fn from_csv_text(
        name: &str,
        text: &str,
        columns: &CsvColumns,
    ) -> Result<Self, IdentifyError> {
        let read = |message: String| IdentifyError::Read {
            source_name: name.to_string(),
            message,
        };
        let mut reader = csv::ReaderBuilder::new()
            .comment(Some(b'#'))
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        let header = reader
            .headers()
            .map_err(|e| read(format!("header: {e}")))?
            .clone();
        let find = |col: &str| {
            header
                .iter()
                .position(|h| h == col)
                .ok_or_else(|| IdentifyError::MissingColumn {
                    source_name: name.to_string(),
                    column: col.to_string(),
                    available: header.iter().collect::<Vec<_>>().join(", "),
                })
        };
        let (it, iv, iy) = (
            find(&columns.time)?,
            find(&columns.voltage)?,
            find(&columns.angle)?,
        );
        let (mut t, mut v, mut y) = (Vec::new(), Vec::new(), Vec::new());
        for (row, rec) in reader.records().enumerate() {
            let rec = rec.map_err(|e| read(format!("row {}: {e}", row + 1)))?;
            let get = |i: usize, col: &str| -> Result<f64, IdentifyError> {
                let s = rec.get(i).unwrap_or("");
                s.parse::<f64>()
                    .map_err(|_| read(format!("row {}: `{col}` = {s:?} is not a number", row + 1)))
            };
            t.push(get(it, &columns.time)?);
            v.push(get(iv, &columns.voltage)?);
            y.push(get(iy, &columns.angle)?);
        }
        Self::new(name, t, v, y)
    }

    /// Reads a bsmc MCAP log: the angle from `/bsmc/measurement` (`y`), the
    /// applied voltage from `/bsmc/control` (`voltage`), paired by log
    /// time; time counts from the first pair.
    pub fn from_mcap(path: &Path) -> Result<Self, IdentifyError> {
        use bsmc_log::AnyRecord;
        let name = path.display().to_string();
        let read = |message: String| IdentifyError::Read {
            source_name: name.clone(),
            message,
        };
        let bytes = read_recording(path)?;
        // a killed log has no footer: it reads up to where it was cut
        let killed = |e: String| {
            read(format!(
                "{e}: a log cut short (a killed run's `.NAME.partial`?); \
                 `bsmc recover {} OUT.mcap` makes it whole",
                path.display()
            ))
        };
        // the two topics' channels by id: (is the measurement, encoding)
        let mut channels: std::collections::HashMap<u16, (bool, String)> = Default::default();
        let mut ys: Vec<(u64, f64)> = Vec::new();
        let mut vs: Vec<(u64, f64)> = Vec::new();
        let tail = bsmc_log::scan_records(&bytes, |rec| -> Result<(), IdentifyError> {
            use mcap::records::Record;
            match rec {
                Record::Channel(c) => {
                    let measurement = match c.topic.as_str() {
                        "/bsmc/measurement" => true,
                        "/bsmc/control" => false,
                        _ => return Ok(()),
                    };
                    channels.insert(c.id, (measurement, c.message_encoding));
                }
                Record::Message { header, data } => {
                    let Some((measurement, encoding)) = channels.get(&header.channel_id) else {
                        return Ok(());
                    };
                    let measurement = *measurement;
                    let (topic, field) = if measurement {
                        ("/bsmc/measurement", "y")
                    } else {
                        ("/bsmc/control", "voltage")
                    };
                    // the JSON encoding (`--log-encoding json`) by its field names
                    let x = if encoding == "json" {
                        let v: serde_json::Value = serde_json::from_slice(&data)
                            .map_err(|e| read(format!("{topic}: {e}")))?;
                        // a non-finite value is written as null: the sample is left out
                        v.get(field).and_then(serde_json::Value::as_f64)
                    } else {
                        match AnyRecord::decode(topic, encoding, &data)
                            .map_err(|e| read(e.to_string()))?
                        {
                            AnyRecord::Measurement(r) => Some(r.y),
                            AnyRecord::Control(r) => Some(r.voltage),
                            _ => None,
                        }
                    };
                    if let Some(x) = x {
                        let into = if measurement { &mut ys } else { &mut vs };
                        into.push((header.log_time, x));
                    }
                }
                _ => {}
            }
            Ok(())
        })?;
        if let Some(why) = tail {
            return Err(killed(why));
        }
        if ys.is_empty() || vs.is_empty() {
            return Err(read(format!(
                "no messages on /bsmc/measurement ({}) or /bsmc/control ({}): not a bsmc run log",
                ys.len(),
                vs.len()
            )));
        }
        ys.sort_by_key(|p| p.0);
        vs.sort_by_key(|p| p.0);
        let mut t = Vec::with_capacity(ys.len());
        let mut volts = Vec::with_capacity(ys.len());
        let mut y = Vec::with_capacity(ys.len());
        let mut j = 0usize;
        let t0 = ys[0].0;
        for (lt, yv) in ys {
            while j < vs.len() && vs[j].0 < lt {
                j += 1;
            }
            if let Some((vt, v)) = vs.get(j) {
                if *vt == lt {
                    t.push((lt - t0) as f64 * 1e-9);
                    volts.push(*v);
                    y.push(yv);
                }
            }
        }
        Self::new(name, t, volts, y)
    }

    /// Duration (s).
    pub fn duration_secs(&self) -> f64 {
        match (self.t.first(), self.t.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }
}

/// Whether `path` is a regular file that starts with MCAP's magic bytes
/// (read at most 8 bytes; anything else is left to the reader, which names
/// the error).
fn starts_with_mcap_magic(path: &Path) -> bool {
    use std::io::Read;
    // a FIFO or a device is never opened here (opening a FIFO blocks until
    // a writer comes): the reader refuses it with its own message
    if !std::fs::metadata(path).is_ok_and(|m| m.is_file()) {
        return false;
    }
    let mut head = [0u8; 8];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut head))
        .is_ok_and(|()| head == *mcap::MAGIC)
}

/// A recording's bytes, read with [`crate::MAX_RECORDING_BYTES`] as the bound.
fn read_recording(path: &Path) -> Result<Vec<u8>, IdentifyError> {
    bsmc_log::read_bounded(path, crate::MAX_RECORDING_BYTES).map_err(|e| IdentifyError::Read {
        source_name: path.display().to_string(),
        message: e.to_string(),
    })
}
