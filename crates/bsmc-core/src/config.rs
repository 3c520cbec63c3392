//! The controller's configuration: gains, the choices the paper leaves
//! open (MODEL.md section 8), the nominal plant, the FWNN channels, the
//! paper's gain sets and `validate()`.

use crate::deadzone::DeadzoneConfig;
use crate::error::{check, ConfigError};
use crate::friction::FrictionObserverConfig;
use crate::fwnn::{FuzzyWaveletNetwork, FwnnWeights};
use crate::observer::validate_observer_gains;
use crate::paper;
use crate::preset::Switches;
use crate::scalar::{c, clamp, Real};

/// Controller gains, named by their MODEL.md symbols.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct Gains<T> {
    /// `c1 > 0` (1/s).
    pub c1: T,
    /// `c2 > 0`, the `w2` gain of plain backstepping (presets without sliding mode).
    pub c2: T,
    /// `gamma1 > 0`, slope of the sliding surface `s = gamma1 w1 + w2`.
    pub gamma1: T,
    /// `K1 >= 0`, proportional sliding-mode gain.
    pub big_k1: T,
    /// `K2 >= 0`, switching gain.
    pub big_k2: T,
    /// `rho1 >= 0`, robust term of the virtual control.
    pub rho1: T,
    /// `kappa1 > 0`.
    pub kappa1: T,
    /// `rho2 >= 0`, robust term of the final step.
    pub rho2: T,
    /// `kappa2 > 0`.
    pub kappa2: T,
}

/// The state observer's gains (paper (21)): `x1_hat' = x2_hat + k1 (y -
/// x1_hat) + ...`, `x2_hat' = ... + k2 (y - x1_hat)`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct ObserverGains<T> {
    /// `k1 > 0` (1/s).
    pub k1: T,
    /// `k2 > 0` (1/s^2).
    pub k2: T,
}

impl<T: Real> ObserverGains<T> {
    /// Simulation gains (paper section 4.1): `k1 = 100`, `k2 = 1200`.
    pub fn paper_simulation() -> Self {
        Self {
            k1: c(100.0),
            k2: c(1200.0),
        }
    }

    /// Experiment gains (paper section 4.2): `k1 = 100`, `k2 = 800`.
    pub fn paper_experiment() -> Self {
        Self {
            k1: c(100.0),
            k2: c(800.0),
        }
    }
}

impl<T: Real> Gains<T> {
    /// Simulation gains (paper section 4.1; `rho1 = kappa1 = 0.1`, `c2 = K1` from MODEL.md section 8).
    pub fn paper_simulation() -> Self {
        Self {
            c1: c(25.0),
            c2: c(5.0),
            gamma1: c(0.5),
            big_k1: c(5.0),
            big_k2: c(0.25),
            rho1: c(0.1),
            kappa1: c(0.1),
            rho2: c(0.5),
            kappa2: c(0.01),
        }
    }

    /// Experiment gains (paper section 4.2).
    pub fn paper_experiment() -> Self {
        Self {
            c1: c(60.0),
            c2: c(70.0),
            gamma1: c(10.0),
            big_k1: c(70.0),
            big_k2: c(6.0),
            rho1: c(0.1),
            kappa1: c(0.1),
            rho2: c(2.0),
            kappa2: c(0.1),
        }
    }

    fn validate(&self) -> Result<(), ConfigError> {
        check::positive(self.c1, "gains.c1")?;
        check::positive(self.c2, "gains.c2")?;
        check::positive(self.gamma1, "gains.gamma1")?;
        check::non_negative(self.big_k1, "gains.big_k1")?;
        check::non_negative(self.big_k2, "gains.big_k2")?;
        check::non_negative(self.rho1, "gains.rho1")?;
        check::positive(self.kappa1, "gains.kappa1")?;
        check::non_negative(self.rho2, "gains.rho2")?;
        check::positive(self.kappa2, "gains.kappa2")?;
        Ok(())
    }
}

/// Scale `d2` of the nonlinear damping term `d2 (dlam1/dy)^2 w2`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub enum DampingScale<T> {
    /// MODEL.md section 8 rule, one value per gain set (default):
    /// `d2 = min(1, (0.8/T - F) / (c1 + 1/2 + rho1^2/kappa1)^2)`, clamped at 0,
    /// with `F = K1 + rho2^2/kappa2 + K2/phi + gamma1` (the `K2/phi` term is
    /// dropped when `phi = 0`), evaluated with the gain set's `K2` and
    /// `gamma1` for every preset, also those without sliding mode, so that
    /// the five presets differ only in their switches. It places the fast
    /// pole of the linearised sliding-mode loop at about `1 - 0.8 = 0.2`.
    Rule,
    /// The same rule with each preset's own fast gains: `F` as above with
    /// sliding mode, `F = c2 + rho2^2/kappa2` without it (the default before
    /// MODEL.md section 8 was amended; BC and BDFC then get a larger `d2`).
    PerPresetRule,
    /// A fixed value; `Fixed(1)` is the paper's literal law.
    Fixed(T),
}

/// Which adaptive laws stop while the voltage saturates.
///
/// While the drive saturates, the law's `s` no longer reflects what the
/// estimates could change: a blocked or limited actuator would wind them up
/// (a blocked link drove `||theta2||` to `M_theta`, about 11 V of learned
/// bias, before this freeze). The state observer and the friction observer's
/// `z_hat` keep running in every setting.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum SaturationFreeze {
    /// Every law (FWNN, friction, deadzone) holds its estimates while
    /// saturated (MODEL.md section 8 default).
    #[default]
    AllLaws,
    /// Only the deadzone laws hold (the default before the amendment).
    DeadzoneOnly,
    /// Nothing holds: the paper's literal laws.
    Off,
}

impl SaturationFreeze {
    /// `true` if the FWNN and friction laws hold while saturated.
    pub const fn freezes_fwnn_and_friction(self) -> bool {
        matches!(self, SaturationFreeze::AllLaws)
    }

    /// `true` if the deadzone laws hold while saturated.
    pub const fn freezes_deadzone(self) -> bool {
        !matches!(self, SaturationFreeze::Off)
    }
}

/// Width `phi` of the boundary layer of `K2 sat(s/phi)`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub enum BoundaryLayer<T> {
    /// MODEL.md section 8 rule `phi = 4 K2 T`.
    Rule,
    /// A fixed width; `Width(0)` is the paper's literal `K2 sgn(s)`.
    Width(T),
}

impl<T: Real> BoundaryLayer<T> {
    /// The width for switching gain `K2` at sample period `dt`.
    pub(crate) fn width(self, big_k2: T, dt: T) -> T {
        match self {
            BoundaryLayer::Rule => c::<T>(4.0) * big_k2 * dt,
            BoundaryLayer::Width(w) => w,
        }
    }
}

/// The checks of the fields the `n = 2` and order-`n` configurations share:
/// a fixed damping scale and a fixed boundary layer are `>= 0`, `V_max > 0`,
/// the innovation limit `>= 0`.
pub(crate) fn check_shared<T: Real>(
    damping: DampingScale<T>,
    boundary: BoundaryLayer<T>,
    v_max_volts: T,
    gate: &MeasurementGate<T>,
) -> Result<(), ConfigError> {
    if let DampingScale::Fixed(d) = damping {
        check::non_negative(d, "damping_scale")?;
    }
    if let BoundaryLayer::Width(w) = boundary {
        check::non_negative(w, "boundary_layer")?;
    }
    check::positive(v_max_volts, "v_max_volts")?;
    check::non_negative(gate.innovation_limit_rad, "gate.innovation_limit_rad")
}

/// What drives the observer's `x2_hat` channel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum ObserverDrive {
    /// The applied acceleration `b_u_hat D_hat(V_sat)` (equals `a_d` when
    /// nothing saturates): no observer windup at the voltage limit. Default.
    #[default]
    AppliedAcceleration,
    /// The paper's literal `a_d`.
    DesiredAcceleration,
}

/// The voltage returned when a step is rejected (non-finite input or a
/// non-finite intermediate).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum FaultOutput {
    /// Hold the last applied voltage (zero before the first good step).
    /// Default: a dropped encoder sample must not drop a loaded link.
    #[default]
    HoldLast,
    /// Output 0 V.
    Zero,
}

/// Rejection of implausible measurements (an innovation gate, as flight
/// stacks gate their estimator inputs).
///
/// A finite sample whose innovation `|y - x1_hat|` exceeds
/// `innovation_limit_rad` is treated like a non-finite one: the state is left
/// unchanged and the [`FaultOutput`] voltage returned, with
/// [`Faults::measurement_rejected`](crate::Faults::measurement_rejected). After `max_rejections` consecutive
/// rejections the sample is accepted and the observer re-synchronised to it
/// (`x1_hat = y`), with [`Faults::observer_resync`](crate::Faults::observer_resync): a real jump (a fault
/// that cleared, a re-homed encoder) is not rejected forever.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct MeasurementGate<T> {
    /// Largest accepted `|y - x1_hat|` (rad); 0 disables the gate.
    pub innovation_limit_rad: T,
    /// Consecutive rejections before the observer re-synchronises.
    pub max_rejections: u32,
}

impl<T: Real> MeasurementGate<T> {
    /// 0.2 rad and 25 samples (50 ms at 2 ms). In the shipped scenarios the
    /// innovation peaks at 0.055 rad (start-up of the horizontal link without
    /// compensation), so the gate never fires in normal operation.
    pub fn default_gate() -> Self {
        Self {
            innovation_limit_rad: c(0.2),
            max_rejections: 25,
        }
    }

    /// The gate switched off.
    pub fn disabled() -> Self {
        Self {
            innovation_limit_rad: T::zero(),
            max_rejections: 0,
        }
    }
}

/// The controller's nominal model of the plant.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct NominalPlant<T> {
    /// `b_hat = 1/J` (1/(kg m^2)).
    pub b_hat: T,
    /// `b_u_hat = K_u/J` ((rad/s^2)/V).
    pub b_u_hat: T,
    /// Operating point `q0` (rad): the FWNN input is `x1_hat - q0`.
    pub q0_rad: T,
}

impl<T: Real> NominalPlant<T> {
    /// The Scorbot link of MODEL.md section 1 at operating point `q0`.
    pub fn scorbot(q0_rad: T) -> Self {
        let j = paper::inertia_kg_m2::<T>();
        Self {
            b_hat: T::one() / j,
            b_u_hat: paper::torque_gain_nm_per_volt::<T>() / j,
            q0_rad,
        }
    }
}

/// One FWNN channel: the network, whether it is used, its rate and the
/// projection radius.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct FwnnChannel<T: Real, const P: usize, const M: usize> {
    /// Use this channel (channel 1 is off by default: `f1 = 0` for this link).
    pub enabled: bool,
    /// The network.
    pub network: FuzzyWaveletNetwork<T, P, M>,
    /// Adaptation rate `eta_theta >= 0`.
    pub rate: T,
    /// Projection radius `M_theta > 0`.
    pub radius: T,
    /// Initial weights `theta(0)` (zero by default, as in the paper): set
    /// them to weights learnt on an earlier run ([`ControllerState::theta`](crate::StrictState::theta);
    /// for the one-input channel 1, its `phi` and `wf[0]`) to start warm. [`BacksteppingSmc::reset`](crate::BacksteppingSmc::reset)
    /// returns to them. Must lie inside the projection ball.
    pub initial: FwnnWeights<T, P, M>,
}

impl<T: Real, const P: usize, const M: usize> FwnnChannel<T, P, M> {
    /// Checks that the initial weights are finite and inside the ball
    /// (after the radius itself has been checked). `field` names them.
    pub(crate) fn check_initial(&self, field: &'static str) -> Result<(), ConfigError> {
        if !self.initial.is_finite() {
            return Err(ConfigError::NonFinite { field });
        }
        if !self.initial.within(self.radius) {
            return Err(ConfigError::OutOfRange { field });
        }
        Ok(())
    }
}

/// The complete controller configuration. `M` is the number of fuzzy rules
/// (7 for the paper's rule set).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct ControllerConfig<T: Real, const M: usize> {
    /// Sample period `T` (s).
    pub dt_secs: T,
    /// Active parts of the law.
    pub switches: Switches,
    /// Gains of the law.
    pub gains: Gains<T>,
    /// Gains of the state observer.
    pub observer: ObserverGains<T>,
    /// Nonlinear-damping scale `d2`.
    pub damping_scale: DampingScale<T>,
    /// Boundary layer `phi`.
    pub boundary_layer: BoundaryLayer<T>,
    /// Output saturation `V_max` (V).
    pub v_max_volts: T,
    /// Nominal plant.
    pub nominal: NominalPlant<T>,
    /// What drives the observer.
    pub observer_drive: ObserverDrive,
    /// Output on a rejected step.
    pub fault_output: FaultOutput,
    /// Innovation gate on the measurement.
    pub gate: MeasurementGate<T>,
    /// Channel-1 FWNN (input `x1_hat - q0`).
    pub fwnn1: FwnnChannel<T, 1, M>,
    /// Channel-2 FWNN (inputs `x1_hat - q0`, `x2_hat`).
    pub fwnn2: FwnnChannel<T, 2, M>,
    /// Adaptive deadzone inverse.
    pub deadzone: DeadzoneConfig<T>,
    /// Which adaptive laws hold while the voltage saturates (default: all).
    pub saturation_freeze: SaturationFreeze,
    /// Samples the observer must have run since its last (re)initialisation
    /// (the first step, or a resync after [`MeasurementGate::max_rejections`])
    /// before the friction and deadzone gates may open (default 10). A resync
    /// sets `x1_hat = y`, so `|y - x1_hat| = 0` would open the gates on a
    /// resync's say-so; this makes the innovation a statement about a
    /// running observer. 0 disables the wait.
    pub gate_settle_samples: u32,
    /// Friction observer.
    pub friction: FrictionObserverConfig<T>,
}

impl<T: Real, const M: usize> ControllerConfig<T, M> {
    /// Checks every field; the error names the first offending one.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check::positive(self.dt_secs, "dt_secs")?;
        self.gains.validate()?;
        validate_observer_gains(self.observer.k1, self.observer.k2, self.dt_secs)?;
        check_shared(
            self.damping_scale,
            self.boundary_layer,
            self.v_max_volts,
            &self.gate,
        )?;
        check::positive(self.nominal.b_hat, "nominal.b_hat")?;
        check::positive(self.nominal.b_u_hat, "nominal.b_u_hat")?;
        check::finite(self.nominal.q0_rad, "nominal.q0_rad")?;
        self.fwnn1.network.validate("fwnn1.network")?;
        check::non_negative(self.fwnn1.rate, "fwnn1.rate")?;
        check::positive(self.fwnn1.radius, "fwnn1.radius")?;
        self.fwnn1.check_initial("fwnn1.initial")?;
        self.fwnn2.network.validate("fwnn2.network")?;
        check::non_negative(self.fwnn2.rate, "fwnn2.rate")?;
        check::positive(self.fwnn2.radius, "fwnn2.radius")?;
        self.fwnn2.check_initial("fwnn2.initial")?;
        self.deadzone.validate()?;
        self.friction.validate()?;
        Ok(())
    }

    /// The boundary-layer width `phi` in use (0 means `sgn`).
    pub fn phi(&self) -> T {
        self.boundary_layer.width(self.gains.big_k2, self.dt_secs)
    }

    /// `c1 + 1/2 + rho1^2/kappa1`: `-dlam1/dy` at `w1 = 0`.
    pub fn c1_bar(&self) -> T {
        let g = &self.gains;
        g.c1 + c(0.5) + g.rho1 * g.rho1 / g.kappa1
    }

    /// The fast gains of the sliding-mode law other than the damping term,
    /// `K1 + rho2^2/kappa2 + K2/phi + gamma1` (`K2/phi` dropped when
    /// `phi = 0`), whatever the switches: the `F` of [`DampingScale::Rule`].
    pub fn sliding_fast_gains(&self) -> T {
        let g = &self.gains;
        let phi = self.phi();
        let k2phi = if phi > T::zero() {
            g.big_k2 / phi
        } else {
            T::zero()
        };
        g.big_k1 + g.rho2 * g.rho2 / g.kappa2 + k2phi + g.gamma1
    }

    /// The fast gains other than the damping term of the law these switches
    /// select: [`Self::sliding_fast_gains`] with sliding mode,
    /// `c2 + rho2^2/kappa2` without (the `F` of [`DampingScale::PerPresetRule`]
    /// and of the fast pole `1 - T (d2 c1_bar^2 + F)`).
    pub fn other_fast_gains(&self) -> T {
        let g = &self.gains;
        if self.switches.sliding_mode {
            self.sliding_fast_gains()
        } else {
            g.c2 + g.rho2 * g.rho2 / g.kappa2
        }
    }

    fn damping_rule_with(&self, fast: T) -> T {
        let cb = self.c1_bar();
        let d = (c::<T>(0.8) / self.dt_secs - fast) / (cb * cb);
        clamp(d, T::zero(), T::one())
    }

    /// The damping scale that [`DampingScale::Rule`] gives for this gain
    /// set: the same for every preset.
    pub fn damping_scale_rule(&self) -> T {
        self.damping_rule_with(self.sliding_fast_gains())
    }

    /// The damping scale that [`DampingScale::PerPresetRule`] gives for this
    /// configuration (depends on the switches).
    pub fn damping_scale_per_preset_rule(&self) -> T {
        self.damping_rule_with(self.other_fast_gains())
    }

    /// The damping scale `d2` in use.
    pub fn damping_scale(&self) -> T {
        match self.damping_scale {
            DampingScale::Rule => self.damping_scale_rule(),
            DampingScale::PerPresetRule => self.damping_scale_per_preset_rule(),
            DampingScale::Fixed(d) => d,
        }
    }
}
