//! The baselines' loop analysis (`bsmc analyze -p pid|ladrc`,
//! `bsmc_sim::baseline_loop`) against what it claims: on the LADRC's own
//! design model the loop's eigenvalues are the observer's `N + 1` at
//! `exp(-omega_o T)` and the law's `N` near `exp(-omega_c T)` (the
//! separation principle); and on a plant with couplings, friction and a
//! late sensor, the radius is the rate at which the real controller's loop
//! decays, or grows, in a simulation of the same sampled plant.

use bsmc_core::nalgebra::{DVector, SMatrix};
use bsmc_core::{Ladrc, LadrcConfig, Pid, PidConfig, ReferenceN, StrictPlant};
use bsmc_sim::baseline_loop;

fn chain<const N: usize>(b_u: f64) -> StrictPlant<N> {
    StrictPlant {
        b_u,
        linear: SMatrix::zeros(),
        friction: [None; N],
    }
}

fn separation<const N: usize>() {
    let (dt, b0, omega_c, omega_o) = (1e-3, 40.0, 20.0, 200.0);
    let cfg = LadrcConfig {
        omega_o,
        ..LadrcConfig::for_bandwidth(dt, 1e9, b0, omega_c)
    };
    let law = Ladrc::<f64, N>::new(cfg).unwrap().linear_law();
    let (radius, eig) = baseline_loop(&chain::<N>(b0), &law, dt, 0).unwrap();
    assert_eq!(eig.len(), N + N + 1);
    let observer = (-omega_o * dt).exp();
    let near = |target: (f64, f64), tol: f64| {
        eig.iter()
            .filter(|(re, im)| (re - target.0).hypot(im - target.1) < tol)
            .count()
    };
    // a cluster of multiplicity m spreads by ~eps^(1/m): 1e-3 holds to N = 4
    assert_eq!(near((observer, 0.0), 1e-3), N + 1, "N = {N}: {eig:?}");
    // the rest are the law's on the true states: Phi - Gamma k' / b0 of the
    // held chain, k_i the coefficients of (s + omega_c)^N
    let (phi, gamma) = chain::<N>(b0).sampled(dt).unwrap();
    let binomial =
        |n: usize, k: usize| (0..k).fold(1.0, |b, i| b * (n - i) as f64 / (i + 1) as f64);
    let mut closed = phi.clone();
    for i in 0..N {
        for j in 0..N {
            closed[(i, j)] -= gamma[i] * binomial(N, j) * omega_c.powi((N - j) as i32) / b0;
        }
    }
    let (law_radius, law_poles) = bsmc_core::balanced_eigenvalues(&closed);
    for p in &law_poles {
        assert_eq!(near(*p, 1e-6), 1, "N = {N}: law pole {p:?} in {eig:?}");
    }
    assert!(
        (radius - law_radius).abs() < 1e-9,
        "{radius} vs {law_radius}"
    );
    // and the law's poles are near exp(-omega_c T) (0.980), the observer's far
    assert!((radius - (-omega_c * dt).exp()).abs() < 1e-2);
}

#[test]
fn ladrc_on_its_design_model_has_the_observer_and_the_law_poles() {
    separation::<1>();
    separation::<2>();
    separation::<3>();
    separation::<4>();
}

/// The decay rate per period, `ln |x_k| / k`, of the real controller's loop
/// on the sampled plant (reading `latency` periods late), from a 1 mrad
/// offset, over the periods after the first `settle`.
fn simulated_rate<const N: usize>(
    plant: &StrictPlant<N>,
    dt: f64,
    latency: usize,
    mut law: impl FnMut(f64) -> f64,
    steps: usize,
) -> f64 {
    let (phi, gamma) = plant.sampled(dt).unwrap();
    let mut x = DVector::<f64>::zeros(phi.nrows());
    x[0] = 1e-3;
    let mut line = vec![0.0; latency];
    let mut norms = Vec::with_capacity(steps);
    for _ in 0..steps {
        let reading = x[0];
        let y = if latency == 0 {
            reading
        } else {
            line[latency - 1]
        };
        if latency > 0 {
            line.rotate_right(1);
            line[0] = reading;
        }
        let u = law(y);
        x = &phi * &x + &gamma * u;
        norms.push(
            x.norm()
                .max(line.iter().fold(0.0_f64, |m, v| m.max(v.abs()))),
        );
        // a growing loop: stop while the law is still linear (far below its
        // 1e9 V limit)
        if x.norm() > 1e6 {
            break;
        }
    }
    let steps = norms.len();
    let settle = steps / 2;
    // the least-squares slope of ln |x_k| over the second half (an
    // oscillating mode makes a two-point slope wander)
    let pts: Vec<(f64, f64)> = (settle..steps).map(|k| (k as f64, norms[k].ln())).collect();
    let n = pts.len() as f64;
    let (mx, my) = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
    sxy / sxx
}

/// A motor-link-like plant: current lag, back-EMF coupling, viscous friction.
fn coupled() -> StrictPlant<3> {
    let mut linear = SMatrix::<f64, 3, 3>::zeros();
    linear[(1, 1)] = -0.8; // viscous
    linear[(2, 1)] = -300.0; // back-EMF
    linear[(2, 2)] = -400.0; // R / L
    StrictPlant {
        b_u: 2.0e4,
        linear,
        friction: [None, Some((0.5, 1.0, 0.0, 0.0)), None],
    }
}

#[test]
fn the_radius_is_the_rate_of_the_real_controllers_loop() {
    let dt = 1e-3;
    let plant = coupled();
    let mut regimes = (0, 0);
    for (latency, omega) in [(0usize, 15.0), (1, 15.0), (2, 30.0), (3, 60.0)] {
        // PID of the double integrator with the chain's gain at low frequency
        let b0 = plant.b_u / 400.0;
        let pid_cfg = PidConfig::for_bandwidth(dt, 1e9, b0, omega);
        let mut pid = Pid::<f64, 2>::new(pid_cfg).unwrap();
        let (radius, _) = baseline_loop(&plant, &pid.linear_law(), dt, latency as u32).unwrap();
        let rate = simulated_rate(
            &plant,
            dt,
            latency,
            |y| pid.step(y, ReferenceN::constant(0.0)).v_unsaturated,
            6000,
        );
        assert!(
            (rate - radius.ln()).abs() < 0.02 * radius.ln().abs() + 5e-5,
            "pid, latency {latency}, omega {omega}: simulated {rate} vs ln radius {}",
            radius.ln()
        );
        if radius < 1.0 {
            regimes.0 += 1;
        } else {
            regimes.1 += 1;
        }
        let mut ladrc =
            Ladrc::<f64, 3>::new(LadrcConfig::for_bandwidth(dt, 1e9, plant.b_u, omega)).unwrap();
        let (radius, _) = baseline_loop(&plant, &ladrc.linear_law(), dt, latency as u32).unwrap();
        let rate = simulated_rate(
            &plant,
            dt,
            latency,
            |y| ladrc.step(y, ReferenceN::constant(0.0)).v_unsaturated,
            6000,
        );
        assert!(
            (rate - radius.ln()).abs() < 0.02 * radius.ln().abs() + 5e-5,
            "ladrc, latency {latency}, omega {omega}: simulated {rate} vs ln radius {}",
            radius.ln()
        );
    }
    // both a decaying and a growing loop among them
    assert!(regimes.0 > 0 && regimes.1 > 0, "{regimes:?}");
}
