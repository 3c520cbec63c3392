//! A run's metrics: what they are ([`Metrics`]) and how they are counted,
//! one control instant at a time ([`Tally`], shared by every plant's loop).

use serde::Serialize;

use crate::sample::Sample;
use crate::scenario::Scenario;

/// The peak error after one disturbance event.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DisturbancePeak {
    /// Event time (s).
    pub time_secs: f64,
    /// `"pulse-start"` or `"mass-change"`.
    pub kind: &'static str,
    /// `max |e|` over `[time, time + 1 s)` (rad).
    pub peak_error_rad: f64,
}

/// What the metrics window `[metrics_start_secs, end]` of a run holds, and so
/// whether its window metrics were scored.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum MetricsWindow {
    /// The run covered the whole window: the window metrics are scored.
    Full,
    /// The run diverged inside the window: the window metrics cover
    /// `[metrics_start_secs, diverged_at_secs]` only (and the run is never ranked).
    CutShort,
    /// The run diverged before the window started: no window metrics.
    DivergedBefore,
    /// The window holds no control instant (`metrics_start_secs` at or past
    /// the end of the run): no window metrics.
    Empty,
}

/// Summary metrics over `[metrics_start_secs, end]`.
///
/// The window metrics (`rms_error_rad`, `max_error_rad`,
/// `voltage_chatter_volts`, `rms_voltage_volts`, `deadzone_error_rms_volts`,
/// `saturation_fraction`, the friction fit) are `None` (`null` in JSON) when
/// [`Metrics::window`] is [`MetricsWindow::DivergedBefore`] or
/// [`MetricsWindow::Empty`]: such a run is not scored, never 0.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Metrics {
    /// Scenario name.
    pub scenario: String,
    /// Preset name.
    pub preset: String,
    /// Simulated time (s).
    pub duration_secs: f64,
    /// Control steps run.
    pub steps: u64,
    /// What the metrics window holds (`"full"`, `"cut-short"`,
    /// `"diverged-before"`, `"empty"`).
    pub window: MetricsWindow,
    /// Control instants in the metrics window.
    pub window_steps: u64,
    /// RMS of the true tracking error `q - y_d` (rad; equals `y - y_d` with
    /// an ideal encoder); null when the window has no sample.
    pub rms_error_rad: Option<f64>,
    /// Max of `|q - y_d|` (rad); null when the window has no sample.
    pub max_error_rad: Option<f64>,
    /// Peak error within 1 s after each disturbance event.
    pub disturbance_peaks: Vec<DisturbancePeak>,
    /// Std of the per-sample voltage change (V); null with fewer than 3 window samples.
    pub voltage_chatter_volts: Option<f64>,
    /// RMS voltage (V); null when the window has no sample.
    pub rms_voltage_volts: Option<f64>,
    /// Pearson correlation of true and estimated friction (null without friction compensation).
    pub friction_correlation: Option<f64>,
    /// RMS(F_hat - F) / RMS(F) (null without friction compensation).
    pub friction_nrmse: Option<f64>,
    /// RMS of `D(V) - V_d` (V); null when the window has no sample.
    pub deadzone_error_rms_volts: Option<f64>,
    /// Fraction of window samples at the voltage limit; null when the window has no sample.
    pub saturation_fraction: Option<f64>,
    /// Rejected (faulted) steps.
    pub fault_steps: u64,
    /// Steps at which the observer re-synchronised after rejected measurements.
    pub resync_steps: u64,
    /// Plant sub-steps that were split (stiff bristles; `plant.integrator =
    /// "rk4"`), or adaptive steps rejected (`"adaptive"`).
    pub substep_splits: u64,
    /// Plant integration steps taken: RK4 steps (every piece of a split
    /// sub-step counted) or accepted adaptive steps.
    pub plant_steps: u64,
    /// `|e|` exceeded `divergence_rad` (the run stopped there).
    pub diverged: bool,
    /// Lost tracking (MODEL.md section 10): over the metrics window the RMS
    /// error exceeds half the RMS of the reference about `q0`, or the
    /// voltage is saturated on more than 1 % of the samples (not counting
    /// the 0.5 s after each disturbance event: a pulse's start and end, a
    /// payload change), or the run diverged. Catches what `diverged` misses:
    /// a loop pinned at the voltage limit, a link that never moves. Null
    /// when the window has no sample.
    pub lost_tracking: Option<bool>,
    /// When it diverged (s).
    pub diverged_at_secs: Option<f64>,
    /// `||theta2||` at the end.
    pub final_theta2_norm: f64,
}

impl Metrics {
    /// `true` if the run's window metrics are complete: it covered the whole
    /// window without diverging (its numbers are shown; whether it may be
    /// ranked is [`Metrics::ranked`]).
    pub fn scored(&self) -> bool {
        self.window == MetricsWindow::Full && !self.diverged
    }

    /// `true` if the run may be ranked: [`Metrics::scored`] and it kept
    /// tracking (`lost_tracking == Some(false)`, MODEL.md section 10). A run
    /// that lost tracking is never ranked: the paper's disturbed runs at q0 =
    /// 0, whose payload step leaves every preset 3.1-9.3 mrad RMS off a 5 mrad
    /// sine, are shown and not ranked.
    pub fn ranked(&self) -> bool {
        self.scored() && self.lost_tracking == Some(false)
    }

    /// The RMS error of a [`Metrics::ranked`] run (`None` otherwise): what
    /// rankings compare.
    pub fn ranked_rms_error_rad(&self) -> Option<f64> {
        self.rms_error_rad.filter(|_| self.ranked())
    }
}

#[derive(Default)]
struct Moments {
    n: f64,
    sx: f64,
    sy: f64,
    sxx: f64,
    syy: f64,
    sxy: f64,
    sdd: f64,
}

/// The metrics of a run, accumulated one control instant at a time (every
/// plant's runner shares them).
pub(crate) struct Tally {
    metrics_start_secs: f64,
    divergence_rad: f64,
    diverged_at: Option<f64>,
    peaks: Vec<DisturbancePeak>,
    sum_e2: f64,
    max_e: f64,
    n_win: u64,
    sum_v2: f64,
    sum_dz2: f64,
    n_sat: u64,
    faults: u64,
    resyncs: u64,
    fm: Moments,
    chatter: Moments,
    last_v: Option<f64>,
    /// Operating point (the reference's RMS is taken about it).
    q0: f64,
    /// Sum of `(y_d - q0)^2` over the window.
    sum_ref2: f64,
    /// The disturbance events (s) whose following 0.5 s do not count as
    /// saturation for lost tracking.
    events: Vec<f64>,
    /// Saturated window samples outside those 0.5 s.
    n_sat_counted: u64,
}

/// What [`Tally::finish`] needs besides the tally.
pub(crate) struct Finish<'a> {
    pub scenario: &'a Scenario,
    /// The preset's (or baseline's) name.
    pub preset: &'static str,
    pub steps: u64,
    pub dt: f64,
    pub friction_compensation: bool,
    pub substep_splits: u64,
    pub plant_steps: u64,
}

impl Tally {
    /// An empty tally with one peak per disturbance event before `duration`.
    pub(crate) fn new(scenario: &Scenario, duration: f64) -> Self {
        let dist = &scenario.disturbances;
        let mut events: Vec<(f64, &'static str)> = Vec::new();
        for p in &dist.voltage_pulses {
            // the 1 s window after a pulse's start covers its end (pulses are shorter)
            events.push((p.start_secs, "pulse-start"));
        }
        for m in &dist.mass_changes {
            events.push((m.time_secs, "mass-change"));
        }
        events.retain(|(t, _)| *t < duration);
        events.sort_by(|a, b| a.0.total_cmp(&b.0));
        let peaks = events
            .iter()
            .map(|(t, k)| DisturbancePeak {
                time_secs: *t,
                kind: k,
                peak_error_rad: 0.0,
            })
            .collect();
        Self {
            metrics_start_secs: scenario.metrics_start_secs,
            divergence_rad: scenario.divergence_rad,
            diverged_at: None,
            peaks,
            sum_e2: 0.0,
            max_e: 0.0,
            n_win: 0,
            sum_v2: 0.0,
            sum_dz2: 0.0,
            n_sat: 0,
            faults: 0,
            resyncs: 0,
            fm: Moments::default(),
            chatter: Moments::default(),
            last_v: None,
            q0: scenario.q0_rad,
            sum_ref2: 0.0,
            events: dist
                .voltage_pulses
                .iter()
                .flat_map(|p| [p.start_secs, p.end_secs])
                .chain(dist.mass_changes.iter().map(|m| m.time_secs))
                .collect(),
            n_sat_counted: 0,
        }
    }

    /// One control instant: its sample, the true error `q - y_d` and the
    /// step's fault flags. Returns `true` if the run diverged there (`|e|`
    /// beyond `divergence_rad`, or NaN): the loop stops.
    pub(crate) fn observe(
        &mut self,
        sample: &Sample,
        e_true: f64,
        faults: &bsmc_core::Faults,
    ) -> bool {
        let t = sample.t;
        if faults.rejected() {
            self.faults += 1;
        }
        if faults.observer_resync {
            self.resyncs += 1;
        }
        for p in self.peaks.iter_mut() {
            if t >= p.time_secs && t < p.time_secs + 1.0 {
                p.peak_error_rad = p.peak_error_rad.max(e_true.abs());
            }
        }
        if t >= self.metrics_start_secs {
            self.n_win += 1;
            self.sum_e2 += e_true * e_true;
            self.max_e = self.max_e.max(e_true.abs());
            self.sum_v2 += sample.voltage * sample.voltage;
            let de = sample.d_v - sample.v_d;
            self.sum_dz2 += de * de;
            if faults.saturated {
                self.n_sat += 1;
                if !self.events.iter().any(|&e| t >= e && t < e + 0.5) {
                    self.n_sat_counted += 1;
                }
            }
            let r = sample.y_d - self.q0;
            self.sum_ref2 += r * r;
            let (x, yh) = (sample.friction, sample.friction_hat);
            let fm = &mut self.fm;
            fm.n += 1.0;
            fm.sx += x;
            fm.sy += yh;
            fm.sxx += x * x;
            fm.syy += yh * yh;
            fm.sxy += x * yh;
            fm.sdd += (yh - x) * (yh - x);
            if let Some(lv) = self.last_v {
                let d = sample.voltage - lv;
                self.chatter.n += 1.0;
                self.chatter.sx += d;
                self.chatter.sxx += d * d;
            }
            self.last_v = Some(sample.voltage);
        }
        // metrics and divergence use the true error: a faulty encoder must not hide it
        let diverged = e_true.is_nan() || e_true.abs() > self.divergence_rad;
        if diverged {
            self.diverged_at = Some(t);
        }
        diverged
    }

    /// The run's metrics; `final_theta_norm` is the FWNN weight norm at the end.
    pub(crate) fn finish(self, f: Finish<'_>, final_theta_norm: f64) -> Metrics {
        let n_win = self.n_win;
        let window = match (n_win > 0, self.diverged_at.is_some()) {
            (true, false) => MetricsWindow::Full,
            (true, true) => MetricsWindow::CutShort,
            (false, true) => MetricsWindow::DivergedBefore,
            (false, false) => MetricsWindow::Empty,
        };
        let nw = n_win as f64;
        let scored = n_win > 0;
        let rms = |s: f64| scored.then(|| (s / nw).sqrt());
        let fm = &self.fm;
        let (friction_correlation, friction_nrmse) = if f.friction_compensation && fm.n > 1.0 {
            let cov = fm.sxy - fm.sx * fm.sy / fm.n;
            let vx = fm.sxx - fm.sx * fm.sx / fm.n;
            let vy = fm.syy - fm.sy * fm.sy / fm.n;
            let corr = if vx > 0.0 && vy > 0.0 {
                Some(cov / (vx * vy).sqrt())
            } else {
                None
            };
            let nrmse = if fm.sxx > 0.0 {
                Some((fm.sdd / fm.sxx).sqrt())
            } else {
                None
            };
            (corr, nrmse)
        } else {
            (None, None)
        };
        // lost tracking: half the reference's RMS about q0 (when it moves at
        // all), 1 % saturated outside the events' 0.5 s, or diverged
        let lost_tracking = scored.then(|| {
            let rms_e = (self.sum_e2 / nw).sqrt();
            let rms_ref = (self.sum_ref2 / nw).sqrt();
            self.diverged_at.is_some()
                || (rms_ref > 0.0 && (rms_e.is_nan() || rms_e > 0.5 * rms_ref))
                || self.n_sat_counted as f64 > 0.01 * nw
        });
        let chatter = &self.chatter;
        let chatter_std = (chatter.n > 1.0).then(|| {
            let mean = chatter.sx / chatter.n;
            ((chatter.sxx / chatter.n - mean * mean).max(0.0)).sqrt()
        });
        Metrics {
            scenario: f.scenario.name.clone(),
            preset: f.preset.to_string(),
            duration_secs: f.steps as f64 * f.dt,
            steps: f.steps,
            window,
            window_steps: n_win,
            rms_error_rad: rms(self.sum_e2),
            max_error_rad: scored.then_some(self.max_e),
            disturbance_peaks: self.peaks,
            voltage_chatter_volts: chatter_std,
            rms_voltage_volts: rms(self.sum_v2),
            friction_correlation,
            friction_nrmse,
            deadzone_error_rms_volts: rms(self.sum_dz2),
            saturation_fraction: scored.then(|| self.n_sat as f64 / nw),
            fault_steps: self.faults,
            resync_steps: self.resyncs,
            substep_splits: f.substep_splits,
            plant_steps: f.plant_steps,
            diverged: self.diverged_at.is_some(),
            lost_tracking: lost_tracking.or(self.diverged_at.map(|_| true)),
            diverged_at_secs: self.diverged_at,
            final_theta2_norm: final_theta_norm,
        }
    }
}
