//! [`AnyController`]: the paper's law at the order of a scenario's plant,
//! built once ([`Scenario::any_controller`](crate::Scenario::any_controller))
//! for code that holds a controller across calls and takes the reference
//! as a slice of derivatives (the Python `bsmc.Controller`).

use bsmc_core::{ConfigError, Order, ReferenceN, StepInput, StepOutput, StrictSmc, SupportedOrder};

/// The paper's law (`f64`, 7 fuzzy rules) at order 2 (the link; the law
/// [`bsmc_core::BacksteppingSmc`] wraps, configured through its n = 2
/// configuration and checks), 3 (`motor-link`) or 4 (`flexible-joint`).
#[derive(Clone, Debug)]
pub enum AnyController {
    /// Order 2: the paper's link.
    N2(Box<StrictSmc<f64, 2, 7>>),
    /// Order 3: `motor-link`.
    N3(Box<StrictSmc<f64, 3, 7>>),
    /// Order 4: `flexible-joint`.
    N4(Box<StrictSmc<f64, 4, 7>>),
}

macro_rules! from_order {
    ($n:literal, $variant:ident) => {
        impl From<StrictSmc<f64, $n, 7>> for AnyController {
            fn from(c: StrictSmc<f64, $n, 7>) -> Self {
                AnyController::$variant(Box::new(c))
            }
        }
    };
}
from_order!(2, N2);
from_order!(3, N3);
from_order!(4, N4);

/// `$body` with `$c` bound to the controller of whichever order.
macro_rules! each_order {
    ($ctl:expr, $c:ident => $body:expr) => {
        match $ctl {
            AnyController::N2($c) => $body,
            AnyController::N3($c) => $body,
            AnyController::N4($c) => $body,
        }
    };
}

fn order_of<const N: usize>(_: &StrictSmc<f64, N, 7>) -> usize {
    N
}

impl AnyController {
    /// Its order `n`.
    pub fn order(&self) -> usize {
        each_order!(self, c => order_of(c))
    }

    /// One step with `derivatives[k] = y_d^(k+1)`, the missing ones 0 and
    /// any beyond the order ignored (check the count with
    /// [`AnyController::derivatives_given`]).
    pub fn step(
        &mut self,
        y: f64,
        y_d: f64,
        derivatives: &[f64],
        input: StepInput<f64>,
    ) -> StepOutput<f64> {
        each_order!(self, c => step_n(c, y, y_d, derivatives, input))
    }

    /// Back to the initial estimates.
    pub fn reset(&mut self) {
        each_order!(self, c => c.reset())
    }

    /// `(name, value)` of every estimate by the names of the run columns:
    /// `x1_hat .. xn_hat`, `theta1_norm .. thetan_norm`, the deadzone's,
    /// and the friction estimates of the highest channel that has a
    /// friction observer (channel 2 when none has), as the loop records
    /// them.
    pub fn estimates(&self) -> Vec<(String, f64)> {
        each_order!(self, c => estimates_n(c))
    }

    /// The estimator state as a flat array ([`StrictSmc::export`]).
    pub fn export(&self) -> Vec<f64> {
        each_order!(self, c => export_n(c))
    }

    /// Restores what [`AnyController::export`] gave ([`StrictSmc::import`]).
    pub fn import(&mut self, values: &[f64]) -> Result<(), ConfigError> {
        each_order!(self, c => c.import(values))
    }

    /// [`StrictSmc::warm_start`] from an exported state: read into a copy,
    /// then its learned estimates taken with a fresh observer.
    pub fn warm_start(&mut self, values: &[f64]) -> Result<(), ConfigError> {
        each_order!(self, c => {
            let mut saved = c.clone();
            saved.import(values)?;
            c.warm_start(saved.state())
        })
    }

    /// `(T, V_max, q0)`.
    pub fn constants(&self) -> (f64, f64, f64) {
        each_order!(self, c => {
            let cfg = c.config();
            (cfg.dt_secs, cfg.v_max_volts, cfg.nominal.q0_rad)
        })
    }

    /// How many of the reference's derivatives a step was given (`dot`:
    /// `y_d_dot`, `ddot`: `y_d_ddot`, then `higher` more), checked against
    /// the order: at order 2 `y_d_dot` and `y_d_ddot` may be left out (0,
    /// as they always have: a reference without acceleration is common);
    /// at order 3 and 4 none (a set point, every derivative 0) or all
    /// `order` of them, without a gap. Fewer is refused rather than filled
    /// with zeros: a missing jerk is a wrong feed-forward, not a default.
    pub fn derivatives_given(&self, dot: bool, ddot: bool, higher: usize) -> Result<usize, String> {
        let order = self.order();
        if matches!(self, AnyController::N2(_)) && higher == 0 {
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
            return Err(format!(
                "the controller of an order-{order} plant takes y_d with none of its derivatives \
                 (a set point) or all {order} of them ({want}), got {given}{}: pass \
                 `*plant.reference_at(t)` or the derivatives of your own reference (0.0 where \
                 one is zero)",
                if gap { " with a gap" } else { "" }
            ));
        }
        Ok(given)
    }
}

fn export_n<const N: usize>(c: &StrictSmc<f64, N, 7>) -> Vec<f64>
where
    Order<N>: SupportedOrder,
{
    let mut v = vec![0.0; StrictSmc::<f64, N, 7>::EXPORT_LEN];
    // the buffer has the length export needs
    let n = c.export(&mut v).unwrap_or(0);
    v.truncate(n);
    v
}

fn step_n<const N: usize>(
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

fn estimates_n<const N: usize>(c: &StrictSmc<f64, N, 7>) -> Vec<(String, f64)>
where
    Order<N>: SupportedOrder,
{
    let st = c.state();
    let fc = friction_channel(c);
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

/// The channel whose friction estimates the run columns carry: the last
/// one with a friction observer (channel 2, index 1, when none has).
pub(crate) fn friction_channel<const N: usize>(c: &StrictSmc<f64, N, 7>) -> usize
where
    Order<N>: SupportedOrder,
{
    c.config()
        .friction
        .iter()
        .rposition(Option::is_some)
        .unwrap_or(1)
}
