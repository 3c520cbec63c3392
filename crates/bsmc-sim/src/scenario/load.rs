//! Reading a scenario: TOML parsing with errors that name the key and line,
//! the shipped names, `--set` overrides and validation.

use std::path::Path;

use bsmc_core::Preset;

use super::*;
use crate::error::SimError;

/// Line number (1-based) of a byte offset.
fn line_of(text: &str, offset: usize) -> usize {
    text.get(..offset).map_or(0, |t| t.matches('\n').count()) + 1
}

/// The dotted key written on the line holding byte `offset` (`table.key`),
/// found from the line's `key =` and the nearest `[table]` header above it.
fn key_at(text: &str, offset: usize) -> Option<String> {
    let before = text.get(..offset)?;
    let start = before.rfind('\n').map_or(0, |i| i + 1);
    let line = text.get(start..)?.lines().next()?;
    let key = line.split_once('=')?.0.trim().trim_matches('"');
    if key.is_empty() || key.starts_with('[') {
        return None;
    }
    let table = before
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| l.starts_with('['))
        .map(|l| l.trim_matches(|c| c == '[' || c == ']').trim().to_string());
    Some(match table {
        Some(t) if !t.is_empty() => format!("{t}.{key}"),
        _ => key.to_string(),
    })
}

/// Sets dotted `key` in a scenario's TOML tree `root` from the literal
/// `value`, checking that the key exists and the value has its type.
fn set_in(root: &mut toml::Value, key: &str, value: &str) -> Result<(), SimError> {
    let bad = |message: String| SimError::BadSet {
        key: key.to_string(),
        message,
    };
    // one key, one value: a line break would smuggle in more TOML (which
    // was silently dropped), so it and any other control character are refused
    if let Some(c) = key.chars().chain(value.chars()).find(|c| c.is_control()) {
        return Err(bad(format!(
            "contains the control character {c:?} (one KEY=VALUE per --set, on one line)"
        )));
    }
    let parsed: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {value}")) {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or(toml::Value::String(value.to_string())),
        Err(_) => toml::Value::String(value.to_string()),
    };
    let parts: Vec<&str> = key.split('.').collect();
    // an optional key left unset (`[nominal]`) is absent from `root`: add
    // it, and let the schema say whether it exists
    if let Some((last, parents)) = parts.split_last() {
        let mut with = root.clone();
        let parent = parents
            .iter()
            .try_fold(&mut with, |v, p| v.get_mut(*p))
            .and_then(toml::Value::as_table_mut);
        if let Some(t) = parent.filter(|t| !parents.is_empty() && !t.contains_key(*last)) {
            let value = match &parsed {
                toml::Value::Integer(n) => toml::Value::Float(*n as f64),
                p => p.clone(),
            };
            t.insert((*last).to_string(), value);
            if with.clone().try_into::<Scenario>().is_ok() {
                *root = with;
                return Ok(());
            }
        }
    }
    let mut cur = &mut *root;
    for (i, part) in parts.iter().enumerate() {
        let table = cur
            .as_table_mut()
            .ok_or_else(|| bad("unknown key".into()))?;
        if !table.contains_key(*part) {
            // list what the table has, as a misspelled key in a file does
            let known: Vec<String> = table
                .iter()
                .map(|(k, v)| {
                    let prefix = parts.get(..i).map(|p| p.join(".")).unwrap_or_default();
                    let full = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    if v.is_table() {
                        format!("`{full}.*`")
                    } else {
                        format!("`{full}`")
                    }
                })
                .collect();
            return Err(bad(if known.is_empty() {
                "unknown key (`bsmc scenarios keys` lists them all)".to_string()
            } else {
                format!("unknown key, expected one of {}", known.join(", "))
            }));
        }
        let entry = table
            .get_mut(*part)
            .ok_or_else(|| bad("unknown key".into()))?;
        if i + 1 == parts.len() {
            // a list is set whole (`order_n.c=[25,25,25]`); a table, or a
            // list of tables, by its fields
            let list_of_values = entry
                .as_array()
                .is_some_and(|a| a.iter().all(|v| !v.is_table()))
                && parsed.is_array();
            if entry.is_table() || (entry.is_array() && !list_of_values) {
                return Err(bad(
                    "not a single value (set its fields, e.g. `gains.c1`)".into()
                ));
            }
            // accept an integer where a float is expected
            *entry = match (&*entry, parsed) {
                (toml::Value::Float(_), toml::Value::Integer(i)) => toml::Value::Float(i as f64),
                (_, p) => p,
            };
            // and in a list of floats (whether the list holds floats is the
            // schema's to say: try the integers as they are first)
            if root.clone().try_into::<Scenario>().is_err() {
                let mut floats = root.clone();
                if let Some(toml::Value::Array(items)) =
                    parts.iter().try_fold(&mut floats, |v, p| v.get_mut(*p))
                {
                    for item in items.iter_mut() {
                        if let toml::Value::Integer(n) = *item {
                            *item = toml::Value::Float(n as f64);
                        }
                    }
                }
                if floats.clone().try_into::<Scenario>().is_ok() {
                    *root = floats;
                }
            }
            return root
                .clone()
                .try_into::<Scenario>()
                .map(|_| ())
                .map_err(|e: toml::de::Error| bad(e.message().replace('\n', " ")));
        }
        cur = entry;
    }
    root.clone()
        .try_into::<Scenario>()
        .map(|_| ())
        .map_err(|e: toml::de::Error| bad(e.message().replace('\n', " ")))
}

/// Condenses a toml error to one line with its line number and, when the
/// message does not name it, the key.
fn toml_error(source: &str, text: &str, e: &toml::de::Error) -> SimError {
    let line = e.span().map(|s| line_of(text, s.start));
    let mut msg = e.message().replace('\n', " ");
    if let Some(key) = e.span().and_then(|s| key_at(text, s.start)) {
        if !msg.contains(&format!("`{key}`")) {
            msg = format!("`{key}`: {msg}");
        }
    }
    SimError::Scenario {
        source_name: source.to_string(),
        line,
        message: msg,
    }
}

impl Scenario {
    /// Names of the shipped scenarios.
    pub fn shipped_names() -> impl Iterator<Item = &'static str> {
        SHIPPED.iter().map(|(n, _)| *n)
    }

    /// Parses TOML text; `source` names the file in errors. A relative
    /// `reference.file` is taken from the working directory.
    pub fn from_toml(text: &str, source: &str) -> Result<Self, SimError> {
        Self::from_toml_in(text, source, Path::new(""))
    }

    /// [`Scenario::from_toml`] with relative files taken from `base`.
    fn from_toml_in(text: &str, source: &str, base: &Path) -> Result<Self, SimError> {
        let mut s: Scenario = toml::from_str(text).map_err(|e| toml_error(source, text, &e))?;
        s.read_files(base)?;
        s.validate()?;
        Ok(s)
    }

    /// Reads the files the scenario names (the `"csv"` reference's samples),
    /// resolving a relative path against `base` and writing it back resolved.
    fn read_files(&mut self, base: &Path) -> Result<(), SimError> {
        let r = &mut self.reference;
        if r.kind != ReferenceKind::Csv {
            r.trajectory = None;
            return Ok(());
        }
        let Some(file) = r.file.as_deref() else {
            return Err(invalid(
                "reference.file",
                "`reference.kind = \"csv\"` needs the trajectory file",
            ));
        };
        let path = Path::new(file);
        let path = if path.is_relative() && !base.as_os_str().is_empty() {
            base.join(path)
        } else {
            path.to_path_buf()
        };
        let loaded = signals::Trajectory::from_csv(&path)
            .map_err(|message| invalid("reference.file", &message))?;
        r.file = Some(path.to_string_lossy().into_owned());
        r.trajectory = Some(std::sync::Arc::new(loaded));
        Ok(())
    }

    /// The scenario as TOML with every key written out (defaults resolved):
    /// [`Scenario::from_toml`] of it gives back an equal scenario (floats are
    /// written in their shortest round-trip form).
    pub fn to_toml(&self) -> Result<String, SimError> {
        toml::to_string(self).map_err(|e| SimError::Serialize {
            what: "the scenario",
            message: e.to_string(),
        })
    }

    /// A shipped scenario by name, or a TOML file by path (anything with a
    /// `.toml` suffix or a path separator, or that exists on disk).
    pub fn load(name_or_path: &str) -> Result<Self, SimError> {
        if let Some((_, text)) = SHIPPED.iter().find(|(n, _)| *n == name_or_path) {
            return Self::from_toml(text, name_or_path);
        }
        let path = Path::new(name_or_path);
        let looks_like_path = name_or_path.ends_with(".toml")
            || name_or_path.contains(std::path::MAIN_SEPARATOR)
            || path.exists();
        if !looks_like_path {
            let known: Vec<&str> = Self::shipped_names().collect();
            return Err(SimError::UnknownScenario {
                name: name_or_path.to_string(),
                known: known.join(", "),
            });
        }
        let io = |message: String| SimError::Io {
            path: name_or_path.to_string(),
            message,
        };
        let bytes = bsmc_log::read_bounded(path, super::MAX_SCENARIO_BYTES)
            .map_err(|e| io(e.to_string()))?;
        let text = String::from_utf8(bytes).map_err(|_| io("not UTF-8 text".to_string()))?;
        let base = path.parent().unwrap_or(Path::new(""));
        let mut s = Self::from_toml_in(&text, name_or_path, base)?;
        if s.name == "custom" {
            // the file's name, if it prints as it is (no control characters)
            if let Some(stem) = path.file_stem().and_then(|x| x.to_str()) {
                if !stem.chars().any(char::is_control) {
                    s.name = stem.to_string();
                }
            }
        }
        Ok(s)
    }

    /// Sets the field at dotted path `key` (for example `gains.c1`) from a
    /// TOML literal (`30`, `"lugre"`, `true`); a bare word is taken as a
    /// string. Errors name the key.
    pub fn set(&mut self, key: &str, value: &str) -> Result<(), SimError> {
        self.set_all(&[(key, value)])
    }

    /// Sets several keys (as [`Scenario::set`], in order) and validates the
    /// result once, so that keys that depend on each other can be set in any
    /// order (`reference.kind = "csv"` and `reference.file`). Nothing changes
    /// on an error, which names the key.
    pub fn set_all<K: AsRef<str>, V: AsRef<str>>(
        &mut self,
        pairs: &[(K, V)],
    ) -> Result<(), SimError> {
        let mut root = toml::Value::try_from(&*self).map_err(|e| SimError::BadSet {
            key: pairs
                .first()
                .map(|(k, _)| k.as_ref().to_string())
                .unwrap_or_default(),
            message: e.to_string(),
        })?;
        for (key, value) in pairs {
            set_in(&mut root, key.as_ref(), value.as_ref())?;
        }
        let keys: Vec<&str> = pairs.iter().map(|(k, _)| k.as_ref()).collect();
        let next: Scenario = root
            .try_into()
            .map_err(|e: toml::de::Error| SimError::BadSet {
                key: keys.join(", "),
                message: e.message().replace('\n', " "),
            })?;
        self.accept(next, &keys)
    }

    /// Validates `next` (the scenario with `keys` set) and keeps it; an error
    /// about one of `keys` itself is reported as a bad `--set` of it.
    fn accept(&mut self, mut next: Scenario, keys: &[&str]) -> Result<(), SimError> {
        let bad = |key: &str, message: String| SimError::BadSet {
            key: key.to_string(),
            message,
        };
        // the samples are not part of the serialized scenario: read them
        // again (a path set here is taken from the working directory)
        next.read_files(Path::new(""))
            .and_then(|()| next.validate())
            .map_err(|e| match e {
                SimError::Config { field, message } if keys.contains(&field.as_str()) => {
                    bad(&field, message)
                }
                SimError::Controller(e)
                    if keys.contains(&crate::error::scenario_key(e.field())) =>
                {
                    bad(
                        crate::error::scenario_key(e.field()),
                        e.renamed(crate::error::scenario_key).to_string(),
                    )
                }
                other => other,
            })?;
        *self = next;
        Ok(())
    }

    /// Checks the plant constants `p`, naming each key `{section}.{key}`.
    fn check_link(&self, p: &PlantSpec, section: &str) -> Result<(), SimError> {
        let name = |key: &str| format!("{section}.{key}");
        let err = |key: &str, message: &str| invalid(&name(key), message);
        let pos = |x: f64, key: &str| positive(x, &name(key));
        let nonneg = |x: f64, key: &str| non_negative(x, &name(key));
        for (x, f) in [
            (p.m, "m"),
            (p.L, "L"),
            (p.n, "n"),
            (p.k_t, "k_t"),
            (p.R_m, "R_m"),
            (p.L_m, "L_m"),
            (p.k_s, "k_s"),
            (p.J_m, "J_m"),
        ] {
            pos(x, f)?;
        }
        nonneg(p.g, "g")?;
        if let Some(j) = p.J {
            pos(j, "J")?;
        }
        if let Some(t) = p.tau_g {
            nonneg(t, "tau_g")?;
        }
        pos(p.m_r, "m_r")?;
        pos(p.m_l, "m_l")?;
        nonneg(p.d_r, "d_r")?;
        if !(p.d_l.is_finite() && p.d_l <= 0.0) {
            return Err(err("d_l", "must be a finite number <= 0"));
        }
        if !(p.z_ba_fraction.is_finite() && (0.0..1.0).contains(&p.z_ba_fraction)) {
            return Err(err("z_ba_fraction", "must be in [0, 1)"));
        }
        super::build::link_params_of(p)
            .friction
            .validate()
            .map_err(|e| {
                // the friction model names its parameters `plant.<symbol>`
                let key = match e.field() {
                    "plant.z_ba" => "z_ba_fraction",
                    other => other.strip_prefix("plant.").unwrap_or(other),
                };
                // z_ba = z_ba_fraction F_c / sigma0: name every key it comes from
                let named = match e.field() {
                    "plant.z_ba" => {
                        format!("{section}.z_ba_fraction` * `{section}.F_c` / `{section}.sigma0")
                    }
                    _ => format!("{section}.{key}"),
                };
                err(key, &e.to_string().replace(e.field(), &named))
            })
    }

    /// Checks the values the plant and the runner depend on; the controller
    /// configuration is checked by [`bsmc_core`] when it is built.
    pub fn validate(&self) -> Result<(), SimError> {
        let (err, pos, nonneg) = (invalid, positive, non_negative);
        let fin = |x: f64, f: &str| {
            if x.is_finite() {
                Ok(())
            } else {
                Err(err(f, "must be a finite number"))
            }
        };
        // printed in tables and logs as they are: no terminal control
        // sequences (a description may span lines)
        if self.name.chars().any(char::is_control) {
            return Err(err("name", "must not contain control characters"));
        }
        if self
            .description
            .chars()
            .any(|c| c.is_control() && c != '\n' && c != '\t')
        {
            return Err(err(
                "description",
                "must not contain control characters (other than newlines and tabs)",
            ));
        }
        pos(self.duration_secs, "duration_secs")?;
        self.baseline.validate()?;
        if self.duration_secs > MAX_DURATION_SECS {
            return Err(err(
                "duration_secs",
                &format!("must be <= {MAX_DURATION_SECS} s (runs are recorded in memory)"),
            ));
        }
        fin(self.q0_rad, "q0_rad")?;
        nonneg(self.metrics_start_secs, "metrics_start_secs")?;
        pos(self.divergence_rad, "divergence_rad")?;
        fin(self.reference.amplitude_rad, "reference.amplitude_rad")?;
        nonneg(self.reference.frequency_rad_s, "reference.frequency_rad_s")?;
        let r = &self.reference;
        nonneg(r.start_secs, "reference.start_secs")?;
        pos(r.time_constant_secs, "reference.time_constant_secs")?;
        if !r.rate_rad_s.is_finite() {
            return Err(err("reference.rate_rad_s", "must be a finite number"));
        }
        pos(r.move_secs, "reference.move_secs")?;
        nonneg(r.end_frequency_rad_s, "reference.end_frequency_rad_s")?;
        pos(r.sweep_secs, "reference.sweep_secs")?;
        nonneg(r.fade_in_secs, "reference.fade_in_secs")?;
        if r.fade_in_secs > 0.0 && r.kind != ReferenceKind::Sine {
            return Err(err(
                "reference.fade_in_secs",
                "fades in the sine only (the other kinds start from rest by themselves)",
            ));
        }
        if r.kind == ReferenceKind::Csv && r.trajectory.is_none() {
            return Err(err(
                "reference.file",
                "the trajectory is not loaded (load the scenario from TOML, or set `reference.file`)",
            ));
        }
        // the plant, then the controller's model of it (the plant with the
        // `[nominal]` keys replaced), each error naming its own section
        self.check_link(&self.plant, "plant")?;
        self.check_link(&self.nominal_plant_spec(), "nominal")?;
        let p = &self.plant;
        nonneg(p.encoder_resolution_rad, "plant.encoder_resolution_rad")?;
        let sn = &self.sensor;
        nonneg(sn.resolution_rad, "sensor.resolution_rad")?;
        nonneg(sn.noise_rad, "sensor.noise_rad")?;
        if sn.latency_samples > 1000 {
            return Err(err(
                "sensor.latency_samples",
                "must be at most 1000 samples",
            ));
        }
        if sn.resolution_rad > 0.0
            && p.encoder_resolution_rad > 0.0
            && sn.resolution_rad != p.encoder_resolution_rad
        {
            return Err(err(
                "plant.encoder_resolution_rad",
                "is replaced by `sensor.resolution_rad`: set only that one",
            ));
        }
        pos(p.substep_secs, "plant.substep_secs")?;
        pos(p.tolerance, "plant.tolerance")?;
        pos(self.controller.dt_secs, "controller.dt_secs")?;
        if p.substep_secs > self.controller.dt_secs {
            return Err(err(
                "plant.substep_secs",
                "must not exceed `controller.dt_secs`",
            ));
        }
        if self.controller.dt_secs / p.substep_secs > 10_000.0 {
            return Err(err(
                "plant.substep_secs",
                "must be >= `controller.dt_secs` / 10000",
            ));
        }
        // the steps and sub-steps a run implies (a recording is checked when
        // one is asked for: `Scenario::budget(.., true)`)
        self.budget(None, false)?;
        for (i, pulse) in self.disturbances.voltage_pulses.iter().enumerate() {
            let f = format!("disturbances.voltage_pulses[{i}]");
            fin(pulse.start_secs, &f)?;
            fin(pulse.end_secs, &f)?;
            fin(pulse.volts, &f)?;
            if pulse.end_secs < pulse.start_secs {
                return Err(err(&f, "end_secs is before start_secs"));
            }
        }
        let mut prev = 0.0;
        for (i, g) in self.reference.schedule.iter().enumerate() {
            let f = format!("reference.schedule[{i}]");
            fin(g.start_secs, &f)?;
            nonneg(g.amplitude_rad, &f)?;
            nonneg(g.frequency_rad_s, &f)?;
            if g.start_secs < prev {
                return Err(err(&f, "segments must be in increasing start_secs order"));
            }
            prev = g.start_secs;
        }
        for (i, fault) in self.faults.iter().enumerate() {
            let f = format!("faults[{i}]");
            fault.validate(&f).map_err(|m| err(&f, &m))?;
        }
        for (i, m) in self.disturbances.mass_changes.iter().enumerate() {
            let f = format!("disturbances.mass_changes[{i}]");
            fin(m.time_secs, &f)?;
            fin(m.added_kg, &f)?;
            if p.m + m.added_kg <= 0.0 {
                return Err(err(&f, "the link mass would not be positive"));
            }
        }
        let o = &self.order_n;
        pos(o.filter_omega_n_t, "order_n.filter_omega_n_t")?;
        pos(o.filter_zeta, "order_n.filter_zeta")?;
        if !(0.0..=1.0).contains(&o.damping_beyond_step2) {
            return Err(err(
                "order_n.damping_beyond_step2",
                "must be a factor in [0, 1]",
            ));
        }
        pos(o.observer_pole_rad_s, "order_n.observer_pole_rad_s")?;
        pos(
            o.kalman_input_noise_volts,
            "order_n.kalman_input_noise_volts",
        )?;
        nonneg(o.eta_theta, "order_n.eta_theta")?;
        fin(
            o.friction_innovation_gain,
            "order_n.friction_innovation_gain",
        )?;
        self.check_unused_keys()?;
        if self.plant.kind == PlantKind::Link {
            let _ = self.controller_config(Preset::Bsdfc)?;
        } else {
            self.check_order_n()?;
        }
        Ok(())
    }

    /// The rule for keys the scenario's plant does not read (README,
    /// "Scenario keys"): set away from its default, such a key is refused,
    /// naming the key the plant does read. The paper's link has no
    /// `[order_n]`; an order-n plant's law takes its step gains, observer
    /// and FWNN rate from `[order_n]` (`gains.K1`, `gains.K2` and the
    /// other sections are shared).
    fn check_unused_keys(&self) -> Result<(), SimError> {
        let d = Scenario::default();
        let kind = self.plant.kind;
        if kind == PlantKind::Link {
            if self.order_n != d.order_n {
                let key = first_difference("order_n", &self.order_n, &d.order_n);
                return Err(invalid(
                    &key,
                    "is read by the order-n plants only (`plant.kind = \"motor-link\"` or \
                     `\"flexible-joint\"`), not by the paper's link (`plant.kind = \"link\"`)",
                ));
            }
            return Ok(());
        }
        let (g, dg) = (&self.gains, &d.gains);
        let unused = [
            ("gains.c1", g.c1, dg.c1, "order_n.c"),
            ("gains.c2", g.c2, dg.c2, "order_n.c"),
            ("gains.gamma1", g.gamma1, dg.gamma1, "order_n.gamma"),
            ("gains.rho1", g.rho1, dg.rho1, "order_n.rho"),
            ("gains.rho2", g.rho2, dg.rho2, "order_n.rho"),
            ("gains.kappa1", g.kappa1, dg.kappa1, "order_n.kappa"),
            ("gains.kappa2", g.kappa2, dg.kappa2, "order_n.kappa"),
            ("gains.k1", g.k1, dg.k1, "order_n.observer_pole_rad_s"),
            ("gains.k2", g.k2, dg.k2, "order_n.observer_pole_rad_s"),
            (
                "adaptation.eta_theta",
                self.adaptation.eta_theta,
                d.adaptation.eta_theta,
                "order_n.eta_theta",
            ),
        ];
        for (key, value, default, instead) in unused {
            // by bits: a NaN is not read either (and no other check sees it)
            if value.to_bits() != default.to_bits() {
                return Err(invalid(
                    key,
                    &format!(
                        "is not read by `plant.kind = \"{}\"` (order {}): its law takes `{instead}`",
                        kind.name(),
                        kind.order()
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// The dotted key of the first field where `a` and `b` (one section)
/// differ, `section` itself when it cannot tell.
fn first_difference<T: serde::Serialize>(section: &str, a: &T, b: &T) -> String {
    let (Ok(toml::Value::Table(a)), Ok(toml::Value::Table(b))) =
        (toml::Value::try_from(a), toml::Value::try_from(b))
    else {
        return section.to_string();
    };
    a.iter()
        .find(|(k, v)| b.get(*k) != Some(*v))
        .map(|(k, _)| k.clone())
        .or_else(|| b.keys().find(|k| !a.contains_key(*k)).cloned())
        .map_or_else(|| section.to_string(), |k| format!("{section}.{k}"))
}

/// A scenario value that fails validation.
fn invalid(field: &str, message: &str) -> SimError {
    SimError::Config {
        field: field.to_string(),
        message: message.to_string(),
    }
}

fn positive(x: f64, field: &str) -> Result<(), SimError> {
    if x.is_finite() && x > 0.0 {
        Ok(())
    } else {
        Err(invalid(field, "must be a finite number > 0"))
    }
}

fn non_negative(x: f64, field: &str) -> Result<(), SimError> {
    if x.is_finite() && x >= 0.0 {
        Ok(())
    } else {
        Err(invalid(field, "must be a finite number >= 0"))
    }
}
