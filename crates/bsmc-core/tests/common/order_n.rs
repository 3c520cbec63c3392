//! Test plants of order `n` for the order-`n` controller's tests and
//! benchmarks (shared by `bsmc-core`'s unit and integration tests and the
//! workspace benches): a chain of integrators in the controller's
//! coordinates with known linear couplings `a_(i,i-1) = -3 i`,
//! `a_ii = -0.5`, gravity `-2 cos(x_1)` on channel 2, input gain 50, the
//! paper's deadzone, sampled at 1 kHz. Not a physical plant: a stand-in
//! of the right structure until the motor-link and flexible-joint plants.
#![allow(dead_code, clippy::indexing_slicing, clippy::expect_used)]

use bsmc_core::{
    BoundaryLayer, DampingScale, Deadzone, DeadzoneBounds, DeadzoneConfig, DeadzoneLaw,
    DeadzoneRates, Derivatives, ElastoPlastic, FaultOutput, FrictionChannel,
    FrictionObserverConfig, FrictionRates, FuzzyWaveletNetwork, FwnnChannel, LawForm,
    MeasurementGate, ObserverDiscretization, ObserverDrive, Preset, Real, SaturationFreeze,
    StrictConfig, StrictGains, StrictNominal,
};
use nalgebra::{SMatrix, SVector};

fn c<T: Real>(x: f64) -> T {
    nalgebra::convert(x)
}

/// Sample period of the test plants (s).
pub const DT: f64 = 1e-3;

/// Everything on, for derivative checks: an FWNN on every channel from 2
/// on, friction on channel 2 and (for `n >= 4`) on channel `n` with an
/// innovation correction, a fixed damping scale 0.4 at every step, observer
/// gains `30 i` (not placed: the closed loop is not the point).
pub fn all_parts<T: Real, const N: usize>(derivatives: Derivatives<T>) -> StrictConfig<T, N, 7> {
    let mut linear = SMatrix::<T, N, N>::zeros();
    let mut gravity = SVector::<T, N>::zeros();
    let mut friction = [None; N];
    let fr = FrictionChannel {
        observer: FrictionObserverConfig::nominal(
            &ElastoPlastic::paper(),
            FrictionRates {
                eta_0: c(3e3),
                eta_3: c(3e4),
                eta_4: c(3e1),
                eta_alpha: c(3.0),
            },
        ),
        b_hat: c(2.0),
        velocity_scale: T::one(),
        innovation_gain: T::zero(),
    };
    friction[1] = Some(fr);
    if N >= 4 {
        friction[N - 1] = Some(FrictionChannel {
            velocity_scale: c(0.5),
            innovation_gain: c(3.0),
            ..fr
        });
    }
    for i in 1..N {
        linear[(i, i - 1)] = c(-3.0 * i as f64);
        linear[(i, i)] = c(-0.5);
    }
    gravity[1] = c(-2.0);
    let fwnn = |enabled| FwnnChannel {
        enabled,
        network: FuzzyWaveletNetwork::matched([c(0.3), c(0.5)]),
        rate: c(50.0),
        radius: c(100.0),
        initial: bsmc_core::FwnnWeights::zeros(),
    };
    let mut fw = [fwnn(true); N];
    fw[0] = fwnn(false);
    StrictConfig {
        dt_secs: c(DT),
        switches: Preset::Bsdfc.switches(),
        gains: StrictGains {
            c: [c(4.0); N],
            gamma: [c(2.0); N],
            rho: [c(0.3); N],
            kappa: [c(0.2); N],
            big_k1: c(5.0),
            big_k2: c(0.1),
        },
        observer_gains: SVector::from_fn(|i, _| c(30.0 * (i + 1) as f64)),
        observer_discretization: ObserverDiscretization::ZeroOrderHold,
        derivatives,
        damping_scale: DampingScale::Fixed(c(0.4)),
        damping_beyond_step2: T::one(),
        // section 9's law: the measurements of the tests were taken with it
        // (`strict::tests` compares it with the robust form)
        form: LawForm::Literal,
        boundary_layer: BoundaryLayer::Rule,
        v_max_volts: c(24.0),
        nominal: StrictNominal {
            b_u_hat: c(50.0),
            linear,
            gravity,
            q0_rad: c(0.1),
        },
        observer_drive: ObserverDrive::AppliedAcceleration,
        fault_output: FaultOutput::HoldLast,
        gate: MeasurementGate::default_gate(),
        fwnn: fw,
        deadzone: DeadzoneConfig {
            initial: Deadzone::paper().as_estimate(),
            bounds: DeadzoneBounds::default_bounds(),
            rates: DeadzoneRates {
                eta_mr: T::one(),
                eta_ml: T::one(),
                eta_dr: c(3.0),
                eta_dl: c(3.0),
            },
            law: DeadzoneLaw::Corrected,
            gate_rad: Some(c(1e-3)),
        },
        friction,
        saturation_freeze: SaturationFreeze::AllLaws,
        gate_settle_samples: 10,
    }
}

/// A configuration that runs in closed loop on the test plant: observer
/// poles at -50 placed on the nominal model, the damping rule, the given
/// preset, one FWNN (the last channel) at a modest rate, and room for the
/// start-up transient (`V_max = 1e4`: the link starts at rest below its load).
pub fn closed_loop<T: Real, const N: usize>(
    derivatives: Derivatives<T>,
    preset: Preset,
) -> StrictConfig<T, N, 7> {
    let mut cfg = all_parts::<T, N>(derivatives);
    cfg.observer_gains = bsmc_core::observer_gains_for(&cfg.nominal.linear, c(50.0))
        .expect("a strict-feedback chain is observable");
    cfg.damping_scale = DampingScale::Rule;
    cfg.switches = preset.switches();
    for (i, f) in cfg.fwnn.iter_mut().enumerate() {
        f.enabled = i == N - 1;
        f.rate = c(5.0);
    }
    cfg.v_max_volts = c(1e4);
    cfg
}

/// The benchmark configuration of order 4, as a flexible joint needs it:
/// FWNNs on channels 2 and 4, friction on channel 4 only, BSDFC.
pub fn flexible_joint_like<T: Real>(derivatives: Derivatives<T>) -> StrictConfig<T, 4, 7> {
    let mut cfg = closed_loop::<T, 4>(derivatives, Preset::Bsdfc);
    cfg.fwnn[1].enabled = true;
    cfg.friction[1] = None;
    cfg
}

/// The benchmark configuration of order 3 (motor-link-like): FWNN on
/// channel 3, friction on channel 2, BSDFC.
pub fn motor_link_like<T: Real>(derivatives: Derivatives<T>) -> StrictConfig<T, 3, 7> {
    closed_loop::<T, 3>(derivatives, Preset::Bsdfc)
}
