//! The tuned gains: their ranges, coordinates, and the defaults per preset.

use crate::{Scenario, SimError};
use serde::{Deserialize, Serialize};

/// One tunable gain: the scenario key it sets and the interval searched.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TuneParam {
    /// Dotted scenario key (`gains.c1`, `order_n.c`). An array key (the
    /// order-`n` per-step gains) is set to one value at every step.
    pub key: String,
    /// Lower bound (> 0 with `log`).
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
    /// Searched on a logarithmic scale (gains spanning decades).
    pub log: bool,
}

impl TuneParam {
    /// A parameter searched on a log scale over `[lo, hi]`.
    pub fn log(key: &str, lo: f64, hi: f64) -> Self {
        Self {
            key: key.to_string(),
            lo,
            hi,
            log: true,
        }
    }

    /// Parses `KEY=LO:HI` (log scale when both bounds are positive).
    pub fn parse(text: &str) -> Result<Self, String> {
        let (key, range) = text
            .split_once('=')
            .ok_or_else(|| format!("{text:?}: expected KEY=LO:HI, e.g. gains.c1=5:100"))?;
        let (lo, hi) = range
            .split_once(':')
            .ok_or_else(|| format!("{text:?}: expected KEY=LO:HI, e.g. gains.c1=5:100"))?;
        let num = |s: &str| -> Result<f64, String> {
            s.trim()
                .parse::<f64>()
                .map_err(|_| format!("{text:?}: {s:?} is not a number"))
        };
        let p = Self {
            key: key.trim().to_string(),
            lo: num(lo)?,
            hi: num(hi)?,
            log: true,
        };
        let log = p.lo > 0.0;
        let p = Self { log, ..p };
        p.check()?;
        Ok(p)
    }

    pub(super) fn check(&self) -> Result<(), String> {
        if self.key.is_empty() {
            return Err("a tuned parameter needs a key".into());
        }
        if !(self.lo.is_finite() && self.hi.is_finite() && self.lo < self.hi) {
            return Err(format!(
                "{}: the bounds must be finite with lo < hi (got {}:{})",
                self.key, self.lo, self.hi
            ));
        }
        if self.log && self.lo <= 0.0 {
            return Err(format!(
                "{}: a log-scale range needs lo > 0 (got {})",
                self.key, self.lo
            ));
        }
        Ok(())
    }

    /// The value at normalized coordinate `u` (reflected into `[0, 1]`).
    pub(super) fn value(&self, u: f64) -> f64 {
        let u = reflect(u);
        let v = if self.log {
            self.lo * (self.hi / self.lo).powf(u)
        } else {
            self.lo + (self.hi - self.lo) * u
        };
        // printed (TOML) and read back exactly: 6 significant digits
        round_sig(v.clamp(self.lo, self.hi), 6)
    }

    /// The normalized coordinate of `v` (clamped into the range).
    pub(super) fn coordinate(&self, v: f64) -> f64 {
        let v = v.clamp(self.lo, self.hi);
        if self.log {
            (v / self.lo).ln() / (self.hi / self.lo).ln()
        } else {
            (v - self.lo) / (self.hi - self.lo)
        }
    }
}

/// `u` folded into `[0, 1]` by reflection at the bounds (a triangle wave):
/// CMA-ES searches all of R^d, the gains live in a box, and reflection keeps
/// the map continuous without a penalty term.
pub(super) fn reflect(u: f64) -> f64 {
    if !u.is_finite() {
        return 0.5;
    }
    let t = u.rem_euclid(2.0);
    if t > 1.0 {
        2.0 - t
    } else {
        t
    }
}

fn round_sig(v: f64, digits: i32) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    let e = digits - 1 - v.abs().log10().floor() as i32;
    let s = 10f64.powi(e);
    let r = (v * s).round() / s;
    // the shortest decimal of the rounded value, parsed back
    format!("{r:.prec$}", prec = e.max(0) as usize)
        .parse()
        .unwrap_or(r)
}

/// The gains [`super::Tuner`] searches for `preset` on `scenario` unless told
/// otherwise (`--param KEY=LO:HI`), each on a log scale:
///
/// | key | range | tuned for |
/// |---|---|---|
/// | `gains.c1` | 2.5 .. 250 | n = 2, every preset |
/// | `gains.c2` | 0.5 .. 50 | n = 2, without sliding mode (BC, BDFC) |
/// | `gains.gamma1` | 0.05 .. 5 | n = 2, with sliding mode |
/// | `gains.K1` | 0.5 .. 50 | with sliding mode (every order) |
/// | `gains.K2` | 0.025 .. 2.5 | with sliding mode (every order) |
/// | `gains.k1`, `gains.k2` | 10 .. 1000, 100 .. 1e5 | n = 2: the observer |
/// | `adaptation.eta_theta` | 100 .. 1e4 | n = 2: the FWNN rate |
/// | `adaptation.eta_alpha` | 300 .. 3e4 | n = 2, friction presets |
/// | `order_n.c` | 2 .. 100 | n >= 3: every `c_i` (one value) |
/// | `order_n.gamma` | 0.05 .. 5 | n >= 3, with sliding mode |
/// | `order_n.observer_pole_rad_s` | 50 .. 1500 | n >= 3 (pole placement) |
/// | `order_n.damping_beyond_step2` | 0.01 .. 1 | n >= 3 |
/// | `controller.boundary_layer` | 5e-4 .. 0.05 | n >= 3 (a number there) |
///
/// The baselines, every plant (ranges a decade either side of the
/// scenario's value, so they follow the joint's scale):
///
/// | key | range | tuned for |
/// |---|---|---|
/// | `baseline.pid_kp`, `pid_ki`, `pid_kd`, `pid_filter_secs` | value / 10 .. value x 10 | `pid` (the unset ones written out from `pid_omega_rad_s` first) |
/// | `baseline.omega_c_rad_s`, `baseline.omega_o_rad_s` | value / 10 .. value x 10 | `ladrc` |
/// | `baseline.b0_scale` | 0.3 .. 3 | `ladrc` |
///
/// Ranges are a decade or two around the shipped values: wide enough for
/// another joint, narrow enough for a few hundred evaluations. A key whose
/// scenario value is a rule word (`boundary_layer = "rule"` at n = 2) is
/// left out: [`super::Tuner::new`] needs a number to start from.
pub fn default_parameters(scenario: &Scenario, law: crate::LoopLaw) -> Vec<TuneParam> {
    let preset = match law {
        crate::LoopLaw::Preset(p) => p,
        crate::LoopLaw::Baseline(b) => return baseline_parameters(scenario, b),
    };
    let sw = preset.switches();
    let mut p = Vec::new();
    if scenario.order() <= 2 {
        p.push(TuneParam::log("gains.c1", 2.5, 250.0));
        if sw.sliding_mode {
            p.push(TuneParam::log("gains.gamma1", 0.05, 5.0));
        } else {
            p.push(TuneParam::log("gains.c2", 0.5, 50.0));
        }
    } else {
        p.push(TuneParam::log("order_n.c", 2.0, 100.0));
        if sw.sliding_mode {
            p.push(TuneParam::log("order_n.gamma", 0.05, 5.0));
        }
    }
    if sw.sliding_mode {
        p.push(TuneParam::log("gains.K1", 0.5, 50.0));
        p.push(TuneParam::log("gains.K2", 0.025, 2.5));
    }
    if scenario.order() <= 2 {
        p.push(TuneParam::log("gains.k1", 10.0, 1000.0));
        p.push(TuneParam::log("gains.k2", 100.0, 1e5));
        p.push(TuneParam::log("adaptation.eta_theta", 100.0, 1e4));
        if sw.friction_compensation {
            p.push(TuneParam::log("adaptation.eta_alpha", 300.0, 3e4));
        }
    } else {
        if scenario.order_n.observer == crate::ObserverGainsSpec::Poles {
            p.push(TuneParam::log("order_n.observer_pole_rad_s", 50.0, 1500.0));
        }
        p.push(TuneParam::log("order_n.damping_beyond_step2", 0.01, 1.0));
        if super::current_value(scenario, "controller.boundary_layer").is_some() {
            p.push(TuneParam::log("controller.boundary_layer", 5e-4, 0.05));
        }
    }
    p
}

fn baseline_parameters(scenario: &Scenario, b: crate::Baseline) -> Vec<TuneParam> {
    let around = |key: &str, fallback: f64| {
        let v = super::current_value(scenario, key)
            .filter(|v| *v > 0.0)
            .unwrap_or(fallback);
        TuneParam::log(key, v / 10.0, v * 10.0)
    };
    match b {
        crate::Baseline::Pid => {
            // the gains the bandwidth rule gives where unset
            let c = scenario.pid_config().ok();
            let pick = |v: Option<f64>, f: fn(&bsmc_core::PidConfig<f64>) -> f64| {
                v.or(c.as_ref().map(f)).filter(|v| *v > 0.0).unwrap_or(1.0)
            };
            let bl = &scenario.baseline;
            vec![
                around("baseline.pid_kp", pick(bl.pid_kp, |c| c.kp)),
                around("baseline.pid_ki", pick(bl.pid_ki, |c| c.ki)),
                around("baseline.pid_kd", pick(bl.pid_kd, |c| c.kd)),
                around(
                    "baseline.pid_filter_secs",
                    pick(bl.pid_filter_secs, |c| c.derivative_filter_secs),
                ),
            ]
        }
        crate::Baseline::Ladrc => vec![
            around("baseline.omega_c_rad_s", 10.0),
            around("baseline.omega_o_rad_s", 50.0),
            TuneParam::log("baseline.b0_scale", 0.3, 3.0),
        ],
    }
}

/// Checks that `key` is one the scenario has (for a clear error before a
/// search starts).
pub(super) fn check_key(scenario: &Scenario, key: &str) -> Result<(), SimError> {
    match super::current_value(scenario, key) {
        Some(_) => Ok(()),
        None => Err(SimError::Config {
            field: key.to_string(),
            message: "not a numeric key of this scenario (a rule word, or no such key): \
                      give it a value with --set to tune it"
                .into(),
        }),
    }
}
