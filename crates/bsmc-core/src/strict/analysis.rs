#![allow(clippy::indexing_slicing)]
//! The sampled-loop analysis of the order-`n` controller (MODEL.md section 9):
//! the spectral radius of a central-difference Jacobian of one whole control
//! period (plant under the zero-order hold with its presliding friction,
//! observer, friction observers, command filters and compensation), around
//! the operating point, on the nominal linear model.
//!
//! The Jacobians of these loops are badly scaled (norms of ~1e11, eigenvector
//! condition numbers of ~1e13 on the flexible joint): an eigenvalue routine
//! without balancing returns radii that are wrong in the first digit. The
//! radius is therefore computed twice, independently:
//! 1. the eigenvalues of the Jacobian after Parlett-Reinsch balancing (a
//!    diagonal similarity, exact in binary), by nalgebra's Schur routine;
//! 2. the growth rate of `||J^k||` for `k = 2^m` by repeated squaring of the
//!    *unbalanced* Jacobian with renormalisation, `ln rho = lim ln||J^k|| / k`
//!    (componentwise rounding bounds of a matrix product are invariant under
//!    diagonal scaling, so this needs no balancing).
//!
//! [`StrictLoopAnalysis::radius_discrepancy`] is their difference.

use nalgebra::{DMatrix, DVector};

use crate::error::ConfigError;

use super::chain::{Order, SupportedOrder};
use super::config::{Derivatives, StrictConfig};
use super::law::{ReferenceN, StrictSmc};

/// The sampled loop of an order-`n` configuration, linearised.
#[derive(Clone, Debug, PartialEq)]
pub struct StrictLoopAnalysis {
    /// Spectral radius of the period map (`< 1`: locally stable), from the
    /// balanced eigenvalues.
    pub spectral_radius: f64,
    /// The same radius by the second method: the growth rate of `||J^k||`.
    pub radius_by_powers: f64,
    /// Dimension of the analysed state: plant (`n` states, and a bristle
    /// state per friction channel whose position is not the channel below:
    /// none on the shipped plants, where the bristles fold into the plant
    /// as a spring), observer (`n` states, and `z_hat` per
    /// friction channel when friction is compensated), and with command
    /// filters their `2 (n-1)` states and `n - 1` compensation states.
    pub dimension: usize,
    /// The damping scales in use, `[i]` for step `i + 1`.
    pub damping_scales: Vec<f64>,
    /// The eigenvalues `(re, im)` of the period map, by decreasing modulus.
    pub eigenvalues: Vec<(f64, f64)>,
    /// Frobenius norm of the (unbalanced) Jacobian: how badly scaled it is.
    pub jacobian_norm: f64,
    /// The measurement latency in the linearised loop (whole samples: the
    /// controller gets the reading taken that many periods before).
    pub latency_samples: u32,
    /// The noise gains of the loop (MODEL.md section 10), `None` unless it
    /// is stable, and from [`analyze_strict`] (which the bounded searches
    /// call): [`analyze_strict_with`] computes them.
    pub noise: Option<NoiseGain>,
}

/// What white measurement noise on `y` does to the linearised loop, per RMS
/// radian of noise (MODEL.md section 10): from the impulse response `g_k` of
/// the voltage to one reading, `sqrt(sum g_k^2)` and so on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NoiseGain {
    /// RMS voltage per RMS radian (V/rad).
    pub volts_per_rad: f64,
    /// RMS of the per-sample voltage change per RMS radian (V/rad): what the
    /// simulator's `voltage_chatter_volts` measures.
    pub chatter_volts_per_rad: f64,
    /// RMS tracking error (true angle) per RMS radian of noise (rad/rad).
    pub error_per_rad: f64,
}

impl StrictLoopAnalysis {
    /// `|spectral_radius - radius_by_powers|`: the two methods' disagreement.
    pub fn radius_discrepancy(&self) -> f64 {
        (self.spectral_radius - self.radius_by_powers).abs()
    }
}

/// The largest entry [`balanced_eigenvalues`] decomposes: beyond it the
/// balancing's row and column norms overflow (its loop then never ends).
const MAX_BALANCED_ENTRY: f64 = 1e100;

/// The spectral radius of `j` and its eigenvalues by decreasing modulus,
/// after Parlett-Reinsch balancing; infinite (and every eigenvalue
/// infinite) for a matrix with a non-finite entry or one beyond 1e100, or
/// whose QR sweeps do not converge.
pub fn balanced_eigenvalues(j: &DMatrix<f64>) -> (f64, Vec<(f64, f64)>) {
    if !j
        .iter()
        .all(|x| x.is_finite() && x.abs() <= MAX_BALANCED_ENTRY)
    {
        // a non-finite or astronomically large entry (a gain of 1e300): no
        // spectrum; nalgebra's balancing of such a matrix overflows and
        // never ends, and no physical loop has such a Jacobian
        return (f64::INFINITY, vec![(f64::INFINITY, 0.0); j.nrows()]);
    }
    let mut b = j.clone();
    nalgebra::linalg::balancing::balance_parlett_reinsch(&mut b);
    let Some(schur) =
        nalgebra::linalg::Schur::try_new(b, f64::EPSILON, crate::linear::MAX_SCHUR_SWEEPS)
    else {
        return (f64::INFINITY, vec![(f64::INFINITY, 0.0); j.nrows()]);
    };
    let mut eigenvalues: Vec<(f64, f64)> = schur
        .complex_eigenvalues()
        .iter()
        // a non-finite eigenvalue counts as infinite (never sorted as NaN)
        .map(|e| {
            if e.re.is_finite() && e.im.is_finite() {
                (e.re, e.im)
            } else {
                (f64::INFINITY, 0.0)
            }
        })
        .collect();
    eigenvalues.sort_by(|a, b| b.0.hypot(b.1).total_cmp(&a.0.hypot(a.1)));
    let radius = eigenvalues.first().map_or(0.0, |e| e.0.hypot(e.1));
    (radius, eigenvalues)
}

/// The spectral radius of `j` as the growth rate of `||j^k||_F`, `k = 2^m`
/// (`m` squarings, renormalised at each): `ln rho ~ ln||j^k|| / k`, whose
/// error is `ln(C)/k` for the constant `C` of `||j^k|| ~ C rho^k` (60
/// squarings: `k ~ 1e18`). Independent of any eigenvalue routine.
pub fn radius_by_powers(j: &DMatrix<f64>, squarings: u32) -> f64 {
    let norm = j.norm();
    if norm == 0.0 || !norm.is_finite() {
        return if norm == 0.0 { 0.0 } else { f64::NAN };
    }
    let mut a = j / norm;
    // ln||j^(2^m)|| / 2^m, accumulated without forming the large numbers
    let mut log_rate = norm.ln();
    let mut weight = 1.0;
    for _ in 0..squarings {
        a = &a * &a;
        let n = a.norm();
        if n == 0.0 {
            return 0.0;
        }
        if !n.is_finite() {
            return f64::NAN;
        }
        weight *= 0.5;
        // ||A_(m+1)|| = ||A_m^2||: ln||j^(2^(m+1))|| = 2 ln||j^(2^m)|| + ln n
        log_rate += weight * n.ln();
        a /= n;
    }
    log_rate.exp()
}

/// The presliding friction of the plant on one channel, linearised at rest
/// (`alpha(z) = 0` below breakaway): `z' = v`, `F = sigma0 z + (sigma1 +
/// sigma2) v`, `v = scale x_i`, `x_i' = .. - b F`. The values are the
/// friction observer's initial estimates (`sigma0`, and `sigma4 = sigma1 +
/// sigma2`: the model it was built from by
/// [`crate::FrictionObserverConfig::nominal`] unless offset).
#[derive(Clone, Copy, Debug)]
struct PlantFriction {
    channel: usize,
    b: f64,
    scale: f64,
    sigma0: f64,
    viscous: f64,
}

/// The plant an order-`n` analysis linearises, when it is not the
/// controller's own nominal model ([`analyze_strict_against`]): a joint
/// whose constants differ from what the controller was built with, or
/// whose deadzone the law does not compensate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StrictPlant<const N: usize> {
    /// The drive's gain: `x_n'` per volt the law commands, `b_u D'(V)` at
    /// the operating point (`b_u` times the deadzone's slope there; 0
    /// inside an uncompensated deadzone; the slope over the controller's
    /// estimate of it where the law inverts the deadzone).
    pub b_u: f64,
    /// The couplings `a_ij` (`x' = chain x + linear x + ..`), with the
    /// gravity's slope at the operating point where it is not compensated.
    pub linear: nalgebra::SMatrix<f64, N, N>,
    /// The presliding friction per channel, linearised at rest: `(b_i,
    /// velocity scale, sigma0, sigma1 + sigma2)`, as the nominal analysis
    /// takes them from the friction observers' initial estimates.
    pub friction: [Option<(f64, f64, f64, f64)>; N],
}

/// [`analyze_strict_with`] of `cfg` against another plant than its own
/// nominal model: the controller is `cfg`'s, the plant `plant` (a
/// robustness check: the joint's true constants where the controller's
/// model differs, the deadzone's slope where the law does not compensate
/// it). With `plant` equal to [`StrictPlant::nominal`] of `cfg` and
/// `noise_gains` true this is [`analyze_strict_with`].
/// `noise_gains`: compute [`StrictLoopAnalysis::noise`] (an impulse-response
/// sum; leave it out in searches that call the analysis many times).
pub fn analyze_strict_against<const N: usize, const M: usize>(
    cfg: &StrictConfig<f64, N, M>,
    plant: &StrictPlant<N>,
    latency_samples: u32,
    noise_gains: bool,
) -> Result<StrictLoopAnalysis, ConfigError>
where
    Order<N>: SupportedOrder,
{
    analyze(cfg, latency_samples, noise_gains, Some(plant))
}

impl<const N: usize> StrictPlant<N> {
    /// The plant under a zero-order hold of the voltage over `dt_secs`,
    /// exactly (the matrix exponential of `[[A, B], [0, 0]] dt`): `x_(k+1) =
    /// Phi x_k + Gamma V_k`, the state `x_1 .. x_N` and then one bristle
    /// state per friction channel that is not folded into the position
    /// below it. Presliding friction is a spring to the bristles' anchor:
    /// where the channel below the velocity is its position (`x_(i-1)' =
    /// x_i`, no coupling in that row), `z = scale x_(i-1)` up to a constant,
    /// and a separate bristle state would only add the conserved quantity
    /// `z - scale x_(i-1)` (an eigenvalue at exactly 1 that is no mode of the
    /// loop). There the friction enters `A` as that spring; elsewhere `z` is
    /// a state of its own. The loop analyses of the paper's law and of the
    /// baselines ([`crate::LinearLaw`]) hold the plant this way.
    pub fn sampled(&self, dt_secs: f64) -> Result<(DMatrix<f64>, DVector<f64>), ConfigError> {
        let mut plant_friction = Vec::new();
        for (i, f) in self.friction.iter().enumerate() {
            if let Some((b, scale, sigma0, viscous)) = *f {
                plant_friction.push(PlantFriction {
                    channel: i,
                    b,
                    scale,
                    sigma0,
                    // sigma1 + sigma2
                    viscous,
                });
            }
        }
        let (folded, plant_friction): (Vec<PlantFriction>, Vec<PlantFriction>) =
            plant_friction.into_iter().partition(|f| {
                f.channel >= 1 && (0..N).all(|j| self.linear[(f.channel - 1, j)] == 0.0)
            });
        let np = N + plant_friction.len();
        let mut big = DMatrix::<f64>::zeros(np + 1, np + 1);
        for i in 0..N {
            for j in 0..N {
                big[(i, j)] = self.linear[(i, j)];
            }
            if i + 1 < N {
                big[(i, i + 1)] += 1.0;
            }
        }
        for f in &folded {
            big[(f.channel, f.channel)] -= f.b * f.viscous * f.scale;
            big[(f.channel, f.channel - 1)] -= f.b * f.sigma0 * f.scale;
        }
        for (k, f) in plant_friction.iter().enumerate() {
            big[(f.channel, f.channel)] -= f.b * f.viscous * f.scale;
            big[(f.channel, N + k)] -= f.b * f.sigma0;
            big[(N + k, f.channel)] = f.scale;
        }
        big[(N - 1, np)] = self.b_u;
        let e = (big * dt_secs).exp();
        if dt_secs.is_nan() || dt_secs <= 0.0 || !e.iter().all(|x| x.is_finite()) {
            return Err(ConfigError::OutOfRange { field: "dt_secs" });
        }
        let phi_p = e.view((0, 0), (np, np)).into_owned();
        let g_p: DVector<f64> = e.view((0, np), (np, 1)).column(0).into_owned();
        Ok((phi_p, g_p))
    }

    /// The plant [`analyze_strict`] takes for `cfg`: its nominal model, the
    /// friction observers' initial estimates as the plant's presliding
    /// friction, the drive gain `b_u_hat`.
    pub fn nominal<const M: usize>(cfg: &StrictConfig<f64, N, M>) -> Self {
        Self {
            b_u: cfg.nominal.b_u_hat,
            linear: cfg.nominal.linear,
            friction: core::array::from_fn(|i| {
                cfg.friction[i].map(|f| {
                    let e = f.observer.initial;
                    (f.b_hat, f.velocity_scale, e.sigma0, e.sigma4)
                })
            }),
        }
    }
}

/// Linearises one control period of `cfg` on its own nominal linear model
/// (`x' = chain x + linear x + e_n b_u V - b_i F_i`, no gravity, no
/// deadzone, adaptation off) around the operating point, with the plant's
/// presliding friction on every configured friction channel (for every
/// preset: the plant has friction whether or not the law compensates it)
/// and, for the friction-compensating presets, the friction observers'
/// `z_hat` in the loop. Central differences with a step per coordinate that
/// keeps `s` inside a quarter of the boundary layer `phi` (the sliding mode's
/// `sat(s/phi)` is then linear). The switches decide sliding mode and
/// friction compensation; the derivative mode is the configuration's.
pub fn analyze_strict<const N: usize, const M: usize>(
    cfg: &StrictConfig<f64, N, M>,
) -> Result<StrictLoopAnalysis, ConfigError>
where
    Order<N>: SupportedOrder,
{
    analyze(cfg, 0, false, None)
}

/// [`analyze_strict`] with a measurement latency of `latency_samples`
/// periods in the loop (a delay line of past readings, one state each; at
/// most 64: the Jacobian's squarings grow with the cube of its size), and
/// the noise gains of [`NoiseGain`] through the same
/// Jacobian: the measurement noise enters as one more input (the reading
/// alone, not the plant), the voltage is one more output.
pub fn analyze_strict_with<const N: usize, const M: usize>(
    cfg: &StrictConfig<f64, N, M>,
    latency_samples: u32,
) -> Result<StrictLoopAnalysis, ConfigError>
where
    Order<N>: SupportedOrder,
{
    analyze(cfg, latency_samples, true, None)
}

/// The analysis; the noise gains (an impulse-response sum, long for a loop
/// near the stability limit) only when `with_noise`: the bounded searches
/// of the margins call [`analyze_strict`] many times near that limit.
fn analyze<const N: usize, const M: usize>(
    cfg: &StrictConfig<f64, N, M>,
    latency_samples: u32,
    with_noise: bool,
    plant: Option<&StrictPlant<N>>,
) -> Result<StrictLoopAnalysis, ConfigError>
where
    Order<N>: SupportedOrder,
{
    let plant = plant.copied().unwrap_or_else(|| StrictPlant::nominal(cfg));
    if latency_samples > 64 {
        return Err(ConfigError::OutOfRange {
            field: "sensor.latency_samples (the analysis takes at most 64)",
        });
    }
    let lat = latency_samples as usize;
    let mut c = *cfg;
    c.nominal.gravity = nalgebra::SVector::zeros();
    c.nominal.q0_rad = 0.0;
    c.switches.deadzone_compensation = false;
    c.gate.innovation_limit_rad = 0.0;
    c.gate_settle_samples = 0;
    for f in c.fwnn.iter_mut() {
        f.enabled = false;
    }
    let compensate = c.switches.friction_compensation;
    for f in c.friction.iter_mut().flatten() {
        // the parameter laws off: the analysis is of the loop, not of learning
        f.observer.gate_rad = 0.0;
    }
    c.v_max_volts = 1e12;
    let base = StrictSmc::new(c)?;
    let phi = base.boundary_layer();
    let sliding = c.switches.sliding_mode;
    let filtered = matches!(c.derivatives, Derivatives::CommandFiltered { .. });
    // the friction observers' channels (the controller's `z_hat` states)
    let channels: Vec<usize> = (0..N).filter(|&i| c.friction[i].is_some()).collect();
    let (phi_p, g_p) = plant.sampled(c.dt_secs)?;
    let np = phi_p.nrows();
    let nz = if compensate { channels.len() } else { 0 };
    let n_obs = np + N;
    let n_ctl = n_obs + nz;
    let n_lat = n_ctl + if filtered { 3 * (N - 1) } else { 0 };
    // the delay line of readings (newest first), then the noise input / the
    // voltage output as one more coordinate
    let dim = n_lat + lat;

    let rejected = core::cell::Cell::new(false);
    // one period from the full state x and the reading's noise x[dim];
    // returns the next state with the voltage at [dim], and s
    let period = |x: &[f64]| -> (Vec<f64>, f64) {
        let mut ctl = base.clone();
        let mut st = *ctl.state();
        let xp = DVector::<f64>::from_fn(np, |i, _| x[i]);
        st.x_hat = nalgebra::SVector::from_fn(|i, _| x[np + i]);
        if compensate {
            for (k, &ch) in channels.iter().enumerate() {
                st.friction[ch].z = x[n_obs + k];
            }
        }
        st.initialized = true;
        st.observer_age = u32::MAX;
        if filtered {
            st.filters_set = true;
            for j in 0..N - 1 {
                st.filter[j] = [x[n_ctl + 2 * j], x[n_ctl + 2 * j + 1]];
                st.compensation[j] = x[n_ctl + 2 * (N - 1) + j];
            }
        }
        // set_state projects and checks finiteness only: nothing to project here
        if ctl.set_state(st).is_err() {
            rejected.set(true);
        }
        let reading = xp[0] + x[dim];
        let y = if lat == 0 {
            reading
        } else {
            x[n_lat + lat - 1]
        };
        let out = ctl.step(y, ReferenceN::constant(0.0));
        if out.faults.rejected() {
            rejected.set(true);
        }
        let xp_next = &phi_p * &xp + &g_p * out.v_unsaturated;
        let n = ctl.state();
        let mut next = vec![0.0; dim + 1];
        if lat > 0 {
            next[n_lat] = reading;
            for j in 1..lat {
                next[n_lat + j] = x[n_lat + j - 1];
            }
        }
        next[dim] = out.v_unsaturated;
        next[..np].copy_from_slice(xp_next.as_slice());
        for i in 0..N {
            next[np + i] = n.x_hat[i];
        }
        if compensate {
            for (k, &ch) in channels.iter().enumerate() {
                next[n_obs + k] = n.friction[ch].z;
            }
        }
        if filtered {
            for j in 0..N - 1 {
                next[n_ctl + 2 * j] = n.filter[j][0];
                next[n_ctl + 2 * j + 1] = n.filter[j][1];
                next[n_ctl + 2 * (N - 1) + j] = n.compensation[j];
            }
        }
        (next, out.s)
    };
    // the Jacobian of (state, noise) -> (state, voltage)
    let mut full = DMatrix::<f64>::zeros(dim + 1, dim + 1);
    for k in 0..=dim {
        // inside the boundary layer: the step shrinks until |s| < phi / 4 on
        // both sides (at most 40 halvings of a factor 4: the loop is bounded)
        let mut h = 1e-7;
        let (mut fp, mut fm);
        let mut tries = 0;
        loop {
            let mut xp = vec![0.0; dim + 1];
            let mut xm = vec![0.0; dim + 1];
            xp[k] = h;
            xm[k] = -h;
            let (p, sp) = period(&xp);
            let (m, sm) = period(&xm);
            fp = p;
            fm = m;
            let inside = !sliding || phi <= 0.0 || sp.abs().max(sm.abs()) < 0.25 * phi;
            tries += 1;
            if inside {
                break;
            }
            if tries >= 40 {
                // |s| stays outside the layer at h ~ 1e-31: not a loop the
                // linearisation describes
                return Err(ConfigError::NonFinite {
                    field: "analysis: the sliding surface leaves the boundary layer",
                });
            }
            h *= 0.25;
        }
        for i in 0..=dim {
            full[(i, k)] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    let jac = full.view((0, 0), (dim, dim)).into_owned();
    if rejected.get() {
        // a rejected step holds the voltage: it would enter the Jacobian as
        // a loop that is not the law's
        return Err(ConfigError::NonFinite {
            field: "analysis: a perturbed step was rejected",
        });
    }
    let (radius, eigenvalues) = balanced_eigenvalues(&jac);
    let by_powers = radius_by_powers(&jac, 60);
    let noise = (with_noise && radius < 1.0 && by_powers < 1.0).then(|| {
        let b: DVector<f64> = full.view((0, dim), (dim, 1)).column(0).into_owned();
        let cv: nalgebra::RowDVector<f64> = full.view((dim, 0), (1, dim)).row(0).into_owned();
        noise_gain(&jac, &b, &cv, full[(dim, dim)])
    });
    Ok(StrictLoopAnalysis {
        spectral_radius: radius,
        radius_by_powers: by_powers,
        dimension: dim,
        damping_scales: base.damping_scales().to_vec(),
        eigenvalues,
        jacobian_norm: jac.norm(),
        latency_samples,
        noise,
    })
}

/// The noise gains of the stable loop `s+ = J s + b n`, `V = c s + d n`,
/// plant angle `s[0]`: the voltage's impulse response is `g_0 = d`, `g_k =
/// c J^(k-1) b`, the angle's `e_0 = 0`, `e_k = (J^(k-1) b)[0]`. Summed until
/// the state's remaining contribution is below 1e-14 of the sums (at most
/// 1e6 terms, enough for a radius up to 0.99997: the loop is bounded).
fn noise_gain(
    j: &DMatrix<f64>,
    b: &DVector<f64>,
    c: &nalgebra::RowDVector<f64>,
    d: f64,
) -> NoiseGain {
    let mut sv = d * d;
    let mut sd = d * d;
    let mut se = 0.0;
    let mut last = d;
    let mut s = b.clone();
    let reach = c.norm().powi(2) + 1.0;
    for k in 0..1_000_000u32 {
        let v = (c * &s)[0];
        let e = s[0];
        sv += v * v;
        sd += (v - last) * (v - last);
        se += e * e;
        last = v;
        s = j * &s;
        if k > 16 && s.norm_squared() * reach < 1e-14 * (sv + se) {
            break;
        }
    }
    NoiseGain {
        volts_per_rad: sv.sqrt(),
        chatter_volts_per_rad: sd.sqrt(),
        error_per_rad: se.sqrt(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_gain_matches_the_closed_form_of_a_first_order_loop() {
        // s+ = a s + b n, V = c s + d n, angle = s: g_0 = d, g_k = c a^(k-1) b;
        // sum g^2 = d^2 + c^2 b^2 / (1 - a^2); sum e^2 = b^2 / (1 - a^2);
        // sum (g_k - g_(k-1))^2 = (c b - d)^2 + c^2 b^2 (1 - a)^2 / (1 - a^2) + d^2
        let (a, b, c, d) = (0.9, 0.3, -2.0, 0.7);
        let g = noise_gain(
            &DMatrix::from_element(1, 1, a),
            &DVector::from_element(1, b),
            &nalgebra::RowDVector::from_element(1, c),
            d,
        );
        let geo = 1.0 / (1.0 - a * a);
        let v = (d * d + c * c * b * b * geo).sqrt();
        let e = (b * b * geo).sqrt();
        let dv = (d * d + (c * b - d).powi(2) + c * c * b * b * (1.0 - a).powi(2) * geo).sqrt();
        assert!((g.volts_per_rad / v - 1.0).abs() < 1e-9, "{g:?} {v}");
        assert!((g.error_per_rad / e - 1.0).abs() < 1e-9, "{g:?} {e}");
        assert!(
            (g.chatter_volts_per_rad / dv - 1.0).abs() < 1e-9,
            "{g:?} {dv}"
        );
    }

    #[test]
    fn radius_by_powers_of_a_rotation_and_a_jordan_block() {
        // a scaled rotation (complex pair) and a defective eigenvalue
        let r = 0.97;
        let (cs, sn) = (0.3f64.cos(), 0.3f64.sin());
        let rot = DMatrix::from_row_slice(2, 2, &[r * cs, -r * sn, r * sn, r * cs]);
        assert!((radius_by_powers(&rot, 60) - r).abs() < 1e-12);
        let jordan = DMatrix::from_row_slice(2, 2, &[1.01, 1e6, 0.0, 1.01]);
        assert!((radius_by_powers(&jordan, 60) - 1.01).abs() < 1e-12);
        assert_eq!(radius_by_powers(&DMatrix::zeros(3, 3), 60), 0.0);
        let (b, _) = balanced_eigenvalues(&jordan);
        assert!((b - 1.01).abs() < 1e-9);
    }
}
