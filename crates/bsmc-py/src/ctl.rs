//! The controller behind `bsmc.Controller`: the paper's law at the order of
//! its scenario's plant, [`bsmc_sim::AnyController`] (built once by
//! `Scenario::any_controller`, the one place the order is decided).

use bsmc_core::BacksteppingSmc;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// The paper's controller: `f64`, 7 fuzzy rules.
pub(crate) type Controller = BacksteppingSmc<f64, 7>;

/// The controller of a scenario's plant, at its order.
pub(crate) type Ctl = bsmc_sim::AnyController;

/// How many of the reference's derivatives a step was given (`y_d_dot`,
/// `y_d_ddot`, then the `higher` ones), checked against the controller's
/// order ([`bsmc_sim::AnyController::derivatives_given`]); a wrong count is
/// a `ValueError`.
pub(crate) fn check_derivatives(
    ctl: &Ctl,
    dot: bool,
    ddot: bool,
    higher: usize,
) -> PyResult<usize> {
    ctl.derivatives_given(dot, ddot, higher)
        .map_err(PyValueError::new_err)
}
