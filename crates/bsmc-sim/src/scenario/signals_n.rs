//! Every reference kind with its first four derivatives, for the order-`n`
//! laws (MODEL.md section 9: the law of order `n` needs `y_d .. y_d^(n)`).
//! Closed forms throughout, the first three the `n = 2` ones of
//! [`super::signals`] wherever the reference is the same:
//! - the **step** and the **ramp** through the critically damped prefilter
//!   `1 / (tau s + 1)^m` of order `m = max(3, n)` (MODEL.md section 9: "a
//!   step through an n-th order prefilter"), so that `y_d .. y_d^(m-1)` are
//!   continuous and `y_d^(m)` is finite (it jumps at the start): for `n <= 3`
//!   the link's third-order prefilter, for the flexible joint a fourth-order
//!   one;
//! - the **chirp** `a sin(phi)`, `phi' = w`, `w' = k` constant during the
//!   sweep: `y''' = -a (3 k w sin + w^3 cos)` and
//!   `y'''' = a ((w^4 - 3 k^2) sin - 6 k w^2 cos)`; as for the link, its
//!   derivatives jump at the start, and `y''` on at the end of the sweep;
//! - the **minimum-jerk move**: its quintic's third and fourth derivatives
//!   (`y'''` jumps at both ends);
//! - the **trajectory** (CSV): its interpolant's (a natural cubic spline's
//!   third derivative is piecewise constant and its fourth zero; the Hermite
//!   quintic's both piecewise polynomial), so both jump at the samples: a
//!   smooth trajectory sampled finely keeps those jumps small. (Not through
//!   a prefilter: that would need a state, and every reference here is a
//!   function of time.)
//!
//! The sine (with its schedule and fade-in) is in `Scenario::reference_n`.

/// `y, y', .., y''''` of a reference relative to the operating point.
pub(super) type Derivatives = [f64; 5];

/// A step of height `a` at `t = 0` through `1 / (tau s + 1)^m` (`1 <= m <=
/// 8`): `y = a (1 - e^(-x) sum_(j<m) x^j / j!)`, `x = t / tau`, and its
/// derivatives `y^(k) = a tau^-k Q_k(x) e^(-x)` with `Q_0 = -sum_(j<m) x^j
/// / j!` and `Q_k = Q_(k-1)' - Q_(k-1)`; 0 before the step.
pub(super) fn filtered_step(a: f64, tau: f64, m: usize, t: f64) -> Derivatives {
    let mut out = [0.0; 5];
    if t <= 0.0 {
        return out;
    }
    let m = m.clamp(1, 8);
    let x = t / tau;
    let e = (-x).exp();
    // Q as coefficients of x^0 .. x^8
    let mut q = [0.0; 9];
    let mut fact = 1.0;
    for (j, c) in q.iter_mut().enumerate().take(m) {
        if j > 0 {
            fact *= j as f64;
        }
        *c = -1.0 / fact;
    }
    let mut scale = 1.0;
    for (k, o) in out.iter_mut().enumerate() {
        let poly = q.iter().rev().fold(0.0, |acc, c| acc * x + c);
        *o = if k == 0 {
            a * (1.0 + poly * e)
        } else {
            a * scale * poly * e
        };
        // Q <- Q' - Q
        let mut next = [0.0; 9];
        for (i, n) in next.iter_mut().enumerate() {
            let derivative = q.get(i + 1).map_or(0.0, |c| (i + 1) as f64 * c);
            *n = derivative - q[i];
        }
        q = next;
        scale /= tau;
    }
    out
}

/// A ramp of slope `rate` from `t = 0` through the same prefilter: `y =
/// rate (t - m tau + tau e^(-x) sum_(i<m) (m - i) x^i / i!)`, and `y^(k) =
/// rate s^(k-1)` with `s` the unit step's response ([`filtered_step`]).
pub(super) fn filtered_ramp(rate: f64, tau: f64, m: usize, t: f64) -> Derivatives {
    let mut out = [0.0; 5];
    if t <= 0.0 {
        return out;
    }
    let m = m.clamp(1, 8);
    let x = t / tau;
    let (mut sum, mut term) = (0.0, 1.0);
    for i in 0..m {
        if i > 0 {
            term *= x / i as f64;
        }
        sum += (m - i) as f64 * term;
    }
    out[0] = rate * (t - m as f64 * tau + tau * (-x).exp() * sum);
    let s = filtered_step(rate, tau, m, t);
    out[1..].copy_from_slice(&s[..4]);
    out
}

/// The chirp's third and fourth derivatives (see [`super::signals::chirp`]).
pub(super) fn chirp_higher(a: f64, w0: f64, w1: f64, sweep: f64, t: f64) -> (f64, f64) {
    if t <= 0.0 {
        return (0.0, 0.0);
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
    let w2 = w * w;
    (
        -a * (3.0 * dw * w * s + w2 * w * c),
        a * ((w2 * w2 - 3.0 * dw * dw) * s - 6.0 * dw * w2 * c),
    )
}

/// The minimum-jerk move's third and fourth derivatives (see
/// [`super::signals::min_jerk`]): 0 outside the move.
pub(super) fn min_jerk_higher(a: f64, d: f64, t: f64) -> (f64, f64) {
    if t <= 0.0 || t >= d {
        return (0.0, 0.0);
    }
    let u = t / d;
    let d3 = d * d * d;
    (
        a / d3 * (60.0 - 360.0 * u + 360.0 * u * u),
        a / (d3 * d) * (-360.0 + 720.0 * u),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each derivative equals the central difference of the one below it,
    /// away from the instants where one may jump.
    fn consistent(name: &str, f: impl Fn(f64) -> Derivatives, t_end: f64, kinks: &[f64]) {
        let h = 1e-5;
        for i in 1..1000 {
            let t = t_end * f64::from(i) / 1000.0;
            if kinks.iter().any(|k| (t - k).abs() < 10.0 * h) {
                continue;
            }
            let (y, p, m) = (f(t), f(t + h), f(t - h));
            for k in 1..5 {
                let fd = (p[k - 1] - m[k - 1]) / (2.0 * h);
                let tol = 1e-4 * (1.0 + y[k].abs()) + 1e-6 * y[k - 1].abs();
                assert!(
                    (fd - y[k]).abs() <= tol,
                    "{name} t={t}: y^({k}) {} vs difference {fd}",
                    y[k]
                );
            }
        }
    }

    #[test]
    fn every_kind_has_four_derivatives_that_match_differences() {
        for m in [3, 4] {
            consistent(
                &format!("step m={m}"),
                |t| filtered_step(0.2, 0.15, m, t),
                2.0,
                &[0.0],
            );
            consistent(
                &format!("ramp m={m}"),
                |t| filtered_ramp(0.3, 0.1, m, t),
                2.0,
                &[0.0],
            );
        }
        let chirp = |t| {
            let (y, v, a) = super::super::signals::chirp(0.01, 1.0, 8.0, 1.5, t);
            let (j, s) = chirp_higher(0.01, 1.0, 8.0, 1.5, t);
            [y, v, a, j, s]
        };
        consistent("chirp", chirp, 3.0, &[0.0, 1.5]);
        let mj = |t| {
            let (y, v, a) = super::super::signals::min_jerk(0.4, 0.8, t);
            let (j, s) = min_jerk_higher(0.4, 0.8, t);
            [y, v, a, j, s]
        };
        consistent("min-jerk", mj, 1.5, &[0.0, 0.8]);
    }

    #[test]
    fn the_third_order_prefilter_is_the_links() {
        for i in 1..200 {
            let t = f64::from(i) * 0.01;
            let n = filtered_step(0.2, 0.15, 3, t);
            let (y, v, a) = super::super::signals::filtered_step(0.2, 0.15, t);
            for (x, r) in [(n[0], y), (n[1], v), (n[2], a)] {
                assert!(
                    (x - r).abs() <= 1e-14 * (1.0 + r.abs()),
                    "step t={t}: {x} vs {r}"
                );
            }
            let n = filtered_ramp(0.3, 0.1, 3, t);
            let (y, v, a) = super::super::signals::filtered_ramp(0.3, 0.1, t);
            for (x, r) in [(n[0], y), (n[1], v), (n[2], a)] {
                assert!(
                    (x - r).abs() <= 1e-14 * (1.0 + r.abs()),
                    "ramp t={t}: {x} vs {r}"
                );
            }
        }
    }

    #[test]
    fn a_prefilter_of_order_m_is_smooth_to_m_minus_1() {
        // at t = 0+ every derivative below m vanishes and the m-th is a / tau^m
        let (a, tau) = (0.2, 0.1);
        for m in [3usize, 4] {
            let y = filtered_step(a, tau, m, 1e-12);
            for (k, v) in y.iter().enumerate().take(m).skip(1) {
                assert!(v.abs() < 1e-6, "m={m}: y^({k})(0+) = {v}");
            }
            let top = a / tau.powi(m as i32);
            if let Some(v) = y.get(m) {
                assert!(
                    (v - top).abs() < 1e-5 * top,
                    "m={m}: y^({m})(0+) = {v}, {top}"
                );
            }
        }
    }
}
