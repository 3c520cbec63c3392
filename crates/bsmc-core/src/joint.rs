//! A configuration for any joint: [`ControllerConfig::for_joint`] fills every
//! field the user does not give with the MODEL.md section 8 defaults derived
//! for that joint, and [`FuzzyWaveletNetwork::over_range`] lays the FWNN's
//! rules over the joint's working range.
//!
//! The paper's two gain sets ([`ControllerConfig::paper_simulation`],
//! [`ControllerConfig::paper_experiment`]) are this construction for the
//! Scorbot link, with the printed network and the rate table of MODEL.md
//! section 8 in place of the derived ones.

use crate::config::{
    BoundaryLayer, ControllerConfig, DampingScale, FaultOutput, FwnnChannel, Gains,
    MeasurementGate, NominalPlant, ObserverDrive, ObserverGains, SaturationFreeze,
};
use crate::deadzone::{Deadzone, DeadzoneBounds, DeadzoneConfig, DeadzoneLaw, DeadzoneRates};
use crate::error::{check, ConfigError};
use crate::friction::{ElastoPlastic, FrictionObserverConfig, FrictionRates};
use crate::fwnn::{FuzzyWaveletNetwork, FwnnWeights, Membership, MembershipShape};
use crate::linear::{largest_stable, Knob, LinearizationOptions};
use crate::preset::Preset;
use crate::scalar::{c, Real};

/// The range a joint works over around its operating point: the FWNN's
/// rules are laid over it and the gates scale with it.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct WorkingRange<T> {
    /// Largest excursion `|y - q0|` (rad) of the motion the joint makes.
    pub position_rad: T,
    /// Largest speed `|y'|` (rad/s).
    pub velocity_rad_s: T,
}

impl<T: Real> WorkingRange<T> {
    /// The range of a sine `amplitude sin(frequency t)`: `amplitude`, and
    /// `amplitude * frequency` for the speed.
    pub fn sine(amplitude_rad: T, frequency_rad_s: T) -> Self {
        Self {
            position_rad: amplitude_rad,
            velocity_rad_s: amplitude_rad * frequency_rad_s,
        }
    }

    /// The paper's range: its 5 mrad sine at 1.2566 rad/s.
    pub fn paper() -> Self {
        Self::sine(c(PAPER_AMPLITUDE_RAD), c(PAPER_FREQUENCY_RAD_S))
    }
}

/// What [`ControllerConfig::for_joint`] is built from: the joint's sample
/// period, its nominal plant, the gains, the voltage limit, the working
/// range and the preset. Everything else is derived.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct JointSpec<T> {
    /// Sample period `T` (s).
    pub dt_secs: T,
    /// Nominal `b_hat = 1/J`, `b_u_hat = K_u/J` and operating point `q0`
    /// (what `bsmc identify` estimates: `b_u_hat` is its `b_u`, and `J`
    /// any consistent choice).
    pub nominal: NominalPlant<T>,
    /// Nominal friction (Nm; `F_c`, `F_s`, `sigma2` from `bsmc identify`,
    /// `sigma0`, `sigma1` from a presliding test or the paper's values).
    pub friction: ElastoPlastic<T>,
    /// Nominal deadzone (the initial estimates; the bounds are set around it).
    pub deadzone: Deadzone<T>,
    /// The law's gains.
    pub gains: Gains<T>,
    /// The state observer's gains.
    pub observer: ObserverGains<T>,
    /// Output saturation `V_max` (V).
    pub v_max_volts: T,
    /// The working range.
    pub range: WorkingRange<T>,
    /// Which parts of the law are on.
    pub preset: Preset,
}

impl<T: Real> JointSpec<T> {
    /// The paper's Scorbot link at `q0 = 0` with the simulation gain set
    /// (section 4.1) and `V_max = 24 V`.
    pub fn paper_simulation(preset: Preset) -> Self {
        Self {
            dt_secs: c(0.002),
            nominal: NominalPlant::scorbot(T::zero()),
            friction: ElastoPlastic::paper(),
            deadzone: Deadzone::paper(),
            gains: Gains::paper_simulation(),
            observer: ObserverGains::paper_simulation(),
            v_max_volts: c(24.0),
            range: WorkingRange::paper(),
            preset,
        }
    }

    /// [`JointSpec::paper_simulation`] with the experiment gain set (section 4.2).
    pub fn paper_experiment(preset: Preset) -> Self {
        Self {
            gains: Gains::paper_experiment(),
            observer: ObserverGains::paper_experiment(),
            ..Self::paper_simulation(preset)
        }
    }

    /// The same joint in another precision: a spec written in `f64` from a
    /// data sheet or `bsmc identify`, for an `f32` controller
    /// (`spec.cast::<f32>()`).
    pub fn cast<U: Real>(&self) -> JointSpec<U> {
        let f = |x: T| -> U { c(x.to_subset().unwrap_or(f64::NAN)) };
        let fr = &self.friction;
        let g = &self.gains;
        JointSpec {
            dt_secs: f(self.dt_secs),
            nominal: NominalPlant {
                b_hat: f(self.nominal.b_hat),
                b_u_hat: f(self.nominal.b_u_hat),
                q0_rad: f(self.nominal.q0_rad),
            },
            friction: ElastoPlastic {
                sigma0: f(fr.sigma0),
                sigma1: f(fr.sigma1),
                sigma2: f(fr.sigma2),
                stribeck: crate::friction::Stribeck {
                    f_c: f(fr.stribeck.f_c),
                    f_s: f(fr.stribeck.f_s),
                    v_s: f(fr.stribeck.v_s),
                },
                z_ba: f(fr.z_ba),
                adhesion: fr.adhesion,
            },
            deadzone: Deadzone {
                m_r: f(self.deadzone.m_r),
                m_l: f(self.deadzone.m_l),
                d_r_volts: f(self.deadzone.d_r_volts),
                d_l_volts: f(self.deadzone.d_l_volts),
            },
            gains: Gains {
                c1: f(g.c1),
                c2: f(g.c2),
                gamma1: f(g.gamma1),
                big_k1: f(g.big_k1),
                big_k2: f(g.big_k2),
                rho1: f(g.rho1),
                kappa1: f(g.kappa1),
                rho2: f(g.rho2),
                kappa2: f(g.kappa2),
            },
            observer: ObserverGains {
                k1: f(self.observer.k1),
                k2: f(self.observer.k2),
            },
            v_max_volts: f(self.v_max_volts),
            range: WorkingRange {
                position_rad: f(self.range.position_rad),
                velocity_rad_s: f(self.range.velocity_rad_s),
            },
            preset: self.preset,
        }
    }

    fn validate(&self) -> Result<(), ConfigError> {
        check::positive(self.dt_secs, "dt_secs")?;
        check::positive(self.nominal.b_hat, "nominal.b_hat")?;
        check::positive(self.nominal.b_u_hat, "nominal.b_u_hat")?;
        check::finite(self.nominal.q0_rad, "nominal.q0_rad")?;
        check::positive(self.v_max_volts, "v_max_volts")?;
        check::positive(self.range.position_rad, "range.position_rad")?;
        check::positive(self.range.velocity_rad_s, "range.velocity_rad_s")?;
        self.friction.validate()?;
        check::positive(self.deadzone.m_r, "deadzone.m_r")?;
        check::positive(self.deadzone.m_l, "deadzone.m_l")?;
        check::non_negative(self.deadzone.d_r_volts, "deadzone.d_r_volts")?;
        check::non_positive(self.deadzone.d_l_volts, "deadzone.d_l_volts")?;
        Ok(())
    }
}

/// The paper's reference sine: amplitude (rad) and angular frequency (rad/s).
const PAPER_AMPLITUDE_RAD: f64 = 5e-3;
const PAPER_FREQUENCY_RAD_S: f64 = 1.2566;
/// `eta_theta` of the paper's simulation gain set (MODEL.md section 8 table).
const PAPER_ETA_THETA: f64 = 1000.0;

/// The fraction of the FWNN rate's stability ceiling that
/// [`ControllerConfig::for_joint`] takes. The paper's tuned rates are 0.21
/// (simulation gains: 1000 of a ceiling of 4,747 with the printed network at
/// 500 Hz) and 0.30 (experiment gains: 200 of 666) of theirs
/// (`tests/custom_joint.rs` in bsmc-sim measures both): a quarter sits
/// between them.
pub const FWNN_CEILING_FRACTION: f64 = 0.25;

/// Adaptation rates of a gain set (what MODEL.md section 8 tabulates).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Rates<T> {
    pub eta_theta: T,
    pub eta_m: T,
    pub eta_d: T,
    pub friction: FrictionRates<T>,
}

impl<T: Real> Rates<T> {
    /// The simulation gain set's table (tuned on the Scorbot link at 500 Hz).
    pub(crate) fn paper_simulation() -> Self {
        Self {
            eta_theta: c(PAPER_ETA_THETA),
            eta_m: c(10.0),
            eta_d: c(30.0),
            friction: FrictionRates {
                eta_0: c(3e9),
                eta_3: c(3e10),
                eta_4: c(3e4),
                eta_alpha: c(3e3),
            },
        }
    }

    /// The experiment gain set's table.
    pub(crate) fn paper_experiment() -> Self {
        Self {
            eta_theta: c(200.0),
            eta_m: c(1.0),
            eta_d: c(3.0),
            friction: FrictionRates {
                eta_0: c(9e7),
                eta_3: c(9e8),
                eta_4: c(9e2),
                eta_alpha: c(90.0),
            },
        }
    }
}

impl<T: Real> ControllerConfig<T, 7> {
    /// The simulation gain set (paper section 4.1) with the MODEL.md section 8
    /// defaults, at operating point `q0 = 0`: [`ControllerConfig::for_joint`]'s
    /// construction for [`JointSpec::paper_simulation`], with the printed
    /// network and the rate table of MODEL.md section 8 (tuned on this link)
    /// in place of the derived ones.
    pub fn paper_simulation(preset: Preset) -> Self {
        Self::paper(
            JointSpec::paper_simulation(preset),
            Rates::paper_simulation(),
        )
    }

    /// The experiment gain set (paper section 4.2) with the MODEL.md section 8
    /// defaults, at operating point `q0 = 0` (built as
    /// [`ControllerConfig::paper_simulation`] is).
    pub fn paper_experiment(preset: Preset) -> Self {
        Self::paper(
            JointSpec::paper_experiment(preset),
            Rates::paper_experiment(),
        )
    }

    fn paper(spec: JointSpec<T>, rates: Rates<T>) -> Self {
        let mut cfg = Self::derived(&spec, rates, FuzzyWaveletNetwork::paper());
        cfg.fwnn1.network = FuzzyWaveletNetwork::paper();
        cfg.fwnn1.radius = c(100.0);
        cfg.fwnn2.radius = c(100.0);
        cfg
    }
}

impl<T: Real, const M: usize> ControllerConfig<T, M> {
    /// The configuration of a joint that is not the paper's: everything not
    /// in `spec` is the MODEL.md section 8 default, derived for this joint.
    ///
    /// - **Damping scale, boundary layer**: the section 8 rules
    ///   ([`DampingScale::Rule`], [`BoundaryLayer::Rule`]), which already
    ///   depend on the period and the gains.
    /// - **FWNN**: both channels [`FuzzyWaveletNetwork::over_range`] the
    ///   working range (channel 1, `x1_hat - q0`, off as for the link);
    ///   projection radius `M_theta = 100 b_u_hat V_max / 171.5`, the
    ///   paper's 100 scaled to the acceleration this drive can give (the
    ///   Scorbot's `b_u_hat V_max` is 171.5 rad/s^2).
    /// - **FWNN rate**: [`FWNN_CEILING_FRACTION`] of the largest rate for
    ///   which the linearised sampled loop ([`crate::analyze`]) is stable.
    /// - **Deadzone and friction rates**: the paper's simulation table,
    ///   scaled so that each law adapts, in acceleration units and relative
    ///   to its regressor on this joint, at the same speed relative to the
    ///   FWNN as in the paper's tuned run. With `k = (eta_theta
    ///   |xi(0)|^2) / (1000 |xi_paper(0)|^2)` (this joint's FWNN adaptation
    ///   gain over the paper's), the Scorbot's values marked `_p`, the
    ///   velocity scale `v = range.velocity_rad_s` (`v_p` = 6.28 mrad/s),
    ///   `z = F_c / sigma0`:
    ///   `eta_m = 10 k b_u_p/b_u`, `eta_d = 30 k b_u_p/b_u` (the deadzone
    ///   estimates act through `b_u_hat`),
    ///   `eta_0 = 3e9 k (b_p/b) (z_p/z)^2` (regressor `z`),
    ///   `eta_3 = 3e10 k (b_p/b) (v_p sigma0 / (v sigma0_p))^2` (regressor
    ///   `z h(v) ~ v / sigma0`),
    ///   `eta_4 = 3e4 k (b_p/b) (v_p/v)^2` (regressor `v`),
    ///   `eta_alpha = 3e3 k (b_p/b) (v_p sigma1_p / (v sigma1))^2`
    ///   (regressor `sigma3 z h ~ sigma1 v`).
    /// - **Bounds** around the nominal values: `m_r, m_l` within `[0.5,
    ///   1.5]` times nominal, `0 <= dmr <= max(1 V, 3 m_r d_r)`,
    ///   `min(-1 V, 3 m_l d_l) <= dml <= 0`; friction as
    ///   [`FrictionObserverConfig::nominal`] (`[0.5, 2]` times nominal,
    ///   `alpha` in `[0.05, 1]`).
    /// - **Gates**: the friction and deadzone laws adapt while `|y -
    ///   x1_hat| < 1 mrad * max(1, range / 5 mrad)` (a fifth of a larger
    ///   range); the innovation gate rejects `|y - x1_hat| > 0.2 rad * max(1,
    ///   range / 0.1 rad)` for up to 50 ms of samples; the laws wait 20 ms
    ///   of samples after a (re)sync.
    /// - Observer driven by the applied acceleration, the last voltage held
    ///   on a fault, every law frozen while the voltage saturates, the
    ///   sign-corrected deadzone laws.
    ///
    /// Errors: a field of `spec` out of range (named), or
    /// [`ConfigError::LoopUnstable`] when the gains' sampled loop is
    /// unstable at this period even without adaptation. The result passes
    /// [`ControllerConfig::validate`].
    ///
    /// ```
    /// use bsmc_core::*;
    /// // a joint with 3x the Scorbot's inertia, half its drive gain, a 1 kHz
    /// // loop and a 0.1 rad working range
    /// let mut spec = JointSpec::<f64>::paper_simulation(Preset::Bsdfc);
    /// spec.dt_secs = 1e-3;
    /// spec.nominal.b_hat /= 3.0;
    /// spec.nominal.b_u_hat /= 6.0;
    /// spec.range = WorkingRange::sine(0.1, 1.2566);
    /// let cfg = ControllerConfig::<f64, 7>::for_joint(&spec)?;
    /// let a = analyze(&cfg, &LinearizationOptions::default());
    /// assert_eq!(a.verdict(), Verdict::Stable);
    /// let mut ctl = BacksteppingSmc::new(cfg)?;
    /// let out = ctl.step(0.0, Reference::constant(0.05));
    /// assert!(out.voltage.abs() <= 24.0);
    /// # Ok::<(), ConfigError>(())
    /// ```
    pub fn for_joint(spec: &JointSpec<T>) -> Result<Self, ConfigError> {
        spec.validate()?;
        let network2 = FuzzyWaveletNetwork::<T, 2, M>::over_range([
            spec.range.position_rad,
            spec.range.velocity_rad_s,
        ]);
        Self::derived(spec, Rates::paper_simulation(), network2).validate()?;
        // the ceiling of the FWNN rate (the loop must be stable without it),
        // in double precision whatever `T`: in `f32` the FWNN mode's
        // eigenvalue `1 - O(eta T)` rounds to 1 at small rates
        let spec64 = spec.cast::<f64>();
        let probe = ControllerConfig::<f64, M>::derived(
            &spec64,
            Rates::paper_simulation(),
            FuzzyWaveletNetwork::over_range([
                spec64.range.position_rad,
                spec64.range.velocity_rad_s,
            ]),
        );
        let opts = LinearizationOptions::default();
        let ceiling = largest_stable(&probe, &opts, Knob::FwnnRate, 1e-6, 1e9, 200)
            .ok_or(ConfigError::LoopUnstable)?;
        let ceiling = c::<T>(ceiling);
        let eta_theta = c::<T>(FWNN_CEILING_FRACTION) * ceiling;
        let xi0 = |n: &FuzzyWaveletNetwork<T, 2, M>| {
            n.regressor(&nalgebra::Vector2::zeros()).norm_squared()
        };
        let paper_xi0 = FuzzyWaveletNetwork::<T, 2, 7>::paper()
            .regressor(&nalgebra::Vector2::zeros())
            .norm_squared();
        let k = eta_theta * xi0(&network2) / (c::<T>(PAPER_ETA_THETA) * paper_xi0);
        let rates = scaled_rates(spec, k, eta_theta);
        let cfg = Self::derived(spec, rates, network2);
        cfg.validate()?;
        Ok(cfg)
    }

    /// Everything but the rates and the network, derived from `spec`.
    pub(crate) fn derived(
        spec: &JointSpec<T>,
        rates: Rates<T>,
        network2: FuzzyWaveletNetwork<T, 2, M>,
    ) -> Self {
        let one = T::one();
        let nominal_dz = spec.deadzone.as_estimate();
        let max = |a: T, b: T| if a > b { a } else { b };
        let bounds = bounds_around(&spec.deadzone);
        // scale factors of the gates: 1 up to the paper's range
        let gate_scale = max(one, spec.range.position_rad / c(PAPER_AMPLITUDE_RAD));
        let innovation_scale = max(one, spec.range.position_rad / c(0.1));
        let samples = |secs: f64| -> u32 {
            let n = (c::<T>(secs) / spec.dt_secs).round();
            n.to_subset().map_or(1, |x: f64| x.clamp(1.0, 1e6) as u32)
        };
        let gate = c::<T>(1e-3) * gate_scale;
        let paper_accel = NominalPlant::<T>::scorbot(T::zero()).b_u_hat * c(24.0);
        let radius = c::<T>(100.0) * spec.nominal.b_u_hat * spec.v_max_volts / paper_accel;
        let network1 = FuzzyWaveletNetwork::<T, 1, M>::over_range([spec.range.position_rad]);
        let mut friction = FrictionObserverConfig::nominal(&spec.friction, rates.friction);
        friction.gate_rad = gate;
        Self {
            dt_secs: spec.dt_secs,
            switches: spec.preset.switches(),
            gains: spec.gains,
            observer: spec.observer,
            damping_scale: DampingScale::Rule,
            boundary_layer: BoundaryLayer::Rule,
            v_max_volts: spec.v_max_volts,
            nominal: spec.nominal,
            observer_drive: ObserverDrive::AppliedAcceleration,
            fault_output: FaultOutput::HoldLast,
            gate: MeasurementGate {
                innovation_limit_rad: c::<T>(0.2) * innovation_scale,
                max_rejections: samples(0.05),
            },
            fwnn1: FwnnChannel {
                enabled: false,
                network: network1,
                rate: rates.eta_theta,
                radius,
                initial: FwnnWeights::zeros(),
            },
            fwnn2: FwnnChannel {
                enabled: true,
                network: network2,
                rate: rates.eta_theta,
                radius,
                initial: FwnnWeights::zeros(),
            },
            deadzone: DeadzoneConfig {
                initial: nominal_dz,
                bounds,
                rates: DeadzoneRates {
                    eta_mr: rates.eta_m,
                    eta_ml: rates.eta_m,
                    eta_dr: rates.eta_d,
                    eta_dl: rates.eta_d,
                },
                law: DeadzoneLaw::Corrected,
                gate_rad: Some(gate),
            },
            saturation_freeze: SaturationFreeze::AllLaws,
            gate_settle_samples: samples(0.02),
            friction,
        }
    }
}

/// The deadzone's projection bounds around its nominal values (see
/// [`ControllerConfig::for_joint`]): `m_r, m_l` within `[0.5, 1.5]` times
/// nominal, `0 <= dmr <= max(1 V, 3 m_r d_r)`, `min(-1 V, 3 m_l d_l) <= dml <= 0`.
pub(crate) fn bounds_around<T: Real>(dz: &Deadzone<T>) -> DeadzoneBounds<T> {
    let one = T::one();
    let nominal = dz.as_estimate();
    let max = |a: T, b: T| if a > b { a } else { b };
    let min = |a: T, b: T| if a < b { a } else { b };
    let three: T = c(3.0);
    DeadzoneBounds {
        mr: (c::<T>(0.5) * dz.m_r, c::<T>(1.5) * dz.m_r),
        ml: (c::<T>(0.5) * dz.m_l, c::<T>(1.5) * dz.m_l),
        dmr: (T::zero(), max(one, three * nominal.dmr)),
        dml: (min(-one, three * nominal.dml), T::zero()),
    }
}

/// The paper's simulation rate table scaled to `spec` (see
/// [`ControllerConfig::for_joint`]).
fn scaled_rates<T: Real>(spec: &JointSpec<T>, k: T, eta_theta: T) -> Rates<T> {
    let p = Rates::<T>::paper_simulation();
    let scorbot = NominalPlant::<T>::scorbot(T::zero());
    let ep = ElastoPlastic::<T>::paper();
    let f = &spec.friction;
    let b = scorbot.b_hat / spec.nominal.b_hat;
    let bu = scorbot.b_u_hat / spec.nominal.b_u_hat;
    let v = WorkingRange::<T>::paper().velocity_rad_s / spec.range.velocity_rad_s;
    let sq = |x: T| x * x;
    let z = (ep.stribeck.f_c / ep.sigma0) / (f.stribeck.f_c / f.sigma0);
    Rates {
        eta_theta,
        eta_m: p.eta_m * k * bu,
        eta_d: p.eta_d * k * bu,
        friction: FrictionRates {
            eta_0: p.friction.eta_0 * k * b * sq(z),
            eta_3: p.friction.eta_3 * k * b * sq(v * f.sigma0 / ep.sigma0),
            eta_4: p.friction.eta_4 * k * b * sq(v),
            // sigma1 = 0 pins sigma3 = sigma0 sigma1 at 0: alpha's regressor vanishes
            eta_alpha: if f.sigma1 > T::zero() {
                p.friction.eta_alpha * k * b * sq(v * ep.sigma1 / f.sigma1)
            } else {
                T::zero()
            },
        },
    }
}

impl<T: Real, const P: usize, const M: usize> FuzzyWaveletNetwork<T, P, M> {
    /// `M` rules laid over a working range `[-range[i], range[i]]` of each
    /// input `i`: centres evenly spaced from `-range` to `+range` (one rule
    /// at 0 for `M = 1`), dilation the centre spacing (`range` for
    /// `M <= 2`), so that neighbouring rules overlap at about half their
    /// height; for `M >= 3` bells for the two outermost rules (they hold the
    /// network's output beyond the range), wavelets of frequency 0.1 (the
    /// paper's) inside, and wavelets only for `M <= 2`. For the paper's pattern with matched dilations see
    /// [`FuzzyWaveletNetwork::matched`].
    pub fn over_range(range: [T; P]) -> Self {
        let m = M.max(1);
        let shape = |l: usize| {
            if m >= 3 && (l == 0 || l + 1 == m) {
                MembershipShape::Bell
            } else {
                MembershipShape::Wavelet
            }
        };
        let rules = core::array::from_fn(|l| {
            core::array::from_fn(|i| {
                let r = range.get(i).copied().unwrap_or(T::one());
                let (centre, spacing) = if m == 1 {
                    (T::zero(), r)
                } else {
                    let step = c::<T>(2.0) * r / c::<T>((m - 1) as f64);
                    (-r + step * c::<T>(l as f64), if m == 2 { r } else { step })
                };
                Membership {
                    centre,
                    dilation: spacing,
                    frequency: c(0.1),
                    shape: shape(l),
                }
            })
        });
        Self { rules }
    }
}
