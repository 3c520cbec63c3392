//! References beyond the sine: a step and a ramp through a third-order
//! critically damped prefilter, a linear chirp and a minimum-jerk
//! point-to-point move. Each gives `y_d - q0` and its first two derivatives
//! in closed form (the law needs `y_d'` and `y_d''`). The step, the ramp and
//! the move start at rest and are continuous in `y_d`, `y_d'` and `y_d''`;
//! the chirp, like the sine, starts with velocity `a w0` (its `y_d'` and
//! `y_d''` jump at the start) and its `y_d''` jumps at the end of the sweep.

/// `(y, y', y'')` of a reference relative to the operating point.
pub(super) type Triple = (f64, f64, f64);

/// A step of height `a` at `t = 0` through the prefilter `1 / (tau s + 1)^3`:
/// `y = a (1 - e^(-x) (1 + x + x^2/2))`, `x = t / tau`; 0 before the step.
pub(super) fn filtered_step(a: f64, tau: f64, t: f64) -> Triple {
    if t <= 0.0 {
        return (0.0, 0.0, 0.0);
    }
    let x = t / tau;
    let e = (-x).exp();
    (
        a * (1.0 - e * (1.0 + x + 0.5 * x * x)),
        a * 0.5 * x * x * e / tau,
        a * (x - 0.5 * x * x) * e / (tau * tau),
    )
}

/// A ramp of slope `rate` from `t = 0` through the same prefilter (the
/// integral of [`filtered_step`] with `a = rate`):
/// `y = rate (t - 3 tau + e^(-x) (3 tau + 2 t + t^2 / (2 tau)))`.
pub(super) fn filtered_ramp(rate: f64, tau: f64, t: f64) -> Triple {
    if t <= 0.0 {
        return (0.0, 0.0, 0.0);
    }
    let (v, a, _) = filtered_step(rate, tau, t);
    let e = (-t / tau).exp();
    let y = rate * (t - 3.0 * tau + e * (3.0 * tau + 2.0 * t + t * t / (2.0 * tau)));
    (y, v, a)
}

/// `a sin(phi(t))` with the angular frequency rising linearly from `w0` to
/// `w1` over `sweep` seconds from `t = 0`, then held at `w1` (phase
/// continuous); 0 before the start.
pub(super) fn chirp(a: f64, w0: f64, w1: f64, sweep: f64, t: f64) -> Triple {
    if t <= 0.0 {
        return (0.0, 0.0, 0.0);
    }
    let k = (w1 - w0) / sweep;
    let (phi, w, dw) = if t <= sweep {
        (w0 * t + 0.5 * k * t * t, w0 + k * t, k)
    } else {
        (
            w0 * sweep + 0.5 * k * sweep * sweep + w1 * (t - sweep),
            w1,
            0.0,
        )
    };
    let (s, c) = phi.sin_cos();
    (a * s, a * w * c, a * (dw * c - w * w * s))
}

/// A minimum-jerk move of `a` over `d` seconds from `t = 0`:
/// `y = a (10 u^3 - 15 u^4 + 6 u^5)`, `u = t / d` clipped to `[0, 1]`.
pub(super) fn min_jerk(a: f64, d: f64, t: f64) -> Triple {
    let u = (t / d).clamp(0.0, 1.0);
    let (u2, u3) = (u * u, u * u * u);
    (
        a * (10.0 * u3 - 15.0 * u2 * u2 + 6.0 * u2 * u3),
        a / d * (30.0 * u2 - 60.0 * u3 + 30.0 * u2 * u2),
        a / (d * d) * (60.0 * u - 180.0 * u2 + 120.0 * u3),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `y'` and `y''` equal central differences of `y` and `y'` at many
    /// instants (away from the instants where a derivative is allowed to
    /// jump: the start, and the chirp's end of sweep).
    fn consistent(name: &str, f: impl Fn(f64) -> Triple, t_end: f64, kinks: &[f64]) {
        let h = 1e-6;
        for i in 1..2000 {
            let t = t_end * f64::from(i) / 2000.0;
            if kinks.iter().any(|k| (t - k).abs() < 10.0 * h) {
                continue;
            }
            let (y, v, a) = f(t);
            let (yp, vp, _) = f(t + h);
            let (ym, vm, _) = f(t - h);
            let dv = (yp - ym) / (2.0 * h);
            let da = (vp - vm) / (2.0 * h);
            let scale_v = 1e-6 * (1.0 + v.abs()) + 1e-9 * y.abs().max(1.0);
            let scale_a = 1e-5 * (1.0 + a.abs());
            assert!((dv - v).abs() <= scale_v, "{name} t={t}: y' {v} vs {dv}");
            assert!((da - a).abs() <= scale_a, "{name} t={t}: y'' {a} vs {da}");
        }
    }

    #[test]
    fn derivatives_match_finite_differences() {
        consistent("step", |t| filtered_step(0.1, 0.05, t), 1.0, &[0.0]);
        consistent("ramp", |t| filtered_ramp(0.2, 0.05, t), 2.0, &[0.0]);
        consistent(
            "chirp",
            |t| chirp(0.01, 1.0, 20.0, 3.0, t),
            5.0,
            &[0.0, 3.0],
        );
        consistent("min-jerk", |t| min_jerk(0.3, 1.5, t), 2.0, &[0.0, 1.5]);
    }

    #[test]
    fn each_reference_starts_at_rest_and_ends_where_it_should() {
        // (the chirp, like the sine, starts with velocity a w0)
        for f in [
            &(|t| filtered_step(0.1, 0.05, t)) as &dyn Fn(f64) -> Triple,
            &|t| filtered_ramp(0.2, 0.05, t),
            &|t| min_jerk(0.3, 1.5, t),
        ] {
            assert_eq!(f(0.0), (0.0, 0.0, 0.0));
            let (y, v, _) = f(1e-9);
            assert!(y.abs() < 1e-9 && v.abs() < 1e-7, "{y} {v}");
        }
        let (y, v, a) = filtered_step(0.1, 0.05, 5.0);
        assert!((y - 0.1).abs() < 1e-12 && v.abs() < 1e-12 && a.abs() < 1e-10);
        let (_, v, a) = filtered_ramp(0.2, 0.05, 5.0);
        assert!((v - 0.2).abs() < 1e-12 && a.abs() < 1e-10);
        assert_eq!(min_jerk(0.3, 1.5, 2.0), (0.3, 0.0, 0.0));
        let (y, v, _) = chirp(0.01, 1.0, 20.0, 3.0, 1e-9);
        assert!(y.abs() < 1e-10 && (v - 0.01).abs() < 1e-9);
    }
}
