//! What `identify` returns: the estimates with their standard errors, the
//! per-window and per-run residuals, and its report (text and JSON).

use super::*;

/// One modulating window of the fit: its left-hand side (the measured
/// `int w'' q dt`) and the fitted right-hand side.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct WindowFit {
    /// Index of the run in the input list.
    pub run: usize,
    /// Window centre (s, the run's clock).
    pub t: f64,
    /// `int w'' q dt`, i.e. `int w q'' dt` measured (rad/s).
    pub measured: f64,
    /// The model's `int w q'' dt` at the estimates (rad/s).
    pub fitted: f64,
}

/// Per-run summary of the fit.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunSummary {
    /// The run's name.
    pub name: String,
    /// Samples.
    pub samples: usize,
    /// Windows that fit inside the run.
    pub windows: usize,
    /// Windows used (the link sliding).
    pub used: usize,
    /// Residual RMS over its used windows (rad/s).
    pub residual_rms: f64,
    /// RMS of its measured window values (rad/s).
    pub measured_rms: f64,
}

/// An estimate with its standard error.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Estimate {
    /// The name.
    pub name: &'static str,
    /// The estimate.
    pub value: f64,
    /// Its standard error.
    pub std_error: f64,
    /// The unit.
    pub unit: &'static str,
}

/// The result of [`identify`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Fit {
    /// The estimates.
    pub model: AccelModel,
    /// Standard errors in [`PARAM_NAMES`] order.
    pub std_errors: [f64; N_PARAMS],
    /// Covariance (row-major, [`PARAM_NAMES`] order).
    pub covariance: Vec<Vec<f64>>,
    /// `b_u`, `m_r`, `m_l` with standard errors (delta method).
    pub derived: Vec<Estimate>,
    /// Windows used in all.
    pub windows_used: usize,
    /// Condition number of the scaled Jacobian at the optimum.
    pub condition_number: f64,
    /// Residual RMS over the used windows (rad/s).
    pub residual_rms: f64,
    /// The white noise on the angle that would explain the residuals (rad
    /// RMS): what the standard errors assume. An ideal encoder of
    /// resolution `r` gives `r / sqrt(12)`; much more means model error,
    /// which the standard errors do not cover.
    pub angle_noise_rad: f64,
    /// The standard errors as if the residuals were that white noise (the
    /// Gauss-Newton covariance): what [`Fit::std_errors`] are when the model
    /// fits.
    pub white_noise_std_errors: [f64; N_PARAMS],
    /// Does the model fit the data? A block jackknife ([`ModelCheck`]);
    /// when it does not, [`Fit::std_errors`] and [`Fit::covariance`] are
    /// widened to its spread. `None`: too few windows to leave a stretch out.
    pub model_check: Option<ModelCheck>,
    /// Per run.
    pub runs: Vec<RunSummary>,
    /// Every used window (for the measured-vs-fitted figure).
    pub window_fits: Vec<WindowFit>,
    /// The options used.
    pub options: IdentifyOptions,
}

impl Fit {
    /// The seven estimates with their standard errors.
    pub fn estimates(&self) -> Vec<Estimate> {
        let p = self.model.to_array();
        (0..N_PARAMS)
            .map(|i| Estimate {
                name: PARAM_NAMES[i],
                value: p[i],
                std_error: self.std_errors[i],
                unit: PARAM_UNITS[i],
            })
            .collect()
    }

    /// A derived quantity by name (`b_u`, `m_r`, `m_l`).
    pub fn derived(&self, name: &str) -> Option<Estimate> {
        self.derived.iter().copied().find(|e| e.name == name)
    }

    /// A scenario carrying the identified plant, with the inertia `J`
    /// (kg m^2) taken as known: `J` and the gravity torque's peak `tau_g =
    /// J a_g` as they are (keys `J`, `tau_g`; the base's `m`, `L`, `g`
    /// stay); `k_t = b_u J R_m / n` (keeping `n`, `R_m`); `F_c = J a_c`,
    /// `sigma2 = J a_v`, `F_s = F_c` times the base's `F_s / F_c`; `m_r =
    /// b_r / b_u`, `m_l = b_l / b_u`, `d_r`, `d_l`.
    ///
    /// With a `base`, its `[plant]` stays (the truth of a simulation) and the
    /// values go into `[nominal]` (the controller's model); without one
    /// they go into the `[plant]` of a default scenario. Without gravity in
    /// the fit (`a_g = 0`) `tau_g` is not written: the base's gravity stays
    /// with a base, and without one the plant has none.
    pub fn to_scenario(
        &self,
        base: Option<&Scenario>,
        inertia_kg_m2: f64,
    ) -> Result<Scenario, IdentifyError> {
        if !(inertia_kg_m2.is_finite() && inertia_kg_m2 > 0.0) {
            return Err(IdentifyError::BadOption {
                option: "inertia",
                message: format!("{inertia_kg_m2} is not a positive inertia (kg m^2)"),
            });
        }
        let mut s = base.cloned().unwrap_or_default();
        let p = s.plant;
        let j = inertia_kg_m2;
        let m = &self.model;
        let b_u = m.b_u();
        let k_t = b_u * j * p.R_m / p.n;
        let f_c = j * m.a_c;
        let ratio = if p.F_c > 0.0 { p.F_s / p.F_c } else { 1.0 };
        let tau_g = (m.a_g > 0.0).then_some(j * m.a_g);
        if let Some(base_name) = base.map(|b| b.name.clone()) {
            let n = &mut s.nominal;
            n.J = Some(j);
            n.tau_g = tau_g.or(n.tau_g);
            n.k_t = Some(k_t);
            n.F_c = Some(f_c);
            n.F_s = Some(f_c * ratio);
            n.sigma2 = Some(j * m.a_v);
            n.m_r = Some(m.b_r / b_u);
            n.m_l = Some(m.b_l / b_u);
            n.d_r = Some(m.d_r);
            n.d_l = Some(m.d_l);
            s.description = format!(
                "{base_name} with the controller's model ([nominal]) identified by bsmc identify"
            );
            // its own name: runs and reports of it are not the base's
            s.name = format!("{base_name}-identified");
        } else {
            let pl = &mut s.plant;
            pl.J = Some(j);
            match tau_g {
                Some(t) => pl.tau_g = Some(t),
                None => pl.gravity = false,
            }
            pl.k_t = k_t;
            pl.F_c = f_c;
            pl.F_s = f_c * ratio;
            pl.sigma2 = j * m.a_v;
            pl.m_r = m.b_r / b_u;
            pl.m_l = m.b_l / b_u;
            pl.d_r = m.d_r;
            pl.d_l = m.d_l;
            s.name = "identified".into();
            s.description = "the plant identified by bsmc identify".into();
        }
        s.validate()?;
        Ok(s)
    }

    /// [`Fit::to_scenario`] as TOML text, with a comment header giving the
    /// estimates and their standard errors.
    pub fn to_scenario_toml(
        &self,
        base: Option<&Scenario>,
        inertia_kg_m2: f64,
    ) -> Result<String, IdentifyError> {
        let s = self.to_scenario(base, inertia_kg_m2)?;
        let mut out = String::from("# Written by `bsmc identify` (docs/IDENTIFY.md).\n");
        out.push_str(&format!(
            "# inertia J = {} kg m^2 (taken as known)\n",
            significant(inertia_kg_m2, 6)
        ));
        for e in self.estimates().iter().chain(self.derived.iter()) {
            out.push_str(&format!(
                "# {:<4} = {:>12.6} +- {:.6} {}\n",
                e.name, e.value, e.std_error, e.unit
            ));
        }
        if let Some(note) = base.and_then(order_n_note) {
            out.push_str(&format!("# NOTE: {note}\n"));
        }
        if let Some(c) = self.model_check.as_ref().filter(|c| !c.fits) {
            out.push_str(&format!(
                "# WARNING: the model does not fit the data (left-out stretches predicted to {:.2}x \
                 the residual, refits spread {:.2}x the white-noise std errors): the std errors above \
                 are widened to the refits' spread; check the loop on the rig\n",
                c.prediction_ratio, c.dispersion
            ));
        }
        out.push_str(&s.to_toml()?);
        Ok(out)
    }
}

/// What an identification over an order-`n` base leaves as it was (`None`
/// for the paper's link): the model fitted is the rigid link's.
pub fn order_n_note(base: &Scenario) -> Option<String> {
    let kept = match base.plant.kind {
        crate::PlantKind::Link => return None,
        crate::PlantKind::MotorLink => "`L_m`",
        crate::PlantKind::FlexibleJoint => "`k_s` and `J_m`",
    };
    Some(format!(
        "the model identified is the rigid link's (order 2, docs/IDENTIFY.md section 9); the base's \
         `plant.kind = \"{}\"` keeps its own {kept}, not identified",
        base.plant.kind.name()
    ))
}

/// `x` rounded to `digits` significant digits (for people: an inertia of
/// 0.20116666666666666 prints as 0.201167).
fn significant(x: f64, digits: i32) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let f = 10f64.powi(digits - 1 - x.abs().log10().floor() as i32);
    if f.is_finite() && f > 0.0 {
        (x * f).round() / f
    } else {
        x
    }
}

/// One estimate with its physical equivalent given the inertia `J`.
#[derive(Clone, Debug, Serialize)]
pub struct ReportRow {
    /// The parameter (`b_u`, `a_c`, ...).
    pub name: &'static str,
    /// The estimate (acceleration units).
    pub value: f64,
    /// Its standard error.
    pub std_error: f64,
    /// The unit.
    pub unit: &'static str,
    /// The physical quantity it gives with `J` (`K_u`, `F_c`, ...), if any.
    pub physical: Option<&'static str>,
    /// Its value.
    pub physical_value: Option<f64>,
    /// Its standard error.
    pub physical_std_error: Option<f64>,
    /// Its unit.
    pub physical_unit: Option<&'static str>,
}

impl Fit {
    /// The rows of the report: every estimate, then the derived `b_u`, `m_r`,
    /// `m_l`, with `J` times each acceleration-unit term (`K_u = J b_u` in Nm/V,
    /// `F_c = J a_c` in Nm, `sigma2 = J a_v` in Nm s/rad, `tau_g = J a_g` in Nm).
    pub fn report_rows(&self, inertia_kg_m2: f64) -> Vec<ReportRow> {
        let fit = self;
        let j = inertia_kg_m2;
        let phys = |name: &str| -> Option<(&'static str, f64, &'static str)> {
            match name {
                "b_r" => Some(("m_r K_u", j, "Nm/V")),
                "b_l" => Some(("m_l K_u", j, "Nm/V")),
                "b_u" => Some(("K_u", j, "Nm/V")),
                "a_g" => Some(("tau_g", j, "Nm")),
                "a_c" => Some(("F_c", j, "Nm")),
                "a_v" => Some(("sigma2", j, "Nm s/rad")),
                _ => None,
            }
        };
        fit.estimates()
            .into_iter()
            .chain(fit.derived.iter().copied())
            .map(|e| {
                let p = phys(e.name);
                ReportRow {
                    name: e.name,
                    value: e.value,
                    std_error: e.std_error,
                    unit: e.unit,
                    physical: p.map(|p| p.0),
                    physical_value: p.map(|p| p.1 * e.value),
                    physical_std_error: p.map(|p| p.1 * e.std_error),
                    physical_unit: p.map(|p| p.2),
                }
            })
            .collect()
    }

    /// The fit report as text.
    pub fn render_report(&self, inertia_kg_m2: f64) -> String {
        let fit = self;
        let mut s = String::new();
        let _ = writeln!(
        s,
        "model  q'' = b_r max(V - d_r, 0) + b_l min(V - d_l, 0) - a_g cos q - a_c sgn q' - a_v q'"
    );
        let _ = writeln!(
        s,
        "method modulating functions (h = {} s, every {} s), separable least squares + Gauss-Newton",
        fit.options.half_width_secs, fit.options.stride_secs
    );
        for r in &fit.runs {
            let _ = writeln!(
            s,
            "run    {}: {} samples, {} of {} windows used (the link sliding), residual {:.3e} of {:.3e} rad/s RMS",
            r.name, r.samples, r.used, r.windows, r.residual_rms, r.measured_rms
        );
        }
        let _ = writeln!(
            s,
            "fit    {} windows, condition number {:.1}, inertia J = {} kg m^2 (taken as known)",
            fit.windows_used,
            fit.condition_number,
            significant(inertia_kg_m2, 6)
        );
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "{:<5} {:>12} {:>11} {:<10}   {:<8} {:>11} {:>10} unit",
            "param", "estimate", "std err", "unit", "physical", "value", "std err"
        );
        for r in fit.report_rows(inertia_kg_m2) {
            let _ = write!(
                s,
                "{:<5} {:>12.6} {:>11.3e} {:<10}",
                r.name, r.value, r.std_error, r.unit
            );
            if let (Some(p), Some(v), Some(e), Some(u)) = (
                r.physical,
                r.physical_value,
                r.physical_std_error,
                r.physical_unit,
            ) {
                let _ = write!(s, "   {p:<8} {v:>11.6} {e:>10.3e} {u}");
            }
            let _ = writeln!(s);
        }
        let _ = writeln!(s);
        match &fit.model_check {
            Some(c) if c.fits => {
                let _ = writeln!(
                    s,
                    "model  fits: each of {} stretches of the runs predicted by the fit of the rest to {:.2}x \
                     the fit's residual (limit {}), the refits' spread {:.2}x the std errors (limit {})",
                    c.folds, c.prediction_ratio, MAX_PREDICTION_RATIO, c.dispersion, MAX_DISPERSION
                );
                let _ = writeln!(
                    s,
                    "std errors: Gauss-Newton covariance at the optimum, the residuals taken as white noise on the \
                     angle of {:.2e} rad RMS (what explains them; an encoder of resolution r gives r/sqrt(12))",
                    fit.angle_noise_rad
                );
            }
            Some(c) => {
                let _ = writeln!(
                    s,
                    "WARNING the model does not fit these data: each of {} stretches of the runs predicted by \
                     the fit of the rest to {:.2}x the fit's residual (limit {}), the refits' spread {:.2}x \
                     the white-noise std errors (limit {}); a friction law, a compliance or a delay the \
                     model lacks",
                    c.folds, c.prediction_ratio, MAX_PREDICTION_RATIO, c.dispersion, MAX_DISPERSION
                );
                let _ = writeln!(
                    s,
                    "std errors: widened to the refits' spread (block jackknife), each by the factor \
                     of `widened_by` (the white-noise ones, {:.2e} rad RMS of angle noise, are far too small \
                     here); treat the estimates as a starting point and check the loop on the rig",
                    fit.angle_noise_rad
                );
            }
            None => {
                let _ = writeln!(
                    s,
                    "std errors: Gauss-Newton covariance, the residuals taken as white noise on the angle of \
                     {:.2e} rad RMS; the model's fit could not be checked (too few windows to leave a \
                     stretch out, or a refit without them singular): they do not cover model error",
                    fit.angle_noise_rad
                );
            }
        }
        s
    }

    /// The fit as one JSON value: estimates, standard errors, the covariance
    /// (in [`PARAM_NAMES`] order), derived values, per-run summaries.
    pub fn to_json(&self, inertia_kg_m2: f64) -> serde_json::Value {
        let fit = self;
        serde_json::json!({
            "parameters": PARAM_NAMES,
            "estimates": fit.report_rows(inertia_kg_m2),
            "model": fit.model,
            "std_errors": fit.std_errors,
            "covariance": fit.covariance,
            "inertia_kg_m2": inertia_kg_m2,
            "windows_used": fit.windows_used,
            "condition_number": fit.condition_number,
            "residual_rms": fit.residual_rms,
        "angle_noise_rad": fit.angle_noise_rad,
            "white_noise_std_errors": fit.white_noise_std_errors,
            "model_check": fit.model_check,
            "runs": fit.runs,
            "options": fit.options,
        })
    }
}
