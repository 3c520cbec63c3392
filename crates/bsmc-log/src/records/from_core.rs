//! The records built from the core's step types.

use bsmc_core::{Estimates, Faults, Reference, StepOutput};

use super::{
    ControlRecord, DeadzoneRecord, EstimatesRecord, FaultsRecord, FrictionRecord,
    MeasurementRecord, ReferenceRecord, TermsRecord,
};

impl ReferenceRecord {
    /// From the core's [`Reference`].
    pub fn new<T: Copy + Into<f64>>(r: &Reference<T>) -> Self {
        Self {
            y_d: r.y_d.into(),
            y_d_dot: r.y_d_dot.into(),
            y_d_ddot: r.y_d_ddot.into(),
        }
    }
}

impl MeasurementRecord {
    /// The measurement `y`.
    pub fn new<T: Into<f64>>(y: T) -> Self {
        Self { y: y.into() }
    }
}

impl From<&Faults> for FaultsRecord {
    fn from(f: &Faults) -> Self {
        Self {
            non_finite_input: f.non_finite_input,
            numerical: f.numerical,
            saturated: f.saturated,
            rejected: f.rejected(),
            timing: f.timing,
        }
    }
}

impl ControlRecord {
    /// From the core's [`StepOutput`].
    pub fn new<T: Copy + Into<f64>>(o: &StepOutput<T>) -> Self {
        Self {
            voltage: o.voltage.into(),
            v_desired: o.v_desired.into(),
            v_unsaturated: o.v_unsaturated.into(),
            terms: TermsRecord {
                backstepping: o.terms.backstepping.into(),
                sliding_mode: o.terms.sliding_mode.into(),
                fwnn: o.terms.fwnn.into(),
                friction: o.terms.friction.into(),
                deadzone: o.terms.deadzone.into(),
            },
            w1: o.w1.into(),
            w2: o.w2.into(),
            s: o.s.into(),
            w3: None,
            w4: None,
            friction_hat: o.friction_hat.into(),
            faults: FaultsRecord::from(&o.faults),
        }
    }
}

impl EstimatesRecord {
    /// From the core's [`Estimates`].
    pub fn new<T: Copy + Into<f64>>(e: &Estimates<T>) -> Self {
        Self {
            x1_hat: e.x1_hat.into(),
            x2_hat: e.x2_hat.into(),
            x3_hat: None,
            x4_hat: None,
            theta1_norm: Some(e.theta1_norm.into()),
            theta2_norm: e.theta2_norm.into(),
            theta3_norm: None,
            theta4_norm: None,
            deadzone: DeadzoneRecord {
                mr: e.deadzone.mr.into(),
                ml: e.deadzone.ml.into(),
                dmr: e.deadzone.dmr.into(),
                dml: e.deadzone.dml.into(),
            },
            friction: FrictionRecord {
                sigma0: e.friction.sigma0.into(),
                sigma3: e.friction.sigma3.into(),
                sigma4: e.friction.sigma4.into(),
                alpha: e.friction.alpha.into(),
                z: e.friction.z.into(),
            },
        }
    }
}
