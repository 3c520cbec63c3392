//! Excitation signals for identification (`bsmc excite`): a reference
//! trajectory around an operating point made of prefiltered steps, slow
//! ramps and a chirp, sized so that tracking it needs at most half of the
//! voltage left over the gravity hold and the deadzone, by the nominal
//! model (docs/IDENTIFY.md).
//!
//! The link is unstable open loop at both operating points, so the
//! experiment is closed loop: the rig's controller tracks the reference with
//! its output clipped at the voltage limit. [`excitation_scenario`] builds
//! that experiment on the simulator from a base scenario.

use std::io::Write;

use serde::Serialize;

use crate::identify::{AccelModel, IdentifyError};
use crate::{Scenario, SimError};

/// What to excite.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ExciteSpec {
    /// Operating point `q0` (rad); the trajectory is relative to it.
    pub q0_rad: f64,
    /// The voltage limit of the drive (V): the controller's output is
    /// clipped there.
    pub v_limit_volts: f64,
    /// Amplitude of the steps and ramps (rad); the chirp's is half.
    pub amplitude_rad: f64,
    /// Sample period of the written trajectory (s).
    pub dt_secs: f64,
    /// Speed of the slow ramps (rad/s): the voltage sweeps slowly through
    /// the deadzone and the friction breakaway.
    pub slow_rate_rad_s: f64,
    /// Speed of the faster ramps (rad/s).
    pub fast_rate_rad_s: f64,
    /// How long each step level is held (s).
    pub step_hold_secs: f64,
    /// Duration of the chirp (s).
    pub chirp_secs: f64,
}

impl Default for ExciteSpec {
    fn default() -> Self {
        Self {
            q0_rad: 0.0,
            v_limit_volts: 12.0,
            amplitude_rad: 0.2,
            dt_secs: 0.002,
            slow_rate_rad_s: 0.04,
            fast_rate_rad_s: 0.12,
            step_hold_secs: 1.5,
            chirp_secs: 12.0,
        }
    }
}

/// One labelled part of the trajectory.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Segment {
    /// `rest`, `steps`, `slow-ramps`, `fast-ramps` or `chirp`.
    pub kind: &'static str,
    /// Start (s).
    pub start_secs: f64,
    /// End (s).
    pub end_secs: f64,
}

/// A designed excitation: the reference samples (relative to `q0`) and how
/// they were sized.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Excitation {
    /// The specification.
    pub spec: ExciteSpec,
    /// Sample times (s from 0).
    pub t: Vec<f64>,
    /// `y_d - q0` (rad).
    pub y_d: Vec<f64>,
    /// `y_d'` (rad/s).
    pub y_d_dot: Vec<f64>,
    /// `y_d''` (rad/s^2).
    pub y_d_ddot: Vec<f64>,
    /// The steps' and ramps' third-order prefilter time constant (s).
    pub time_constant_secs: f64,
    /// The chirp's start and end angular frequency (rad/s).
    pub chirp_rad_s: (f64, f64),
    /// The acceleration budget the sizing used (rad/s^2): half of what the
    /// nominal model leaves over gravity and deadzone at the limit.
    pub budget_rad_s2: f64,
    /// The parts, in order.
    pub segments: Vec<Segment>,
}

/// Highest chirp frequency (rad/s), whatever the budget allows: the paper's
/// loops track to a few Hz.
const MAX_CHIRP_RAD_S: f64 = 20.0;
/// The chirp's start frequency (rad/s).
const CHIRP_START_RAD_S: f64 = 1.5;

/// Designs the excitation for the `nominal` model (the best guess of the rig,
/// e.g. [`AccelModel::of_scenario`] with `nominal = true`). Errors when the
/// voltage limit cannot hold the link at `q0 +- amplitude` with margin.
pub fn design_excitation(
    spec: &ExciteSpec,
    nominal: &AccelModel,
) -> Result<Excitation, IdentifyError> {
    let bad = |option: &'static str, message: String| IdentifyError::BadOption { option, message };
    let pos = |x: f64| x.is_finite() && x > 0.0;
    // an operating point is an angle of the joint: within two turns either way
    if !(spec.q0_rad.is_finite() && spec.q0_rad.abs() <= 4.0 * std::f64::consts::PI) {
        return Err(bad(
            "q0",
            "must be an angle (rad) in [-4 pi, 4 pi], e.g. 1.5708 (the link vertical)".into(),
        ));
    }
    if !(pos(spec.v_limit_volts) && spec.v_limit_volts <= 1e4) {
        return Err(bad(
            "v_limit",
            "must be a positive voltage up to 10 kV (V)".into(),
        ));
    }
    if !pos(spec.amplitude_rad) || spec.amplitude_rad > 1.0 {
        return Err(bad("amplitude", "must be in (0, 1] rad".into()));
    }
    for (o, x) in [
        ("dt", spec.dt_secs),
        ("slow_rate", spec.slow_rate_rad_s),
        ("fast_rate", spec.fast_rate_rad_s),
        ("step_hold", spec.step_hold_secs),
        ("chirp_secs", spec.chirp_secs),
    ] {
        if !pos(x) {
            return Err(bad(o, format!("must be positive (got {x})")));
        }
    }
    let a = spec.amplitude_rad;
    let m = nominal;
    let b_u = m.b_u().min(m.b_r).min(m.b_l);
    if !pos(b_u) {
        return Err(bad(
            "scenario",
            "the nominal input gain must be positive".into(),
        ));
    }
    // the gravity hold at the worst angle of q0 +- a
    let (lo, hi) = (spec.q0_rad - a, spec.q0_rad + a);
    let cos_max = if (hi / std::f64::consts::PI).floor() * std::f64::consts::PI >= lo {
        1.0 // a multiple of pi (the link horizontal) lies in [lo, hi]
    } else {
        lo.cos().abs().max(hi.cos().abs())
    };
    let dz = m.d_r.abs().max(m.d_l.abs());
    let spare = b_u * (spec.v_limit_volts - dz) - m.a_g * cos_max - m.a_c;
    if spare <= 0.0 {
        return Err(bad(
            "v_limit",
            format!(
                "{} V cannot hold the link at q0 +- {a} rad by the nominal model (gravity needs {:.2} V, the deadzone {:.2} V): raise it or lower the amplitude",
                spec.v_limit_volts,
                m.a_g * cos_max / b_u,
                dz
            ),
        ));
    }
    let budget = 0.5 * spare;
    // a third-order filtered step of height a: max y'' = 0.2306 a / tau^2,
    // max y' = 0.2707 a / tau; need y'' + a_v y' <= budget (x = 1/tau)
    let (c2, c1) = (0.2306 * a, 0.2707 * a * m.a_v);
    let x = (-c1 + (c1 * c1 + 4.0 * c2 * budget).sqrt()) / (2.0 * c2);
    let tau = (1.0 / x).max(10.0 * spec.dt_secs).max(0.03);
    // the chirp of amplitude a/2: (a/2)(w^2 + a_v w) <= budget
    let ca = 0.5 * a;
    let w1 = ((-ca * m.a_v + (ca * ca * m.a_v * m.a_v + 4.0 * ca * budget).sqrt()) / (2.0 * ca))
        .clamp(CHIRP_START_RAD_S * 2.0, MAX_CHIRP_RAD_S);

    // the raw (unfiltered) trajectory: rest, steps, ramps
    let mut knots: Vec<(f64, f64, bool)> = Vec::new(); // (time, value, jump)
    let mut segments = Vec::new();
    let mut t = 0.0;
    let rest = 1.0;
    knots.push((0.0, 0.0, false));
    segments.push(Segment {
        kind: "rest",
        start_secs: 0.0,
        end_secs: rest,
    });
    t += rest;
    let s0 = t;
    for level in [a, 0.0, -a, 0.0, 0.5 * a, -0.5 * a, 0.0] {
        knots.push((t, level, true));
        t += spec.step_hold_secs;
    }
    segments.push(Segment {
        kind: "steps",
        start_secs: s0,
        end_secs: t,
    });
    for (kind, rate) in [
        ("slow-ramps", spec.slow_rate_rad_s),
        ("fast-ramps", spec.fast_rate_rad_s),
    ] {
        let s0 = t;
        for target in [a, -a, 0.0] {
            let from = knots.last().map_or(0.0, |k| k.1);
            knots.push((t, from, false));
            t += (target - from).abs() / rate;
            knots.push((t, target, false));
        }
        t += 1.0;
        segments.push(Segment {
            kind,
            start_secs: s0,
            end_secs: t,
        });
    }
    let chirp_start = t;
    let chirp_end = t + spec.chirp_secs;
    segments.push(Segment {
        kind: "chirp",
        start_secs: chirp_start,
        end_secs: chirp_end,
    });
    let end = chirp_end + 2.0;
    segments.push(Segment {
        kind: "rest",
        start_secs: chirp_end,
        end_secs: end,
    });

    let raw = |t: f64| -> f64 {
        // piecewise linear between knots, jumps where marked
        let mut v = 0.0;
        for w in knots.windows(2) {
            let (ta, va, _) = w[0];
            let (tb, vb, jump) = w[1];
            if t >= tb {
                v = vb;
                continue;
            }
            if t >= ta {
                v = if jump {
                    va
                } else if tb > ta {
                    va + (vb - va) * (t - ta) / (tb - ta)
                } else {
                    vb
                };
            }
            break;
        }
        if let Some(last) = knots.last() {
            if t >= last.0 {
                v = last.1;
            }
        }
        v
    };
    // the third-order prefilter 1/(tau s + 1)^3, RK4 at dt/10
    let n = (end / spec.dt_secs).round() as usize + 1;
    let max_rows = crate::scenario::signals::MAX_TRAJECTORY_ROWS;
    if n > max_rows {
        return Err(bad(
            "dt",
            format!(
                "the {end:.1} s excitation at a {:.3e} s period is {n} rows: a reference file \
                 (`reference.file`) holds at most {max_rows}; sample it at a period of at least \
                 {:.3e} s (`--set controller.dt_secs=..`)",
                spec.dt_secs,
                end / (max_rows - 1) as f64
            ),
        ));
    }
    let sub = 10;
    let h = spec.dt_secs / sub as f64;
    let f = |t: f64, x: [f64; 3]| -> [f64; 3] {
        let u = raw(t);
        let tau3 = tau * tau * tau;
        [
            x[1],
            x[2],
            (u - x[0] - 3.0 * tau * x[1] - 3.0 * tau * tau * x[2]) / tau3,
        ]
    };
    let mut x = [0.0; 3];
    let mut out = Excitation {
        spec: *spec,
        t: Vec::with_capacity(n),
        y_d: Vec::with_capacity(n),
        y_d_dot: Vec::with_capacity(n),
        y_d_ddot: Vec::with_capacity(n),
        time_constant_secs: tau,
        chirp_rad_s: (CHIRP_START_RAD_S, w1),
        budget_rad_s2: budget,
        segments,
    };
    for k in 0..n {
        let tk = k as f64 * spec.dt_secs;
        let (c, cd, cdd) = chirp(tk - chirp_start, spec.chirp_secs, ca, CHIRP_START_RAD_S, w1);
        out.t.push(tk);
        out.y_d.push(x[0] + c);
        out.y_d_dot.push(x[1] + cd);
        out.y_d_ddot.push(x[2] + cdd);
        for s in 0..sub {
            let ts = tk + s as f64 * h;
            let k1 = f(ts, x);
            let k2 = f(ts + 0.5 * h, add(x, k1, 0.5 * h));
            let k3 = f(ts + 0.5 * h, add(x, k2, 0.5 * h));
            let k4 = f(ts + h, add(x, k3, h));
            for i in 0..3 {
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
    }
    Ok(out)
}

fn add(x: [f64; 3], k: [f64; 3], h: f64) -> [f64; 3] {
    [x[0] + h * k[0], x[1] + h * k[1], x[2] + h * k[2]]
}

/// The chirp at time `s` into it: amplitude `a` with 1.5 s `sin^2` fades at
/// both ends, frequency rising linearly from `w0` to `w1` over `dur`; value
/// and two derivatives, zero outside `[0, dur]`.
fn chirp(s: f64, dur: f64, a: f64, w0: f64, w1: f64) -> (f64, f64, f64) {
    if s <= 0.0 || s >= dur {
        return (0.0, 0.0, 0.0);
    }
    let fade = 1.5_f64.min(0.5 * dur);
    let pi = std::f64::consts::PI;
    // envelope e(s) and derivatives
    let (e, de, dde) = if s < fade {
        let x = s / fade;
        let k = pi / fade;
        (
            (0.5 * pi * x).sin().powi(2),
            0.5 * k * (pi * x).sin(),
            0.5 * k * k * (pi * x).cos(),
        )
    } else if s > dur - fade {
        let x = (dur - s) / fade;
        let k = pi / fade;
        (
            (0.5 * pi * x).sin().powi(2),
            -0.5 * k * (pi * x).sin(),
            0.5 * k * k * (pi * x).cos(),
        )
    } else {
        (1.0, 0.0, 0.0)
    };
    let rate = (w1 - w0) / dur;
    let phase = w0 * s + 0.5 * rate * s * s;
    let w = w0 + rate * s;
    let (sn, cs) = phase.sin_cos();
    let y = a * e * sn;
    let dy = a * (de * sn + e * w * cs);
    let ddy = a * (dde * sn + 2.0 * de * w * cs + e * (rate * cs - w * w * sn));
    (y, dy, ddy)
}

impl Excitation {
    /// Duration (s).
    pub fn duration_secs(&self) -> f64 {
        self.t.last().copied().unwrap_or(0.0)
    }

    /// Writes the trajectory as the CSV `reference.kind = "csv"` reads:
    /// `t,y_d,y_d_dot,y_d_ddot`, after a comment header.
    pub fn write_csv(&self, mut w: impl Write) -> std::io::Result<()> {
        let s = &self.spec;
        writeln!(
            w,
            "# bsmc excite: q0 = {} rad, v_limit = {} V, amplitude = {} rad",
            s.q0_rad, s.v_limit_volts, s.amplitude_rad
        )?;
        writeln!(
            w,
            "# prefilter tau = {:.4} s, chirp {:.2} -> {:.2} rad/s, acceleration budget {:.3} rad/s^2",
            self.time_constant_secs, self.chirp_rad_s.0, self.chirp_rad_s.1, self.budget_rad_s2
        )?;
        for seg in &self.segments {
            writeln!(
                w,
                "# {:>10}: {:.3} .. {:.3} s",
                seg.kind, seg.start_secs, seg.end_secs
            )?;
        }
        writeln!(w, "t,y_d,y_d_dot,y_d_ddot")?;
        for i in 0..self.t.len() {
            writeln!(
                w,
                "{},{},{},{}",
                self.t[i], self.y_d[i], self.y_d_dot[i], self.y_d_ddot[i]
            )?;
        }
        Ok(())
    }
}

/// The preset the excitation runs use by default: `bc`, backstepping without
/// deadzone or friction compensation, so the voltage sweeps continuously
/// through the deadzone (an inverse would jump across it and leave no
/// samples near the breakpoints) and carries no sliding-mode switching.
pub const EXCITE_PRESET: bsmc_core::Preset = bsmc_core::Preset::Bc;

/// Whether `bsmc excite` can simulate its excitation on `base`: the paper's
/// rigid link only (an order-`n` loop tracks sines only, and identification
/// fits the rigid link's model). An error names `plant.kind`.
pub fn check_excitable(base: &Scenario) -> Result<(), SimError> {
    if base.order() != 2 {
        return Err(SimError::Config {
            field: "plant.kind".into(),
            message: format!(
                "`{}`: the excitation is designed and simulated on the paper's rigid link only \
                 (`plant.kind = \"link\"`): an order-{} loop tracks sines only, and the identified \
                 model is the rigid link's (docs/IDENTIFY.md section 9); use a `kind = \"link\"` \
                 scenario with the joint's constants (its reference drives any loop on a rig)",
                base.plant.kind.name(),
                base.order()
            ),
        });
    }
    Ok(())
}

/// The closed-loop experiment on the simulator: `base` with the reference
/// read from `csv_path` (the excitation's CSV), the operating point, the
/// controller's `v_max_volts` set to the limit, the duration of the
/// excitation, no disturbances or faults, and, when given, the encoder
/// resolution (`sensor.resolution_rad`; the rest of the base's `[sensor]`,
/// noise and latency, is kept).
pub fn excitation_scenario(
    base: &Scenario,
    excitation: &Excitation,
    csv_path: &str,
    encoder_resolution_rad: Option<f64>,
) -> Result<Scenario, SimError> {
    check_excitable(base)?;
    let mut s = base.clone();
    s.disturbances = Default::default();
    s.faults.clear();
    // `{:?}`: the shortest text that reads back the same (`1e-5`, not 309 digits)
    let q0 = format!("{:?}", excitation.spec.q0_rad);
    let vmax = format!("{:?}", excitation.spec.v_limit_volts);
    let dur = format!("{:?}", excitation.duration_secs());
    let file = toml_string(csv_path);
    let mut pairs: Vec<(&str, &str)> = vec![
        ("reference.kind", "\"csv\""),
        ("reference.file", &file),
        ("reference.start_secs", "0"),
        // the excitation starts from rest by itself (a base's fade-in is
        // for its sine: the order-n scenarios ship one)
        ("reference.fade_in_secs", "0"),
        ("q0_rad", &q0),
        ("controller.v_max_volts", &vmax),
        ("duration_secs", &dur),
    ];
    let enc;
    if let Some(r) = encoder_resolution_rad {
        enc = format!("{r:?}");
        // the sensor's own key: the base scenario's earlier key then yields to it
        pairs.push(("sensor.resolution_rad", &enc));
        pairs.push(("plant.encoder_resolution_rad", "0"));
    }
    s.set_all(&pairs)?;
    s.name = format!("{}-excite", base.name);
    s.description = format!(
        "bsmc excite on {}: q0 = {} rad, v_limit = {} V",
        base.name, excitation.spec.q0_rad, excitation.spec.v_limit_volts
    );
    Ok(s)
}

/// A TOML basic string literal of `s`.
fn toml_string(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}
