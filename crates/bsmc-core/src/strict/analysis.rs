#![allow(clippy::indexing_slicing)]
//! The sampled-loop analysis of the order-`n` controller (MODEL.md section 9): the
//! spectral radius of a central-difference Jacobian of one whole control
//! period (plant under the zero-order hold, observer, command filters and
//! compensation), around the operating point, on the nominal linear model.

use nalgebra::SVector;

use crate::error::ConfigError;

use super::chain::{Order, SupportedOrder};
use super::config::{Derivatives, StrictConfig};
use super::law::{ReferenceN, StrictSmc};
use super::zoh::zoh;

/// The sampled loop of an order-`n` configuration, linearised.
#[derive(Clone, Debug, PartialEq)]
pub struct StrictLoopAnalysis {
    /// Spectral radius of the period map (`< 1`: locally stable).
    pub spectral_radius: f64,
    /// Dimension of the analysed state (plant, observer, and with command
    /// filters their `2 (n-1)` states and `n - 1` compensation states).
    pub dimension: usize,
    /// The damping scales in use, `[i]` for step `i + 1`.
    pub damping_scales: Vec<f64>,
    /// The eigenvalues `(re, im)` of the period map, by decreasing modulus.
    pub eigenvalues: Vec<(f64, f64)>,
}

/// Linearises one control period of `cfg` on its own nominal linear model
/// (`x' = chain x + linear x + e_n b_u V`, no gravity, no deadzone, no
/// friction, adaptation off: the analysis of MODEL.md section 8 for order
/// `n`) by central differences around the operating point, and returns its
/// spectral radius. The switches decide sliding mode or not; the
/// derivative mode is the configuration's.
pub fn analyze_strict<const N: usize, const M: usize>(
    cfg: &StrictConfig<f64, N, M>,
) -> Result<StrictLoopAnalysis, ConfigError>
where
    Order<N>: SupportedOrder,
{
    let mut c = *cfg;
    c.nominal.gravity = SVector::zeros();
    c.nominal.q0_rad = 0.0;
    c.switches.deadzone_compensation = false;
    c.switches.friction_compensation = false;
    c.gate.innovation_limit_rad = 0.0;
    c.gate_settle_samples = 0;
    for f in c.fwnn.iter_mut() {
        f.enabled = false;
    }
    c.v_max_volts = 1e12;
    let base = StrictSmc::new(c)?;
    let filtered = matches!(c.derivatives, Derivatives::CommandFiltered { .. });
    let dim = 2 * N + if filtered { 3 * (N - 1) } else { 0 };
    let mut a = c.nominal.linear;
    for i in 0..N - 1 {
        a[(i, i + 1)] += 1.0;
    }
    let (phi_p, gamma_p) =
        zoh(&a, c.dt_secs).ok_or(ConfigError::OutOfRange { field: "dt_secs" })?;
    let mut b = SVector::<f64, N>::zeros();
    b[N - 1] = c.nominal.b_u_hat;
    let g_p = gamma_p * b;

    let rejected = core::cell::Cell::new(false);
    let period = |x: &[f64]| -> Vec<f64> {
        let mut ctl = base.clone();
        let mut st = *ctl.state();
        let xp = SVector::<f64, N>::from_fn(|i, _| x[i]);
        st.x_hat = SVector::from_fn(|i, _| x[N + i]);
        st.initialized = true;
        st.observer_age = u32::MAX;
        if filtered {
            st.filters_set = true;
            for j in 0..N - 1 {
                st.filter[j] = [x[2 * N + 2 * j], x[2 * N + 2 * j + 1]];
                st.compensation[j] = x[2 * N + 2 * (N - 1) + j];
            }
        }
        // set_state projects and checks finiteness only: nothing to project here
        if ctl.set_state(st).is_err() {
            rejected.set(true);
        }
        let out = ctl.step(xp[0], ReferenceN::constant(0.0));
        if out.faults.rejected() {
            rejected.set(true);
        }
        let u = out.v_unsaturated;
        let xp_next = phi_p * xp + g_p * u;
        let n = ctl.state();
        let mut out = vec![0.0; dim];
        for i in 0..N {
            out[i] = xp_next[i];
            out[N + i] = n.x_hat[i];
        }
        if filtered {
            for j in 0..N - 1 {
                out[2 * N + 2 * j] = n.filter[j][0];
                out[2 * N + 2 * j + 1] = n.filter[j][1];
                out[2 * N + 2 * (N - 1) + j] = n.compensation[j];
            }
        }
        out
    };
    let h = 1e-7;
    let mut jac = nalgebra::DMatrix::<f64>::zeros(dim, dim);
    for k in 0..dim {
        let mut xp = vec![0.0; dim];
        let mut xm = vec![0.0; dim];
        xp[k] = h;
        xm[k] = -h;
        let (fp, fm) = (period(&xp), period(&xm));
        for i in 0..dim {
            jac[(i, k)] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    if rejected.get() {
        // a rejected step holds the voltage: it would enter the Jacobian as
        // a loop that is not the law's
        return Err(ConfigError::NonFinite {
            field: "analysis: a perturbed step was rejected",
        });
    }
    let mut eigenvalues: Vec<(f64, f64)> = jac
        .complex_eigenvalues()
        .iter()
        .map(|e| (e.re, e.im))
        .collect();
    eigenvalues.sort_by(|a, b| b.0.hypot(b.1).total_cmp(&a.0.hypot(a.1)));
    let radius = eigenvalues.first().map_or(0.0, |e| e.0.hypot(e.1));
    Ok(StrictLoopAnalysis {
        spectral_radius: radius,
        dimension: dim,
        damping_scales: base.damping_scales().to_vec(),
        eigenvalues,
    })
}
