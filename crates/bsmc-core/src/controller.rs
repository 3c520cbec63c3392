//! The n = 2 output-feedback backstepping sliding-mode controller
//! (MODEL.md section 5, paper sections 3.1-3.2) with its configuration.

use core::fmt;
use core::str::FromStr;

use nalgebra::{Vector1, Vector2};

use crate::deadzone::{
    Deadzone, DeadzoneBounds, DeadzoneConfig, DeadzoneEstimate, DeadzoneLaw, DeadzoneRates,
};
use crate::error::{check, ConfigError};
use crate::friction::{ElastoPlastic, FrictionEstimate, FrictionObserverConfig, FrictionRates};
use crate::fwnn::{FuzzyWaveletNetwork, FwnnWeights};
use crate::observer::{validate_observer_gains, StateObserver};
use crate::paper;
use crate::scalar::{c, clamp, sat, sgn, Real};

/// Which parts of the law are active. All 8 combinations work; the paper's
/// five are the [`Preset`]s.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Switches {
    /// Sliding surface `s = gamma1 w1 + w2` with `K1 s + K2 sat(s/phi)`; off:
    /// plain backstepping with `c2 w2`.
    pub sliding_mode: bool,
    /// Adaptive deadzone inverse; off: `V = V_d`.
    pub deadzone_compensation: bool,
    /// Friction observer and compensation `b_hat F_f_hat`; off: `F_f_hat = 0`.
    pub friction_compensation: bool,
}

/// The five controllers compared in the paper (MODEL.md section 6).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Preset {
    /// Backstepping only.
    Bc,
    /// Backstepping + sliding mode.
    Bsc,
    /// Backstepping + sliding mode + deadzone compensation.
    Bsdc,
    /// Backstepping + deadzone + friction compensation.
    Bdfc,
    /// Backstepping + sliding mode + deadzone + friction compensation (the proposed controller).
    Bsdfc,
}

impl Preset {
    /// All five, in the paper's order.
    pub const ALL: [Preset; 5] = [
        Preset::Bc,
        Preset::Bsc,
        Preset::Bsdc,
        Preset::Bdfc,
        Preset::Bsdfc,
    ];

    /// The switches of this preset.
    pub const fn switches(self) -> Switches {
        let (sm, dz, fr) = match self {
            Preset::Bc => (false, false, false),
            Preset::Bsc => (true, false, false),
            Preset::Bsdc => (true, true, false),
            Preset::Bdfc => (false, true, true),
            Preset::Bsdfc => (true, true, true),
        };
        Switches {
            sliding_mode: sm,
            deadzone_compensation: dz,
            friction_compensation: fr,
        }
    }

    /// Lower-case name (`"bsdfc"`).
    pub const fn name(self) -> &'static str {
        match self {
            Preset::Bc => "bc",
            Preset::Bsc => "bsc",
            Preset::Bsdc => "bsdc",
            Preset::Bdfc => "bdfc",
            Preset::Bsdfc => "bsdfc",
        }
    }
}

impl fmt::Display for Preset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Error of [`Preset::from_str`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct UnknownPreset;

impl fmt::Display for UnknownPreset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("unknown preset (expected one of bc, bsc, bsdc, bdfc, bsdfc)")
    }
}

impl core::error::Error for UnknownPreset {}

impl FromStr for Preset {
    type Err = UnknownPreset;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Preset::ALL
            .into_iter()
            .find(|p| p.name().eq_ignore_ascii_case(s))
            .ok_or(UnknownPreset)
    }
}

/// Controller gains, named by their MODEL.md symbols.
#[derive(Clone, Copy, Debug, PartialEq)]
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
    /// Observer gain `k1 > 0`.
    pub k1: T,
    /// Observer gain `k2 > 0`.
    pub k2: T,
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
            k1: c(100.0),
            k2: c(1200.0),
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
            k1: c(100.0),
            k2: c(800.0),
        }
    }

    fn validate(&self) -> Result<(), ConfigError> {
        check::positive(self.c1, "gains.c1")?;
        check::positive(self.c2, "gains.c2")?;
        check::positive(self.gamma1, "gains.gamma1")?;
        check::non_negative(self.big_k1, "gains.K1")?;
        check::non_negative(self.big_k2, "gains.K2")?;
        check::non_negative(self.rho1, "gains.rho1")?;
        check::positive(self.kappa1, "gains.kappa1")?;
        check::non_negative(self.rho2, "gains.rho2")?;
        check::positive(self.kappa2, "gains.kappa2")?;
        Ok(())
    }
}

/// Scale `d2` of the nonlinear damping term `d2 (dlam1/dy)^2 w2`.
#[derive(Clone, Copy, Debug, PartialEq)]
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
pub enum BoundaryLayer<T> {
    /// MODEL.md section 8 rule `phi = 4 K2 T`.
    Rule,
    /// A fixed width; `Width(0)` is the paper's literal `K2 sgn(s)`.
    Width(T),
}

/// What drives the observer's `x2_hat` channel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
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
/// [`Faults::measurement_rejected`]. After `max_rejections` consecutive
/// rejections the sample is accepted and the observer re-synchronised to it
/// (`x1_hat = y`), with [`Faults::observer_resync`]: a real jump (a fault
/// that cleared, a re-homed encoder) is not rejected forever.
#[derive(Clone, Copy, Debug, PartialEq)]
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
pub struct FwnnChannel<T, const P: usize, const M: usize> {
    /// Use this channel (channel 1 is off by default: `f1 = 0` for this link).
    pub enabled: bool,
    /// The network.
    pub network: FuzzyWaveletNetwork<T, P, M>,
    /// Adaptation rate `eta_theta >= 0`.
    pub rate: T,
    /// Projection radius `M_theta > 0`.
    pub radius: T,
}

/// The complete controller configuration. `M` is the number of fuzzy rules
/// (7 for the paper's rule set).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerConfig<T, const M: usize> {
    /// Sample period `T` (s).
    pub dt_secs: T,
    /// Active parts of the law.
    pub switches: Switches,
    /// Gains.
    pub gains: Gains<T>,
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

/// Adaptation rates of a printed gain set (MODEL.md section 8 table).
struct Rates {
    theta: f64,
    mr: f64,
    dr: f64,
    f: [f64; 4],
}

impl<T: Real> ControllerConfig<T, 7> {
    /// The simulation gain set (paper section 4.1) with the MODEL.md section 8
    /// defaults, at operating point `q0 = 0`.
    pub fn paper_simulation(preset: Preset) -> Self {
        Self::paper(
            preset,
            Gains::paper_simulation(),
            Rates {
                theta: 1000.0,
                mr: 10.0,
                dr: 30.0,
                f: [3e9, 3e10, 3e4, 3e3],
            },
        )
    }

    /// The experiment gain set (paper section 4.2) with the MODEL.md section 8
    /// defaults, at operating point `q0 = 0`.
    pub fn paper_experiment(preset: Preset) -> Self {
        Self::paper(
            preset,
            Gains::paper_experiment(),
            Rates {
                theta: 200.0,
                mr: 1.0,
                dr: 3.0,
                f: [9e7, 9e8, 9e2, 90.0],
            },
        )
    }

    fn paper(preset: Preset, gains: Gains<T>, r: Rates) -> Self {
        let [e0, e3, e4, ea] = r.f;
        Self {
            dt_secs: c(0.002),
            switches: preset.switches(),
            gains,
            damping_scale: DampingScale::Rule,
            boundary_layer: BoundaryLayer::Rule,
            v_max_volts: c(24.0),
            nominal: NominalPlant::scorbot(T::zero()),
            observer_drive: ObserverDrive::AppliedAcceleration,
            fault_output: FaultOutput::HoldLast,
            gate: MeasurementGate::default_gate(),
            fwnn1: FwnnChannel {
                enabled: false,
                network: FuzzyWaveletNetwork::paper(),
                rate: c(r.theta),
                radius: c(100.0),
            },
            fwnn2: FwnnChannel {
                enabled: true,
                network: FuzzyWaveletNetwork::paper(),
                rate: c(r.theta),
                radius: c(100.0),
            },
            deadzone: DeadzoneConfig {
                initial: Deadzone::paper().as_estimate(),
                bounds: DeadzoneBounds::default_bounds(),
                rates: DeadzoneRates {
                    eta_mr: c(r.mr),
                    eta_ml: c(r.mr),
                    eta_dr: c(r.dr),
                    eta_dl: c(r.dr),
                },
                law: DeadzoneLaw::Corrected,
                gate_rad: Some(c(1e-3)),
            },
            saturation_freeze: SaturationFreeze::AllLaws,
            gate_settle_samples: 10,
            friction: FrictionObserverConfig::nominal(
                &ElastoPlastic::paper(),
                FrictionRates {
                    eta_0: c(e0),
                    eta_3: c(e3),
                    eta_4: c(e4),
                    eta_alpha: c(ea),
                },
            ),
        }
    }
}

impl<T: Real, const M: usize> ControllerConfig<T, M> {
    /// Checks every field; the error names the first offending one.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check::positive(self.dt_secs, "controller.dt_secs")?;
        self.gains.validate()?;
        validate_observer_gains(self.gains.k1, self.gains.k2, self.dt_secs)?;
        if let DampingScale::Fixed(d) = self.damping_scale {
            check::non_negative(d, "controller.damping_scale")?;
        }
        if let BoundaryLayer::Width(w) = self.boundary_layer {
            check::non_negative(w, "controller.boundary_layer")?;
        }
        check::positive(self.v_max_volts, "controller.v_max_volts")?;
        check::non_negative(
            self.gate.innovation_limit_rad,
            "controller.innovation_limit_rad",
        )?;
        check::positive(self.nominal.b_hat, "nominal.b_hat")?;
        check::positive(self.nominal.b_u_hat, "nominal.b_u_hat")?;
        check::finite(self.nominal.q0_rad, "nominal.q0")?;
        self.fwnn1.network.validate("fwnn1.network")?;
        check::non_negative(self.fwnn1.rate, "fwnn1.rate")?;
        check::positive(self.fwnn1.radius, "fwnn1.radius")?;
        self.fwnn2.network.validate("fwnn2.network")?;
        check::non_negative(self.fwnn2.rate, "fwnn2.rate")?;
        check::positive(self.fwnn2.radius, "fwnn2.radius")?;
        self.deadzone.validate()?;
        self.friction.validate()?;
        Ok(())
    }

    /// The boundary-layer width `phi` in use (0 means `sgn`).
    pub fn phi(&self) -> T {
        match self.boundary_layer {
            BoundaryLayer::Rule => c::<T>(4.0) * self.gains.big_k2 * self.dt_secs,
            BoundaryLayer::Width(w) => w,
        }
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

/// The reference at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reference<T> {
    /// `y_d` (rad).
    pub y_d: T,
    /// `y_d'` (rad/s).
    pub y_d_dot: T,
    /// `y_d''` (rad/s^2).
    pub y_d_ddot: T,
}

/// Each term's share of the voltage, in volts. Before saturation,
/// `backstepping + sliding_mode + fwnn + friction + deadzone = v_unsaturated`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Terms<T> {
    /// Backstepping part of `V_d` (everything not listed below, incl. the
    /// observer-error and reference terms and `c2 w2` without sliding mode).
    pub backstepping: T,
    /// Sliding-mode terms `-gamma1 (...) - rho2 tanh(rho2 s/kappa2) - K1 s - K2 sat(s/phi)`, over `b_u_hat`.
    pub sliding_mode: T,
    /// Channel-2 FWNN compensation `-theta2^T xi2 / b_u_hat`.
    pub fwnn: T,
    /// Friction compensation `b_hat F_f_hat / b_u_hat`.
    pub friction: T,
    /// Deadzone inverse `V - V_d`.
    pub deadzone: T,
}

/// Fault flags of one step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Faults {
    /// The measurement or the reference was NaN or infinite: the step was
    /// rejected, the state left unchanged, the [`FaultOutput`] voltage returned.
    pub non_finite_input: bool,
    /// Finite inputs produced a non-finite intermediate (for example `1e300`
    /// rad): rejected the same way.
    pub numerical: bool,
    /// The voltage was clipped to `[-V_max, V_max]`.
    pub saturated: bool,
    /// The measurement failed the innovation gate ([`MeasurementGate`]):
    /// rejected like a non-finite one.
    pub measurement_rejected: bool,
    /// The observer was re-synchronised to the measurement after
    /// `max_rejections` consecutive rejections (the step itself ran normally).
    pub observer_resync: bool,
}

impl<T: Real> Reference<T> {
    /// A constant set point `y_d` (zero derivatives).
    pub fn constant(y_d: T) -> Self {
        Self {
            y_d,
            y_d_dot: T::zero(),
            y_d_ddot: T::zero(),
        }
    }
}

impl<T: Real> Default for Reference<T> {
    fn default() -> Self {
        Self::constant(T::zero())
    }
}

impl<T: Real> Terms<T> {
    /// All terms zero.
    pub fn zero() -> Self {
        let z = T::zero();
        Self {
            backstepping: z,
            sliding_mode: z,
            fwnn: z,
            friction: z,
            deadzone: z,
        }
    }
}

impl Faults {
    /// `true` if the step was rejected.
    pub fn rejected(&self) -> bool {
        self.non_finite_input || self.numerical || self.measurement_rejected
    }

    /// `true` if any flag is set.
    pub fn any(&self) -> bool {
        self.rejected() || self.saturated || self.observer_resync
    }
}

/// What one [`BacksteppingSmc::step`] returns.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutput<T> {
    /// The drive voltage to apply, in `[-V_max, V_max]` (V). Always finite.
    pub voltage: T,
    /// Desired deadzone output `V_d = a_d / b_u_hat` (V).
    pub v_desired: T,
    /// The voltage before saturation (V).
    pub v_unsaturated: T,
    /// Per-term breakdown (V).
    pub terms: Terms<T>,
    /// Tracking error `w1 = y - y_d` (rad).
    pub w1: T,
    /// Second error surface `w2 = x2_hat - lam1` (rad/s).
    pub w2: T,
    /// Sliding surface `s = gamma1 w1 + w2` (equals `w2` without sliding mode).
    pub s: T,
    /// Friction estimate `F_f_hat` used in this step (Nm).
    pub friction_hat: T,
    /// Fault flags.
    pub faults: Faults,
}

/// The estimator state of the controller. `Copy`, so a snapshot is cheap.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerState<T: Real, const M: usize> {
    /// State observer.
    pub observer: StateObserver<T>,
    /// Channel-1 FWNN weights.
    pub theta1: FwnnWeights<T, 1, M>,
    /// Channel-2 FWNN weights.
    pub theta2: FwnnWeights<T, 2, M>,
    /// Deadzone estimates.
    pub deadzone: DeadzoneEstimate<T>,
    /// Friction estimates and `z_hat`.
    pub friction: FrictionEstimate<T>,
    /// The last applied voltage (V).
    pub last_voltage: T,
    /// `false` until the first accepted step sets `x1_hat = y(0)`.
    pub initialized: bool,
    /// Samples the observer has run since it was last set to the
    /// measurement (the first step or a resync), saturating; the friction
    /// and deadzone gates wait for [`ControllerConfig::gate_settle_samples`].
    pub observer_age: u32,
}

impl<T: Real, const M: usize> ControllerState<T, M> {
    fn is_finite(&self) -> bool {
        let d = &self.deadzone;
        let f = &self.friction;
        [
            self.observer.x1_hat,
            self.observer.x2_hat,
            d.mr,
            d.ml,
            d.dmr,
            d.dml,
            f.sigma0,
            f.sigma3,
            f.sigma4,
            f.alpha,
            f.z,
            self.last_voltage,
        ]
        .iter()
        .all(|x| x.is_finite())
            && self.theta1.is_finite()
            && self.theta2.is_finite()
    }
}

/// A summary of the estimates, for logs and displays.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimates<T> {
    /// `x1_hat` (rad).
    pub x1_hat: T,
    /// `x2_hat` (rad/s).
    pub x2_hat: T,
    /// `||theta1||`.
    pub theta1_norm: T,
    /// `||theta2||`.
    pub theta2_norm: T,
    /// Deadzone estimates.
    pub deadzone: DeadzoneEstimate<T>,
    /// Friction estimates.
    pub friction: FrictionEstimate<T>,
}

/// The adaptive output-feedback backstepping sliding-mode controller.
///
/// `T` is the scalar (`f64` or `f32`), `M` the number of fuzzy rules.
/// Create it with [`BacksteppingSmc::new`], call [`BacksteppingSmc::step`]
/// once per sample period. `step` does not allocate, has no panicking path
/// and always returns a finite voltage in `[-V_max, V_max]`.
#[derive(Clone, Copy, Debug)]
pub struct BacksteppingSmc<T: Real, const M: usize> {
    cfg: ControllerConfig<T, M>,
    d2: T,
    phi: T,
    state: ControllerState<T, M>,
    /// Consecutive gate rejections (fault monitor, not estimator state).
    rejections: u32,
}

/// The virtual control `lam1` and its partial derivatives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VirtualControl<T> {
    /// `lam1` (rad/s).
    pub lam1: T,
    /// `dlam1/dy = -(c1 + 1/2) - (rho1^2/kappa1) sech^2(rho1 w1/kappa1)`; `dlam1/dyd = -dlam1/dy`.
    pub d_dy: T,
    /// `dlam1/dx1_hat = -theta1^T dxi1/dx1`.
    pub d_dx1_hat: T,
    /// `tanh(rho1 w1 / kappa1)`.
    pub tanh1: T,
}

impl<T: Real, const M: usize> BacksteppingSmc<T, M> {
    /// Validates `cfg` and creates the controller with the initial estimates.
    pub fn new(cfg: ControllerConfig<T, M>) -> Result<Self, ConfigError> {
        cfg.validate()?;
        let state = Self::initial_state(&cfg);
        Ok(Self {
            d2: cfg.damping_scale(),
            phi: cfg.phi(),
            cfg,
            state,
            rejections: 0,
        })
    }

    fn initial_state(cfg: &ControllerConfig<T, M>) -> ControllerState<T, M> {
        ControllerState {
            observer: StateObserver {
                x1_hat: T::zero(),
                x2_hat: T::zero(),
            },
            theta1: FwnnWeights::zeros(),
            theta2: FwnnWeights::zeros(),
            deadzone: cfg.deadzone.initial,
            friction: cfg.friction.initial,
            last_voltage: T::zero(),
            initialized: false,
            observer_age: 0,
        }
    }

    /// Back to the initial estimates; the next step sets `x1_hat = y`.
    pub fn reset(&mut self) {
        self.state = Self::initial_state(&self.cfg);
        self.rejections = 0;
    }

    /// The configuration.
    pub fn config(&self) -> &ControllerConfig<T, M> {
        &self.cfg
    }

    /// The damping scale `d2` in use.
    pub fn damping_scale(&self) -> T {
        self.d2
    }

    /// The boundary-layer width `phi` in use.
    pub fn boundary_layer(&self) -> T {
        self.phi
    }

    /// The full estimator state.
    pub fn state(&self) -> &ControllerState<T, M> {
        &self.state
    }

    /// Replaces the estimator state (for example to restore a snapshot). The
    /// state is projected into its bounds; a non-finite state is refused.
    pub fn set_state(&mut self, mut state: ControllerState<T, M>) -> Result<(), ConfigError> {
        if !state.is_finite() {
            return Err(ConfigError::NonFinite { field: "state" });
        }
        self.cfg.deadzone.bounds.project(&mut state.deadzone);
        self.cfg.friction.project(&mut state.friction);
        state.theta1.project(self.cfg.fwnn1.radius);
        state.theta2.project(self.cfg.fwnn2.radius);
        state.last_voltage = clamp(
            state.last_voltage,
            -self.cfg.v_max_volts,
            self.cfg.v_max_volts,
        );
        self.state = state;
        Ok(())
    }

    /// A summary of the estimates.
    pub fn estimates(&self) -> Estimates<T> {
        let s = &self.state;
        Estimates {
            x1_hat: s.observer.x1_hat,
            x2_hat: s.observer.x2_hat,
            theta1_norm: s.theta1.norm(),
            theta2_norm: s.theta2.norm(),
            deadzone: s.deadzone,
            friction: s.friction,
        }
    }

    /// The virtual control (39) and its partials, for tracking error `w1`,
    /// channel-1 FWNN output `th1xi1` and gradient `th1_grad` (w.r.t. `x1_hat`).
    #[inline]
    pub fn virtual_control(&self, w1: T, y_d_dot: T, th1xi1: T, th1_grad: T) -> VirtualControl<T> {
        let g = &self.cfg.gains;
        let half = c::<T>(0.5);
        let t1 = (g.rho1 * w1 / g.kappa1).tanh();
        let lam1 = -(g.c1 + half) * w1 - th1xi1 - g.rho1 * t1 + y_d_dot;
        let d_dy = -(g.c1 + half) - g.rho1 * g.rho1 / g.kappa1 * (T::one() - t1 * t1);
        VirtualControl {
            lam1,
            d_dy,
            d_dx1_hat: -th1_grad,
            tanh1: t1,
        }
    }

    /// The safe output of a rejected step.
    fn rejected(&self, faults: Faults) -> StepOutput<T> {
        let v = match self.cfg.fault_output {
            FaultOutput::HoldLast => self.state.last_voltage,
            FaultOutput::Zero => T::zero(),
        };
        let v = if v.is_finite() {
            clamp(v, -self.cfg.v_max_volts, self.cfg.v_max_volts)
        } else {
            T::zero()
        };
        let z = T::zero();
        StepOutput {
            voltage: v,
            v_desired: v,
            v_unsaturated: v,
            terms: Terms::zero(),
            w1: z,
            w2: z,
            s: z,
            friction_hat: z,
            faults,
        }
    }

    /// One control step at the current sample: measurement `y` (rad) and the
    /// reference. Returns the voltage to hold over the next period.
    ///
    /// If any input is non-finite, or finite inputs produce a non-finite
    /// intermediate, the state is left unchanged and the step returns the
    /// [`FaultOutput`] voltage (by default the last applied one) with
    /// [`Faults::non_finite_input`] or [`Faults::numerical`] set; the next
    /// finite input resumes normally.
    pub fn step(&mut self, y: T, reference: Reference<T>) -> StepOutput<T> {
        let Reference {
            y_d,
            y_d_dot,
            y_d_ddot,
        } = reference;
        if !(y.is_finite() && y_d.is_finite() && y_d_dot.is_finite() && y_d_ddot.is_finite()) {
            return self.rejected(Faults {
                non_finite_input: true,
                ..Faults::default()
            });
        }
        let mut next = self.state;
        if !next.initialized {
            next.observer = StateObserver {
                x1_hat: y,
                x2_hat: T::zero(),
            };
            next.initialized = true;
            next.observer_age = 0;
        }
        let gate = self.cfg.gate;
        let mut resync = false;
        if gate.innovation_limit_rad > T::zero()
            && (y - next.observer.x1_hat).abs() > gate.innovation_limit_rad
        {
            if self.rejections < gate.max_rejections {
                self.rejections = self.rejections.saturating_add(1);
                return self.rejected(Faults {
                    measurement_rejected: true,
                    ..Faults::default()
                });
            }
            next.observer.x1_hat = y;
            next.observer_age = 0;
            resync = true;
        }
        let (mut out, ok) = self.compute(y, reference, &mut next);
        if !(ok && next.is_finite()) {
            return self.rejected(Faults {
                numerical: true,
                ..Faults::default()
            });
        }
        self.rejections = 0;
        out.faults.observer_resync = resync;
        self.state = next;
        out
    }

    /// The law and all updates into `st` (a copy of the state). Returns the
    /// output and whether every output number is finite.
    #[inline]
    fn compute(
        &self,
        y: T,
        r: Reference<T>,
        st: &mut ControllerState<T, M>,
    ) -> (StepOutput<T>, bool) {
        let cfg = &self.cfg;
        let g = &cfg.gains;
        let sw = cfg.switches;
        let dt = cfg.dt_secs;
        let b_hat = cfg.nominal.b_hat;
        let b_u = cfg.nominal.b_u_hat;
        let x1h = st.observer.x1_hat;
        let x2h = st.observer.x2_hat;
        let e1 = x1h - cfg.nominal.q0_rad;

        // Channel-1 FWNN (off by default).
        let (xi1, th1xi1, th1_grad) = if cfg.fwnn1.enabled {
            let (xi, grad) = cfg.fwnn1.network.regressor_with_gradient(&Vector1::new(e1));
            let out = st.theta1.output(&xi);
            let gr = st.theta1.output_gradient(&grad).x;
            (Some(xi), out, gr)
        } else {
            (None, T::zero(), T::zero())
        };
        // Channel-2 FWNN.
        let xi2 = cfg.fwnn2.network.regressor(&Vector2::new(e1, x2h));
        let th2xi2 = if cfg.fwnn2.enabled {
            st.theta2.output(&xi2)
        } else {
            T::zero()
        };
        // Friction estimate at v_hat = x2_hat; h(v_hat) serves force, advance_z and adapt.
        let h_v = if sw.friction_compensation {
            cfg.friction.stribeck.h(x2h)
        } else {
            T::zero()
        };
        let f_hat = if sw.friction_compensation {
            st.friction.force_with_h(h_v, x2h)
        } else {
            T::zero()
        };

        let w1 = y - r.y_d;
        let x1t = y - x1h;
        let vc = self.virtual_control(w1, r.y_d_dot, th1xi1, th1_grad);
        let w2 = x2h - vc.lam1;
        let s = if sw.sliding_mode {
            g.gamma1 * w1 + w2
        } else {
            w2
        };
        // Channel drivers: channel 2 adapts on s (w2 without sliding mode);
        // channel 1 on gamma1 s + w1 (w1 without sliding mode).
        let driver1 = if sw.sliding_mode {
            g.gamma1 * s + w1
        } else {
            w1
        };

        let x1h_dot = x2h + g.k1 * x1t + th1xi1;
        // The channel-1 update this step applies (projected onto the ball),
        // and -dlam1/dtheta1 theta1' = xi1^T theta1' with that applied rate:
        // eta1 ||xi1||^2 driver1 inside the ball, (theta1+ - theta1)^T xi1 / T
        // when the projection acts. (While saturated with the freeze on, the
        // update is withheld afterwards; the voltage is clipped then, so the
        // term only decides how far beyond the limit the command lies.)
        let (theta1_next, xi1_theta1_dot) = match &xi1 {
            Some(xi) => {
                let mut next = st.theta1;
                next.add_scaled(xi, dt * cfg.fwnn1.rate * driver1);
                let rate_term = if next.project(cfg.fwnn1.radius) {
                    (next.output(xi) - th1xi1) / dt
                } else {
                    cfg.fwnn1.rate * xi.norm_squared() * driver1
                };
                (next, rate_term)
            }
            None => (st.theta1, T::zero()),
        };
        let omega2 = g.k2 * x1t + th2xi2
            - b_hat * f_hat
            - vc.d_dy * (x2h + th1xi1 - r.y_d_dot)
            - r.y_d_ddot
            - vc.d_dx1_hat * x1h_dot
            + xi1_theta1_dot;

        let damping = self.d2 * vc.d_dy * vc.d_dy * w2;
        let (a_sliding, a_rest) = if sw.sliding_mode {
            let half = c::<T>(0.5);
            let switching = if self.phi > T::zero() {
                sat(s / self.phi)
            } else {
                sgn(s)
            };
            let a_sm = -g.gamma1 * (w2 - (g.c1 + half) * w1 - g.rho1 * vc.tanh1)
                - g.rho2 * (g.rho2 * s / g.kappa2).tanh()
                - g.big_k1 * s
                - g.big_k2 * switching;
            (a_sm, -w1 - damping)
        } else {
            (
                T::zero(),
                -w1 - damping - g.c2 * w2 - g.rho2 * (g.rho2 * w2 / g.kappa2).tanh(),
            )
        };
        let a_d = -omega2 + a_sliding + a_rest;
        let v_d = a_d / b_u;

        let v = if sw.deadzone_compensation {
            st.deadzone.inverse(v_d)
        } else {
            v_d
        };
        let v_max = cfg.v_max_volts;
        let v_sat = clamp(v, -v_max, v_max);
        let saturated = v_sat != v;

        let terms = Terms {
            sliding_mode: a_sliding / b_u,
            fwnn: -th2xi2 / b_u,
            friction: b_hat * f_hat / b_u,
            deadzone: v - v_d,
            backstepping: (a_d - a_sliding + th2xi2 - b_hat * f_hat) / b_u,
        };
        let out = StepOutput {
            voltage: v_sat,
            v_desired: v_d,
            v_unsaturated: v,
            terms,
            w1,
            w2,
            s,
            friction_hat: f_hat,
            faults: Faults {
                saturated,
                ..Faults::default()
            },
        };
        if !(v.is_finite() && a_d.is_finite() && s.is_finite()) {
            return (out, false);
        }

        // ---- updates, all from the quantities at this instant ----
        let applied = if sw.deadzone_compensation {
            st.deadzone.model(v_sat)
        } else {
            v_sat
        };
        let drive = match cfg.observer_drive {
            ObserverDrive::AppliedAcceleration => b_u * applied,
            ObserverDrive::DesiredAcceleration => a_d,
        };
        let x2h_dot = drive + g.k2 * x1t + th2xi2 - b_hat * f_hat;

        // Adaptation: held while saturated (SaturationFreeze); the friction
        // and deadzone laws also wait for a settled observer whose innovation
        // is inside their gate (MODEL.md section 8).
        let hold_fwnn_friction = saturated && cfg.saturation_freeze.freezes_fwnn_and_friction();
        let hold_deadzone = saturated && cfg.saturation_freeze.freezes_deadzone();
        let settled = st.observer_age >= cfg.gate_settle_samples;
        if !hold_fwnn_friction {
            st.theta1 = theta1_next;
            if cfg.fwnn2.enabled {
                st.theta2.add_scaled(&xi2, dt * cfg.fwnn2.rate * s);
                st.theta2.project(cfg.fwnn2.radius);
            }
        }
        if sw.friction_compensation {
            // z_hat advances with the estimates of this instant, before they adapt
            let mut z = st.friction;
            z.advance_z_with_h(h_v, x2h, dt);
            if settled && !hold_fwnn_friction && x1t.abs() < cfg.friction.gate_rad {
                cfg.friction.adapt_with_h(&mut st.friction, h_v, x2h, s, dt);
            }
            st.friction.z = z.z;
        }
        let deadzone_gate_open = match cfg.deadzone.gate_rad {
            Some(gate) => settled && x1t.abs() < gate,
            None => true,
        };
        if sw.deadzone_compensation && !hold_deadzone && deadzone_gate_open {
            cfg.deadzone
                .adapt(&mut st.deadzone, v_d >= T::zero(), v_sat, s, dt);
        }
        st.observer.advance((x1h_dot, x2h_dot), dt);
        st.observer_age = st.observer_age.saturating_add(1);
        st.last_voltage = v_sat;
        (out, true)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::indexing_slicing)]
mod tests {
    use super::*;

    #[test]
    fn presets_round_trip_names() {
        for p in Preset::ALL {
            assert_eq!(p.name().parse::<Preset>().unwrap(), p);
        }
        assert!("bsdfx".parse::<Preset>().is_err());
    }

    #[test]
    fn damping_rule_matches_model_md() {
        let sim = ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc);
        let exp = ControllerConfig::<f64, 7>::paper_experiment(Preset::Bsdfc);
        assert!(
            (sim.damping_scale() - 0.373).abs() < 0.005,
            "{}",
            sim.damping_scale()
        );
        assert!(
            (exp.damping_scale() - 0.042).abs() < 0.003,
            "{}",
            exp.damping_scale()
        );
        assert!((sim.phi() - 0.002).abs() < 1e-12);
    }

    #[test]
    fn default_damping_scale_is_one_value_per_gain_set() {
        type Cfg = ControllerConfig<f64, 7>;
        for (name, make, rule) in [
            (
                "simulation",
                Cfg::paper_simulation as fn(Preset) -> Cfg,
                0.373,
            ),
            (
                "experiment",
                Cfg::paper_experiment as fn(Preset) -> Cfg,
                0.042,
            ),
        ] {
            let reference = make(Preset::Bsdfc);
            // section 8 rule with the sliding-mode fast gains, by hand
            let g = &reference.gains;
            let cb = g.c1 + 0.5 + g.rho1 * g.rho1 / g.kappa1;
            let fast = g.big_k1 + g.rho2 * g.rho2 / g.kappa2 + 1.0 / (4.0 * 0.002) + g.gamma1;
            let by_hand = ((0.8 / 0.002 - fast) / (cb * cb)).clamp(0.0, 1.0);
            assert!((by_hand - rule).abs() < 0.003, "{name}: {by_hand}");
            for p in Preset::ALL {
                let cfg = make(p);
                assert_eq!(cfg.damping_scale, DampingScale::Rule, "{name}/{p}");
                let ctl = BacksteppingSmc::new(cfg).unwrap();
                assert!(
                    (ctl.damping_scale() - by_hand).abs() <= 1e-12,
                    "{name}/{p}: d2 {} vs {by_hand}",
                    ctl.damping_scale()
                );
            }
            // the per-preset rule stays reachable and differs without sliding mode
            let mut bc = make(Preset::Bc);
            bc.damping_scale = DampingScale::PerPresetRule;
            assert!(
                bc.damping_scale() > by_hand,
                "{name}: {}",
                bc.damping_scale()
            );
        }
    }

    /// A BSDFC controller with the channel-1 FWNN on, `theta1` on the
    /// surface of its ball, pointing along `xi1`, so that the update
    /// (`eta xi1 (gamma1 s + w1)`, outward for the state below) is removed by
    /// the projection. `radius` is the projection radius.
    fn channel1_on_its_ball(radius: f64) -> (BacksteppingSmc<f64, 7>, Reference<f64>, f64) {
        let mut cfg = ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc);
        cfg.fwnn1.enabled = true;
        cfg.fwnn1.network = FuzzyWaveletNetwork::matched([5e-3]);
        cfg.fwnn1.radius = radius;
        let mut ctl = BacksteppingSmc::new(cfg).unwrap();
        let y = 1e-3;
        let xi = cfg.fwnn1.network.regressor(&Vector1::new(y));
        let mut th = FwnnWeights::<f64, 1, 7>::zeros();
        th.add_scaled(&xi, 1.0);
        let n = th.norm();
        th.phi *= 1e-3 / n;
        th.wf *= 1e-3 / n; // norm 1e-3, along xi1
        let mut st = *ctl.state();
        st.initialized = true;
        st.observer.x1_hat = y;
        st.observer.x2_hat = 0.0;
        st.theta1 = th;
        ctl.set_state(st).unwrap();
        (ctl, Reference::constant(0.0), y)
    }

    #[test]
    fn omega2_uses_the_projected_channel1_update() {
        // On the ball (radius 1e-3) the outward update is projected away;
        // with radius 1 the same state is inside and the update applies.
        let (mut on_ball, r, y) = channel1_on_its_ball(1e-3);
        let (mut inside, _, _) = channel1_on_its_ball(1.0);
        let dt = on_ball.config().dt_secs;
        let b_u = on_ball.config().nominal.b_u_hat;
        let net = on_ball.config().fwnn1.network;
        let xi = net.regressor(&Vector1::new(y));
        let before = on_ball.state().theta1;
        assert!((before.norm() - 1e-3).abs() < 1e-15);
        let a = on_ball.step(y, r);
        let b = inside.step(y, r);
        assert!(
            !a.faults.saturated && !b.faults.saturated,
            "{} {}",
            a.v_unsaturated,
            b.v_unsaturated
        );
        // -dlam1/dtheta1 theta1' from the update each controller applied
        let applied =
            |after: &FwnnWeights<f64, 1, 7>| (after.output(&xi) - before.output(&xi)) / dt;
        let rate_on_ball = applied(&on_ball.state().theta1);
        let rate_inside = applied(&inside.state().theta1);
        assert!(rate_inside > 1e-3, "the update is outward: {rate_inside}");
        assert!(rate_on_ball.abs() < 1e-6 * rate_inside, "{rate_on_ball}");
        // theta1 enters nothing else differently: a_d = -Omega2 + ..., so the
        // voltages differ by exactly the difference of the applied rates
        let expected = -(rate_on_ball - rate_inside) / b_u;
        let got = a.v_desired - b.v_desired;
        assert!(
            (got - expected).abs() <= 1e-6 * expected.abs(),
            "V_d difference {got} vs {expected} from the applied updates"
        );
    }

    #[test]
    fn gates_stay_shut_right_after_a_resync() {
        // Re-homed encoder: measurement and reference jump by 0.3 rad; after
        // `max_rejections` rejected samples the observer resyncs (x1_hat = y,
        // so |y - x1_hat| = 0). Neither the friction nor the deadzone laws may
        // adapt on that sample or the ones right after it.
        let run = |settle: u32| {
            let mut cfg = ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc);
            cfg.gate_settle_samples = settle;
            let mut ctl = BacksteppingSmc::new(cfg).unwrap();
            let at = |k: usize, offset: f64| {
                let t = k as f64 * 0.002;
                let y = offset + 2e-4 * (3.0 * t).sin();
                let r = Reference {
                    y_d: offset + 2e-4 * (3.0 * t).sin() + 1e-4,
                    y_d_dot: 6e-4 * (3.0 * t).cos(),
                    y_d_ddot: -1.8e-3 * (3.0 * t).sin(),
                };
                (y, r)
            };
            let mut k = 0;
            for _ in 0..300 {
                let (y, r) = at(k, 0.0);
                assert!(!ctl.step(y, r).faults.any());
                k += 1;
            }
            let mut resync_at = None;
            let mut changes = Vec::new();
            for _ in 0..40 {
                let (y, r) = at(k, 0.3);
                let before = *ctl.state();
                let out = ctl.step(y, r);
                assert!(!out.faults.saturated);
                if out.faults.observer_resync {
                    resync_at = Some(changes.len());
                }
                let after = ctl.state();
                let f = |e: &FrictionEstimate<f64>| (e.sigma0, e.sigma3, e.sigma4, e.alpha);
                changes.push((
                    f(&before.friction) != f(&after.friction),
                    before.deadzone != after.deadzone,
                ));
                k += 1;
            }
            let i = resync_at.unwrap();
            (changes, i)
        };
        let (changes, i) = run(10);
        assert_eq!(i, 25);
        // the resync sample and the next nine: both gates shut
        for (j, c) in changes[i..i + 10].iter().enumerate() {
            assert_eq!(*c, (false, false), "sample {j} after the resync");
        }
        // without the wait the gates open on the resync's say-so (the test can fail)
        let (changes, i) = run(0);
        assert!(changes[i].0 && changes[i].1, "{:?}", changes[i]);
        assert!(changes[i + 1].0 && changes[i + 1].1, "{:?}", changes[i + 1]);
    }

    #[test]
    fn dlam1_dy_matches_central_difference() {
        for cfg in [
            ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc),
            ControllerConfig::paper_experiment(Preset::Bsc),
        ] {
            let ctl = BacksteppingSmc::new(cfg).unwrap();
            for k in -200..=200 {
                let w1 = k as f64 * 1e-3;
                let h = 1e-7;
                let fd = (ctl.virtual_control(w1 + h, 0.3, 0.0, 0.0).lam1
                    - ctl.virtual_control(w1 - h, 0.3, 0.0, 0.0).lam1)
                    / (2.0 * h);
                let a = ctl.virtual_control(w1, 0.3, 0.0, 0.0).d_dy;
                assert!((fd - a).abs() <= 1e-7 * a.abs(), "w1={w1}: {fd} vs {a}");
            }
        }
    }

    #[test]
    fn dlam1_dx1hat_matches_central_difference() {
        // lam1 depends on x1_hat through theta1^T xi1(x1_hat - q0).
        let mut cfg = ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc);
        cfg.fwnn1.enabled = true;
        cfg.fwnn1.network = FuzzyWaveletNetwork::matched([5e-3]);
        let ctl = BacksteppingSmc::new(cfg).unwrap();
        let mut th = FwnnWeights::<f64, 1, 7>::zeros();
        for (k, p) in th.phi.iter_mut().enumerate() {
            *p = 0.5 * k as f64 - 1.0;
        }
        th.wf[0] = 2.0;
        let net = &ctl.config().fwnn1.network;
        let lam = |x1h: f64| {
            let xi = net.regressor(&Vector1::new(x1h));
            ctl.virtual_control(1e-3, 0.0, th.output(&xi), 0.0).lam1
        };
        for k in -50..=50 {
            let x = k as f64 * 1.5e-4;
            let (_, grad) = net.regressor_with_gradient(&Vector1::new(x));
            let a = ctl
                .virtual_control(1e-3, 0.0, 0.0, th.output_gradient(&grad).x)
                .d_dx1_hat;
            let h = 1e-8;
            let fd = (lam(x + h) - lam(x - h)) / (2.0 * h);
            assert!((fd - a).abs() <= 1e-5 * (1.0 + a.abs()), "{fd} vs {a}");
        }
    }

    #[test]
    fn all_eight_switch_combinations_step() {
        for bits in 0..8u8 {
            let mut cfg = ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc);
            cfg.switches = Switches {
                sliding_mode: bits & 1 != 0,
                deadzone_compensation: bits & 2 != 0,
                friction_compensation: bits & 4 != 0,
            };
            let mut ctl = BacksteppingSmc::new(cfg).unwrap();
            for k in 0..100 {
                let t = k as f64 * 0.002;
                let out = ctl.step(
                    1e-3 * t.sin(),
                    Reference {
                        y_d: 0.005 * (1.2566 * t).sin(),
                        y_d_dot: 0.0,
                        y_d_ddot: 0.0,
                    },
                );
                assert!(out.voltage.is_finite() && out.voltage.abs() <= 24.0);
                let sum = out.terms.backstepping
                    + out.terms.sliding_mode
                    + out.terms.fwnn
                    + out.terms.friction
                    + out.terms.deadzone;
                assert!(
                    (sum - out.v_unsaturated).abs() <= 1e-9 * (1.0 + sum.abs()),
                    "terms add up"
                );
                if !cfg.switches.sliding_mode {
                    assert_eq!(out.terms.sliding_mode, 0.0);
                    assert_eq!(out.s, out.w2);
                }
            }
        }
    }

    #[test]
    fn validate_names_fields() {
        let base = ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc);
        let mut c = base;
        c.dt_secs = 0.0;
        assert_eq!(
            BacksteppingSmc::new(c).unwrap_err().field(),
            "controller.dt_secs"
        );
        let mut c = base;
        c.gains.c1 = -1.0;
        assert_eq!(
            BacksteppingSmc::new(c).unwrap_err(),
            ConfigError::NotPositive { field: "gains.c1" }
        );
        let mut c = base;
        c.gains.big_k2 = f64::NAN;
        assert_eq!(
            BacksteppingSmc::new(c).unwrap_err(),
            ConfigError::NonFinite { field: "gains.K2" }
        );
        let mut c = base;
        c.gains.k2 = -5.0;
        assert_eq!(
            BacksteppingSmc::new(c).unwrap_err(),
            ConfigError::ObserverNotHurwitz
        );
        let mut c = base;
        c.gains.k1 = 5000.0;
        assert_eq!(
            BacksteppingSmc::new(c).unwrap_err(),
            ConfigError::ObserverUnstableAtSamplePeriod
        );
        let mut c = base;
        c.deadzone.bounds.mr = (1.5, 0.5);
        assert_eq!(
            BacksteppingSmc::new(c).unwrap_err(),
            ConfigError::InvertedBounds {
                field: "deadzone.mr_bounds"
            }
        );
        let mut c = base;
        c.friction.rates.eta_0 = -1.0;
        assert_eq!(
            BacksteppingSmc::new(c).unwrap_err(),
            ConfigError::Negative {
                field: "adaptation.eta_0"
            }
        );
        let mut c = base;
        c.deadzone.initial.dmr = 2.0;
        assert_eq!(
            BacksteppingSmc::new(c).unwrap_err(),
            ConfigError::OutsideBounds {
                field: "deadzone.dmr"
            }
        );
        let mut c = base;
        c.fwnn2.network.rules[3][1].dilation = 0.0;
        assert_eq!(
            BacksteppingSmc::new(c).unwrap_err().field(),
            "fwnn2.network"
        );
        let mut c = base;
        c.fwnn2.network.rules[2][0].dilation = -0.5;
        assert_eq!(
            BacksteppingSmc::new(c).unwrap_err(),
            ConfigError::NotPositive {
                field: "fwnn2.network"
            }
        );
        let mut c = base;
        c.fwnn1.radius = 0.0;
        assert_eq!(BacksteppingSmc::new(c).unwrap_err().field(), "fwnn1.radius");
        let mut c = base;
        c.fwnn2.radius = -1.0;
        assert_eq!(BacksteppingSmc::new(c).unwrap_err().field(), "fwnn2.radius");
        let mut c = base;
        c.fwnn1.rate = -1.0;
        assert_eq!(BacksteppingSmc::new(c).unwrap_err().field(), "fwnn1.rate");
        let mut c = base;
        c.deadzone.gate_rad = Some(-1e-3);
        assert_eq!(
            BacksteppingSmc::new(c).unwrap_err().field(),
            "deadzone.gate_rad"
        );
        let mut c = base;
        c.v_max_volts = f64::INFINITY;
        assert_eq!(
            BacksteppingSmc::new(c).unwrap_err().field(),
            "controller.v_max_volts"
        );
    }

    #[test]
    fn non_finite_input_leaves_state_unchanged_and_holds() {
        let mut ctl =
            BacksteppingSmc::new(ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc))
                .unwrap();
        let r = Reference {
            y_d: 0.001,
            y_d_dot: 0.0,
            y_d_ddot: 0.0,
        };
        let first = ctl.step(0.0, r);
        let before = *ctl.state();
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let out = ctl.step(bad, r);
            assert!(out.faults.non_finite_input);
            assert_eq!(out.voltage, first.voltage, "holds the last voltage");
            assert_eq!(*ctl.state(), before);
            let out = ctl.step(0.0, Reference { y_d: bad, ..r });
            assert!(out.faults.non_finite_input);
            assert_eq!(*ctl.state(), before);
        }
        let out = ctl.step(1e300, r);
        assert!(out.voltage.is_finite() && out.voltage.abs() <= 24.0);
        let mut ctl2 =
            BacksteppingSmc::new(ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc))
                .unwrap();
        ctl2.step(0.0, r);
        // resumes: the next good step is the one an undisturbed controller takes
        let mut clean =
            BacksteppingSmc::new(ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc))
                .unwrap();
        clean.step(0.0, r);
        ctl2.step(f64::NAN, r);
        assert_eq!(ctl2.step(1e-4, r), clean.step(1e-4, r));
    }

    #[test]
    fn reset_restores_initial_state() {
        let cfg = ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc);
        let mut ctl = BacksteppingSmc::new(cfg).unwrap();
        let fresh = *ctl.state();
        for k in 0..50 {
            ctl.step(1e-4 * k as f64, Reference::default());
        }
        assert_ne!(*ctl.state(), fresh);
        ctl.reset();
        assert_eq!(*ctl.state(), fresh);
    }

    #[test]
    fn innovation_gate_rejects_spikes_and_resyncs_after_a_real_jump() {
        let cfg = ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc);
        let mut ctl = BacksteppingSmc::new(cfg).unwrap();
        let r = Reference::constant(0.0);
        for _ in 0..10 {
            ctl.step(0.0, r);
        }
        let before = *ctl.state();
        let held = ctl.state().last_voltage;
        // a single spike is rejected, nothing changes, the voltage is held
        let out = ctl.step(0.5, r);
        assert!(out.faults.measurement_rejected && out.faults.rejected());
        assert_eq!(out.voltage, held);
        assert_eq!(*ctl.state(), before);
        // normal samples resume as if the spike never happened
        let mut twin = BacksteppingSmc::new(cfg).unwrap();
        for _ in 0..10 {
            twin.step(0.0, r);
        }
        assert_eq!(ctl.step(1e-5, r), twin.step(1e-5, r));
        // a persistent jump: 25 rejections, then the observer follows it
        let mut flags = Vec::new();
        for _ in 0..30 {
            flags.push(ctl.step(0.5, r).faults);
        }
        assert!(flags[..25].iter().all(|f| f.measurement_rejected));
        assert!(flags[25].observer_resync && !flags[25].rejected());
        assert!(flags[26..].iter().all(|f| !f.rejected()));
        assert!((ctl.estimates().x1_hat - 0.5).abs() < 0.05);
        // disabled gate: nothing is rejected
        let mut c2 = cfg;
        c2.gate = MeasurementGate::disabled();
        let mut open = BacksteppingSmc::new(c2).unwrap();
        open.step(0.0, r);
        assert!(!open.step(0.5, r).faults.rejected());
    }
}
