//! The sampled-loop analysis of a baseline (issue 31: `bsmc analyze -p
//! pid|ladrc`): the spectral radius of one control period of the linear
//! loop, the baseline's law as its exact linear map
//! ([`bsmc_core::LinearLaw`], unsaturated, at a constant reference) closed
//! around the scenario's plant linearised at the operating point
//! (the joint while it moves: the couplings with gravity's slope, the
//! viscous friction, the drive's gain through the deadzone's slope) and
//! held over the period exactly ([`StrictPlant::sampled`]), with the
//! sensor's latency as a delay line of readings.
//!
//! Unlike the paper's law the baselines are linear, so the loop's Jacobian
//! is written out, not differenced; its eigenvalues are taken after
//! balancing ([`bsmc_core::balanced_eigenvalues`]) as the presets' are.

use bsmc_core::{balanced_eigenvalues, Ladrc, LinearLaw, Pid, StrictPlant, Verdict};
use nalgebra::DMatrix;
use serde::Serialize;

use crate::error::SimError;
use crate::runner_baseline::Baseline;
use crate::scenario::Scenario;

/// The most latency samples the analysis takes (as the presets').
const MAX_LATENCY: u32 = 64;

/// `bsmc analyze -p pid|ladrc`: the baseline's linearised sampled loop.
#[derive(Clone, Debug, Serialize)]
pub struct BaselineAnalysis {
    /// Scenario name.
    pub scenario: String,
    /// `pid` or `ladrc`.
    pub preset: &'static str,
    /// The control period (s).
    pub dt_secs: f64,
    /// The plant's order.
    pub order: usize,
    /// The sensor's latency in the loop (samples).
    pub latency_samples: u32,
    /// The drive's gain the loop sees (`x_n'` per volt).
    pub drive_gain: f64,
    /// Spectral radius of the loop's one-period map.
    pub spectral_radius: f64,
    /// `stable`, `marginal` or `unstable` ([`Verdict`]).
    pub verdict: &'static str,
    /// Every eigenvalue `(re, im)`, largest modulus first.
    pub eigenvalues: Vec<(f64, f64)>,
    /// With `[nominal]` differing from `[plant]`: the radius against the
    /// true plant (the analysis above is against the nominal one, which
    /// the baseline's `b0` comes from).
    pub true_plant_radius: Option<f64>,
    /// One line.
    pub summary: String,
}

/// The spectral radius and the eigenvalues (largest modulus first) of the
/// loop of `law` around `plant` sampled at `dt_secs`, with `latency_samples`
/// periods between the plant's angle and the reading the law takes.
pub fn baseline_loop<const N: usize>(
    plant: &StrictPlant<N>,
    law: &LinearLaw,
    dt_secs: f64,
    latency_samples: u32,
) -> Result<(f64, Vec<(f64, f64)>), SimError> {
    if law.dim > bsmc_core::LINEAR_LAW_MAX_STATES {
        return Err(bsmc_core::ConfigError::OutOfRange {
            field: "the linear law's dim (at most LINEAR_LAW_MAX_STATES)",
        }
        .into());
    }
    if latency_samples > MAX_LATENCY {
        return Err(bsmc_core::ConfigError::OutOfRange {
            field: "sensor.latency_samples (the analysis takes at most 64)",
        }
        .into());
    }
    let (phi, gamma) = plant.sampled(dt_secs)?;
    let (np, lat, m) = (phi.nrows(), latency_samples as usize, law.dim);
    let dim = np + lat + m;
    let (line, sigma) = (np, np + lat);
    // the reading the law takes, as a row over the state
    let mut y = vec![0.0; dim];
    y[if lat == 0 { 0 } else { line + lat - 1 }] = 1.0;
    // the voltage: C sigma + D y
    let mut u = vec![0.0; dim];
    for j in 0..m {
        u[sigma + j] += law.c[j];
    }
    for (uj, yj) in u.iter_mut().zip(&y) {
        *uj += law.d * yj;
    }
    let mut jac = DMatrix::<f64>::zeros(dim, dim);
    for i in 0..np {
        for j in 0..np {
            jac[(i, j)] = phi[(i, j)];
        }
        for (j, uj) in u.iter().enumerate() {
            jac[(i, j)] += gamma[i] * uj;
        }
    }
    if lat > 0 {
        // newest reading first: the plant's angle now
        jac[(line, 0)] = 1.0;
        for k in 1..lat {
            jac[(line + k, line + k - 1)] = 1.0;
        }
    }
    for i in 0..m {
        for j in 0..m {
            jac[(sigma + i, sigma + j)] = law.a[i][j];
        }
        for (j, yj) in y.iter().enumerate() {
            jac[(sigma + i, j)] += law.b[i] * yj;
        }
    }
    if !jac.iter().all(|x| x.is_finite()) {
        return Err(bsmc_core::ConfigError::NonFinite {
            field: "the baseline's loop (its gains or the plant's constants)",
        }
        .into());
    }
    let (radius, mut eig) = balanced_eigenvalues(&jac);
    eig.sort_by(|a, b| b.0.hypot(b.1).total_cmp(&a.0.hypot(a.1)));
    Ok((radius, eig))
}

/// The baseline's law as it runs on `s` ([`Scenario::pid_config`]: PID of
/// the double integrator on every plant; [`Scenario::ladrc_config`]: LADRC
/// of the plant's order `N`).
fn law_of<const N: usize>(s: &Scenario, b: Baseline) -> Result<LinearLaw, SimError> {
    Ok(match b {
        Baseline::Pid => Pid::<f64, 2>::new(s.pid_config()?)?.linear_law(),
        Baseline::Ladrc => Ladrc::<f64, N>::new(s.ladrc_config()?)?.linear_law(),
    })
}

fn analyze_at<const N: usize>(s: &Scenario, b: Baseline) -> Result<BaselineAnalysis, SimError> {
    let law = law_of::<N>(s, b)?;
    let dt = s.controller.dt_secs;
    let latency = s.sensor_spec().latency_samples;
    let plant = s.baseline_plant::<N>(false);
    let (radius, eigenvalues) = baseline_loop(&plant, &law, dt, latency)?;
    let true_plant_radius = if s.model_mismatch().is_empty() {
        None
    } else {
        Some(baseline_loop(&s.baseline_plant::<N>(true), &law, dt, latency)?.0)
    };
    let verdict = crate::analysis::verdict_name(Verdict::of_radius(radius));
    let summary = format!(
        "{} on {}: spectral radius {radius:.6} ({verdict}) at T = {} ms, \
         order {N}, latency {latency} samples{}",
        b.name(),
        s.name,
        dt * 1e3,
        true_plant_radius.map_or(String::new(), |r| format!(
            "; against the true plant {r:.6} ({})",
            crate::analysis::verdict_name(Verdict::of_radius(r))
        )),
    );
    Ok(BaselineAnalysis {
        scenario: s.name.clone(),
        preset: b.name(),
        dt_secs: dt,
        order: N,
        latency_samples: latency,
        drive_gain: plant.b_u,
        spectral_radius: radius,
        verdict,
        eigenvalues,
        true_plant_radius,
        summary,
    })
}

/// `bsmc analyze -p pid|ladrc` for the scenario `s` (see the module docs).
pub fn analyze_baseline(s: &Scenario, b: Baseline) -> Result<BaselineAnalysis, SimError> {
    struct At(Baseline);
    impl crate::AtOrder for At {
        type Output = Result<BaselineAnalysis, SimError>;
        fn at<const N: usize, P>(self, parts: crate::OrderParts<'_, N, P>) -> Self::Output {
            analyze_at::<N>(parts.scenario, self.0)
        }
    }
    s.at_order(At(b))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::PlantState;

    /// The linearised link of `baseline_plant` against the simulator's own
    /// right-hand side ([`crate::Plant::derivatives`], central differences):
    /// gravity's slope at `q0`, the drive's gain per volt through the
    /// deadzone's slope on the holding voltage's side, friction's viscous
    /// slope while sliding (the bristles at their steady state).
    #[test]
    fn the_link_is_linearised_from_the_simulators_right_hand_side() {
        for name in ["paper-sim", "paper-sim-vertical"] {
            let s = Scenario::load(name).unwrap();
            let lin = s.baseline_plant::<2>(false);
            let plant = s.link_plant();
            let q0 = s.q0_rad;
            let acc =
                |q: f64, v: f64, z: f64, u: f64| plant.derivatives(&PlantState { q, v, z }, u).v;
            let close = |a: f64, b: f64, rel: f64, what: &str| {
                assert!(
                    (a - b).abs() <= rel * b.abs().max(1e-12),
                    "{name} {what}: {a} vs {b}"
                );
            };
            // gravity at rest (no velocity, no deflection: no friction)
            let h = 1e-6;
            let slope = (acc(q0 + h, 0.0, 0.0, 0.0) - acc(q0 - h, 0.0, 0.0, 0.0)) / (2.0 * h);
            if name == "paper-sim" {
                // horizontal: gravity's slope vanishes at q0 = 0
                assert!(slope.abs() < 1e-6 && lin.linear[(1, 0)].abs() < 1e-9);
            } else {
                close(lin.linear[(1, 0)], slope, 1e-6, "gravity slope");
            }
            // the drive: per volt of the deadzone's output, times its slope
            // on the side gravity needs (none at all: the mean of both)
            let per_volt = (acc(q0, 0.0, 0.0, 1.0) - acc(q0, 0.0, 0.0, -1.0)) / 2.0;
            let pull = acc(q0, 0.0, 0.0, 0.0);
            let p = &s.plant;
            let dz = if pull.abs() < 1e-9 {
                0.5 * (p.m_r + p.m_l)
            } else if pull < 0.0 {
                p.m_r
            } else {
                p.m_l
            };
            close(lin.b_u, per_volt * dz, 1e-9, "drive gain");
            // sliding at 50 v_s (the Stribeck hump gone), the bristles where
            // z' = 0 (z' is affine in z at a fixed velocity)
            let steady = |v: f64| {
                let at = |z: f64| plant.derivatives(&PlantState { q: q0, v, z }, 0.0).z;
                let (z0, z1) = (at(0.0), at(1.0));
                acc(q0, v, z0 / (z0 - z1), 0.0)
            };
            let v0 = 50.0 * p.v_s;
            let dv = 1e-4 * v0;
            let viscous = (steady(v0 + dv) - steady(v0 - dv)) / (2.0 * dv);
            close(lin.linear[(1, 1)], viscous, 1e-3, "viscous slope");
            assert!(lin.linear[(1, 1)] < 0.0);
        }
    }
}
