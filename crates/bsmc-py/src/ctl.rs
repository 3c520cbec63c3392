//! The controller behind `bsmc.Controller`, at the order of its scenario's
//! plant, and what each order's methods share.

use bsmc_core::{
    BacksteppingSmc, Order, Preset, ReferenceN, StepInput, StepOutput, StrictSmc, SupportedOrder,
};
use bsmc_sim::Scenario;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::errors::Error;

/// The paper's controller: `f64`, 7 fuzzy rules.
pub(crate) type Controller = BacksteppingSmc<f64, 7>;

/// The controller of a scenario's plant, at its order: the paper's link
/// (`n = 2`, the order-`n` law [`BacksteppingSmc`] wraps, configured through
/// its `n = 2` configuration and validation), `motor-link` (3) or
/// `flexible-joint` (4).
#[derive(Debug)]
pub(crate) enum Ctl {
    Link(Box<StrictSmc<f64, 2, 7>>),
    MotorLink(Box<StrictSmc<f64, 3, 7>>),
    FlexibleJoint(Box<StrictSmc<f64, 4, 7>>),
}

/// `$body` with `$c` bound to the controller of whichever order.
macro_rules! each_order {
    ($ctl:expr, $c:ident => $body:expr) => {
        match $ctl {
            Ctl::Link($c) => $body,
            Ctl::MotorLink($c) => $body,
            Ctl::FlexibleJoint($c) => $body,
        }
    };
}

impl Ctl {
    /// The controller `bsmc.simulate` builds for `preset` of `s`.
    pub(crate) fn for_scenario(s: &Scenario, preset: Preset) -> Result<Self, Error> {
        Ok(match s.order() {
            3 => Self::MotorLink(Box::new(StrictSmc::new(s.strict_config::<3>(preset)?)?)),
            4 => Self::FlexibleJoint(Box::new(StrictSmc::new(s.strict_config::<4>(preset)?)?)),
            _ => Self::Link(Box::new(
                Controller::new(s.controller_config(preset)?)?
                    .as_strict()
                    .clone(),
            )),
        })
    }

    pub(crate) fn order(&self) -> usize {
        each_order!(self, c => order_of(c))
    }

    /// One step with `derivatives[k] = y_d^(k+1)`, the missing ones 0 (and
    /// any beyond the order ignored: the caller checks the count).
    pub(crate) fn step(
        &mut self,
        y: f64,
        y_d: f64,
        derivatives: &[f64],
        input: StepInput<f64>,
    ) -> StepOutput<f64> {
        each_order!(self, c => step_n(c, y, y_d, derivatives, input))
    }

    pub(crate) fn reset(&mut self) {
        each_order!(self, c => c.reset())
    }

    /// `(name, value)` of every estimate `Controller.estimates` returns.
    pub(crate) fn estimates(&self) -> Vec<(String, f64)> {
        each_order!(self, c => estimates_n(c))
    }

    /// The estimator state as a flat array (`StrictSmc::export`).
    pub(crate) fn export(&self) -> Vec<f64> {
        each_order!(self, c => export_n(c))
    }

    /// Restores what [`Ctl::export`] gave (`StrictSmc::import`).
    pub(crate) fn import(&mut self, values: &[f64]) -> Result<(), bsmc_core::ConfigError> {
        each_order!(self, c => c.import(values))
    }

    /// `StrictSmc::warm_start` from an exported state: read into a copy,
    /// then its learned estimates taken with a fresh observer.
    pub(crate) fn warm_start(&mut self, values: &[f64]) -> Result<(), bsmc_core::ConfigError> {
        each_order!(self, c => {
            let mut saved = c.clone();
            saved.import(values)?;
            c.warm_start(saved.state())
        })
    }

    /// `(T, V_max, q0)`.
    pub(crate) fn constants(&self) -> (f64, f64, f64) {
        each_order!(self, c => {
            let cfg = c.config();
            (cfg.dt_secs, cfg.v_max_volts, cfg.nominal.q0_rad)
        })
    }
}

pub(crate) fn order_of<const N: usize>(_: &StrictSmc<f64, N, 7>) -> usize {
    N
}

pub(crate) fn export_n<const N: usize>(c: &StrictSmc<f64, N, 7>) -> Vec<f64>
where
    Order<N>: SupportedOrder,
{
    let mut v = vec![0.0; StrictSmc::<f64, N, 7>::EXPORT_LEN];
    // the buffer has the length export needs
    let n = c.export(&mut v).unwrap_or(0);
    v.truncate(n);
    v
}

pub(crate) fn step_n<const N: usize>(
    c: &mut StrictSmc<f64, N, 7>,
    y: f64,
    y_d: f64,
    given: &[f64],
    input: StepInput<f64>,
) -> StepOutput<f64>
where
    Order<N>: SupportedOrder,
{
    let mut derivatives = [0.0; N];
    for (d, g) in derivatives.iter_mut().zip(given) {
        *d = *g;
    }
    c.step_with(y, ReferenceN { y_d, derivatives }, input)
}

/// How many of the reference's derivatives a step was given
/// (`y_d_dot`, `y_d_ddot`, then the `higher` ones), checked against the
/// controller's order: at order 2 `y_d_dot` and `y_d_ddot` default to 0 as
/// they always have; at order 3 and 4 none (a set point, every derivative
/// 0) or all `order` of them, without a gap. Fewer is refused rather than
/// filled with zeros: a missing jerk is a wrong feed-forward, not a default.
pub(crate) fn check_derivatives(
    order: usize,
    dot: bool,
    ddot: bool,
    higher: usize,
) -> PyResult<usize> {
    if order == 2 && higher == 0 {
        // the link's y_d_dot and y_d_ddot keep their defaults of 0 (a
        // reference without acceleration is common; the rule is for the
        // order-n derivatives, whose feed-forward a zero would falsify)
        return Ok(2);
    }
    let given = usize::from(dot) + usize::from(ddot) + higher;
    // a later derivative without every earlier one
    let gap = [dot, ddot, higher > 0]
        .windows(2)
        .any(|w| w == [false, true]);
    if gap || (given != 0 && given != order) {
        let names = ["y_d_dot", "y_d_ddot", "y_d^(3)", "y_d^(4)"];
        let want = names.get(..order).unwrap_or(&names).join(", ");
        return Err(PyValueError::new_err(format!(
            "the controller of an order-{order} plant takes y_d with none of its derivatives \
             (a set point) or all {order} of them ({want}), got {given}{}: pass \
             `*plant.reference_at(t)` or the derivatives of your own reference (0.0 where \
             one is zero)",
            if gap { " with a gap" } else { "" }
        )));
    }
    Ok(given)
}

/// The estimates by the names of the run columns: `x1_hat .. xn_hat`,
/// `theta1_norm .. thetan_norm`, the deadzone's, and the friction estimates
/// of the highest channel that has a friction observer (channel 2 when none
/// has), as the runner records them.
pub(crate) fn estimates_n<const N: usize>(c: &StrictSmc<f64, N, 7>) -> Vec<(String, f64)>
where
    Order<N>: SupportedOrder,
{
    let st = c.state();
    let fc = c
        .config()
        .friction
        .iter()
        .rposition(Option::is_some)
        .unwrap_or(1);
    let mut out: Vec<(String, f64)> = Vec::with_capacity(2 * N + 9);
    for i in 0..N {
        out.push((format!("x{}_hat", i + 1), st.x_hat[i]));
    }
    for i in 0..N {
        out.push((format!("theta{}_norm", i + 1), st.theta[i].norm()));
    }
    let dz = &st.deadzone;
    let f = &st.friction[fc];
    for (k, v) in [
        ("mr", dz.mr),
        ("ml", dz.ml),
        ("dmr", dz.dmr),
        ("dml", dz.dml),
        ("sigma0", f.sigma0),
        ("sigma3", f.sigma3),
        ("sigma4", f.sigma4),
        ("alpha", f.alpha),
        ("z_hat", f.z),
    ] {
        out.push((k.to_string(), v));
    }
    out
}
