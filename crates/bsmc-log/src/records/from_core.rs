//! The records built from the core's step types.

use bsmc_core::{
    Estimates, Faults, Order, Real, Reference, ReferenceN, StepOutput, StrictSmc, SupportedOrder,
};

use super::{
    ControlRecord, DeadzoneRecord, EstimatesRecord, FaultsRecord, FrictionRecord,
    MeasurementRecord, PlantRecord, ReferenceRecord, StepRecords, TermsRecord,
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

impl StepRecords {
    /// One step of the `n = 2` controller ([`bsmc_core::BacksteppingSmc`]):
    /// what [`Logger::log_step`](crate::Logger::log_step) logs, with no
    /// plant record ([`StepRecords::with_plant`] adds the truth a rig has).
    pub fn new<T: Copy + Into<f64>>(
        y: T,
        reference: &Reference<T>,
        output: &StepOutput<T>,
        estimates: &Estimates<T>,
    ) -> Self {
        Self {
            reference: ReferenceRecord::new(reference),
            measurement: MeasurementRecord::new(y),
            control: ControlRecord::new(output),
            estimates: EstimatesRecord::new(estimates),
            plant: PlantRecord::default(),
        }
    }

    /// One step of an order-`N` controller ([`StrictSmc`]) from your own
    /// loop, after `controller.step(y, reference)` returned `output`: the
    /// reference and its first two derivatives, `y`, the output with its
    /// terms and faults, `w_1 .. w_min(N, 4)` and `s`, the estimated states
    /// `x1_hat .. x_min(N, 4)_hat`, every channel's FWNN weight norm up to
    /// channel 4, the deadzone estimates and the friction estimates of the
    /// last channel that has a friction observer (the log's schema holds
    /// four states: the states above the fourth of an order-5+ loop are not
    /// recorded). Log it with
    /// [`LogSink::log_step_and_plant`](crate::LogSink::log_step_and_plant)
    /// after [`StepRecords::with_plant`], or its four controller records
    /// with [`LogSink::log_step_records`](crate::LogSink::log_step_records).
    pub fn strict<T: Real + Into<f64>, const N: usize, const M: usize>(
        y: T,
        reference: &ReferenceN<T, N>,
        output: &StepOutput<T>,
        controller: &StrictSmc<T, N, M>,
    ) -> Self
    where
        Order<N>: SupportedOrder,
    {
        let st = controller.state();
        let w = controller.errors();
        let x = |i: usize| st.x_hat.get(i).map(|v| (*v).into());
        let theta = |i: usize| st.theta.get(i).map(|t| t.norm().into());
        let nan = || f64::NAN;
        let d = |i: usize| {
            reference
                .derivatives
                .get(i)
                .map_or_else(nan, |v| (*v).into())
        };
        let mut control = ControlRecord::new(output);
        control.w3 = w.get(2).map(|v| (*v).into());
        control.w4 = w.get(3).map(|v| (*v).into());
        let cfg = controller.config();
        let fc = cfg.friction.iter().rposition(Option::is_some);
        let fr = fc.and_then(|i| st.friction.get(i));
        let f = |g: fn(&bsmc_core::FrictionEstimate<T>) -> T| fr.map_or_else(nan, |e| g(e).into());
        Self {
            reference: ReferenceRecord {
                y_d: reference.y_d.into(),
                y_d_dot: d(0),
                y_d_ddot: d(1),
            },
            measurement: MeasurementRecord::new(y),
            control,
            estimates: EstimatesRecord {
                x1_hat: x(0).unwrap_or(f64::NAN),
                x2_hat: x(1).unwrap_or(f64::NAN),
                x3_hat: x(2),
                x4_hat: x(3),
                theta1_norm: theta(0),
                theta2_norm: theta(1).unwrap_or(f64::NAN),
                theta3_norm: theta(2),
                theta4_norm: theta(3),
                deadzone: DeadzoneRecord {
                    mr: st.deadzone.mr.into(),
                    ml: st.deadzone.ml.into(),
                    dmr: st.deadzone.dmr.into(),
                    dml: st.deadzone.dml.into(),
                },
                friction: FrictionRecord {
                    sigma0: f(|e| e.sigma0),
                    sigma3: f(|e| e.sigma3),
                    sigma4: f(|e| e.sigma4),
                    alpha: f(|e| e.alpha),
                    z: f(|e| e.z),
                },
            },
            plant: PlantRecord::default(),
        }
    }

    /// The same step with the plant's truth (a simulator's state, or what a
    /// test rig measures besides `y`).
    pub fn with_plant(mut self, plant: PlantRecord) -> Self {
        self.plant = plant;
        self
    }
}
