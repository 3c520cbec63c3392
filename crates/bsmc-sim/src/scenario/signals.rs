//! References beyond the sine: a step and a ramp through a third-order
//! critically damped prefilter, a linear chirp, a minimum-jerk
//! point-to-point move and a sampled trajectory ([`Trajectory`], read from a
//! CSV file). Each gives `y_d - q0` and its first two derivatives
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

/// The fade-in envelope `f(t)` and its first four time derivatives: the
/// degree-9 smooth step `126 x^5 - 420 x^6 + 540 x^7 - 315 x^8 + 70 x^9`,
/// `x = t / secs`, 0 before `t = 0` and 1 from `secs` on; its first four
/// derivatives vanish at both ends. `secs <= 0`: 1 throughout (no fade).
pub(super) fn fade_envelope(secs: f64, t: f64) -> [f64; 5] {
    if secs.is_nan() || secs <= 0.0 || t >= secs {
        return [1.0, 0.0, 0.0, 0.0, 0.0];
    }
    if t <= 0.0 {
        return [0.0; 5];
    }
    const P: [f64; 10] = [0.0, 0.0, 0.0, 0.0, 0.0, 126.0, -420.0, 540.0, -315.0, 70.0];
    let x = t / secs;
    let mut out = [0.0; 5];
    let mut coef = P;
    let mut scale = 1.0;
    for (j, o) in out.iter_mut().enumerate() {
        // Horner on the j-th derivative's coefficients (degree 9 - j)
        let v = coef[..10 - j].iter().rev().fold(0.0, |acc, c| acc * x + c);
        *o = v * scale;
        // differentiate: coef[k] <- (k + 1) coef[k + 1]
        for k in 0..9 - j {
            coef[k] = (k + 1) as f64 * coef[k + 1];
        }
        coef[9 - j] = 0.0;
        scale /= secs;
    }
    out
}

/// `f(t) s(t)` and its derivatives to the fourth, by Leibniz's rule, from
/// the envelope's ([`fade_envelope`]) and the signal's (`s[k] = s^(k)`).
pub(super) fn faded(f: &[f64; 5], s: &[f64; 5]) -> [f64; 5] {
    const BINOMIAL: [[f64; 5]; 5] = [
        [1.0, 0.0, 0.0, 0.0, 0.0],
        [1.0, 1.0, 0.0, 0.0, 0.0],
        [1.0, 2.0, 1.0, 0.0, 0.0],
        [1.0, 3.0, 3.0, 1.0, 0.0],
        [1.0, 4.0, 6.0, 4.0, 1.0],
    ];
    core::array::from_fn(|k| (0..=k).map(|j| BINOMIAL[k][j] * f[j] * s[k - j]).sum())
}

/// Most rows a trajectory file may have (a 2 ms loop for 2,000 s): the
/// trajectory is held in memory.
pub const MAX_TRAJECTORY_ROWS: usize = 1_000_000;

/// A trajectory given at sample instants `t_k` (s, strictly increasing),
/// interpolated so that `y_d`, `y_d'` and `y_d''` are continuous and
/// consistent with each other (the law needs both derivatives):
///
/// * with the values alone, a natural cubic spline through them (`y''`
///   piecewise linear, 0 at both ends);
/// * with `y_d'` and `y_d''` given too, the quintic Hermite polynomial on each
///   interval that matches all three at both ends.
///
/// Before `t_0` the trajectory holds its first value and after the last
/// sample its last one, with zero derivatives (a derivative jumps there
/// unless the file starts and ends at rest).
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    t: Vec<f64>,
    y: Vec<f64>,
    /// `y'` at the samples (given, or 0 for the spline: unused there).
    v: Vec<f64>,
    /// `y''` at the samples (given, or the spline's second derivatives).
    a: Vec<f64>,
    hermite: bool,
}

impl Trajectory {
    /// A natural cubic spline through `(t, y)`.
    pub fn spline(t: Vec<f64>, y: Vec<f64>) -> Result<Self, String> {
        check_samples(&t, &[&y])?;
        let n = t.len();
        // second derivatives m: natural ends, tridiagonal system (Thomas).
        let mut m = vec![0.0; n];
        if n > 2 {
            let mut diag = vec![0.0; n];
            let mut rhs = vec![0.0; n];
            for i in 1..n - 1 {
                let (h0, h1) = (t[i] - t[i - 1], t[i + 1] - t[i]);
                diag[i] = 2.0 * (h0 + h1);
                rhs[i] = 6.0 * ((y[i + 1] - y[i]) / h1 - (y[i] - y[i - 1]) / h0);
                if i > 1 {
                    let w = h0 / diag[i - 1];
                    diag[i] -= w * h0;
                    rhs[i] -= w * rhs[i - 1];
                }
            }
            for i in (1..n - 1).rev() {
                let upper = if i + 1 < n - 1 { t[i + 1] - t[i] } else { 0.0 };
                m[i] = (rhs[i] - upper * m[i + 1]) / diag[i];
            }
        }
        Ok(Self {
            v: vec![0.0; n],
            t,
            y,
            a: m,
            hermite: false,
        })
    }

    /// Quintic Hermite interpolation of `(t, y, y', y'')`.
    pub fn hermite(t: Vec<f64>, y: Vec<f64>, v: Vec<f64>, a: Vec<f64>) -> Result<Self, String> {
        check_samples(&t, &[&y, &v, &a])?;
        Ok(Self {
            t,
            y,
            v,
            a,
            hermite: true,
        })
    }

    /// Reads a CSV file with a header row naming its columns: `t` (s) and
    /// `y_d` (rad, relative to the operating point), and optionally both
    /// `y_d_dot` (rad/s) and `y_d_ddot` (rad/s^2).
    pub fn from_csv(path: &std::path::Path) -> Result<Self, String> {
        let bytes = bsmc_log::read_bounded(path, crate::MAX_TRAJECTORY_BYTES)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        let mut reader = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .comment(Some(b'#'))
            .from_reader(bytes.as_slice());
        let headers = reader
            .headers()
            .map_err(|e| format!("{}: {e}", path.display()))?
            .clone();
        const KNOWN: [&str; 4] = ["t", "y_d", "y_d_dot", "y_d_ddot"];
        let mut index = [None; 4];
        for (i, h) in headers.iter().enumerate() {
            match KNOWN.iter().position(|k| *k == h) {
                Some(k) if index[k].is_none() => index[k] = Some(i),
                Some(_) => return Err(format!("{}: column `{h}` appears twice", path.display())),
                None => {
                    return Err(format!(
                    "{}: unknown column `{h}` (expected t, y_d and optionally y_d_dot, y_d_ddot)",
                    path.display()
                ))
                }
            }
        }
        let (Some(it), Some(iy)) = (index[0], index[1]) else {
            return Err(format!(
                "{}: needs a header row with columns `t` and `y_d` (found: {})",
                path.display(),
                headers.iter().collect::<Vec<_>>().join(", ")
            ));
        };
        let derivatives = match (index[2], index[3]) {
            (Some(a), Some(b)) => Some((a, b)),
            (None, None) => None,
            _ => {
                return Err(format!(
                    "{}: give both `y_d_dot` and `y_d_ddot`, or neither (then a spline gives them)",
                    path.display()
                ))
            }
        };
        let mut cols: [Vec<f64>; 4] = Default::default();
        for (row, record) in reader.records().enumerate() {
            if row >= MAX_TRAJECTORY_ROWS {
                return Err(format!(
                    "{}: more than {MAX_TRAJECTORY_ROWS} rows",
                    path.display()
                ));
            }
            let record = record.map_err(|e| format!("{}: {e}", path.display()))?;
            let line = record.position().map_or(row + 2, |p| p.line() as usize);
            let field = |i: usize, name: &str| -> Result<f64, String> {
                let text = record.get(i).unwrap_or("");
                text.parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| {
                        format!(
                            "{} line {line}: `{name}` = `{text}` is not a finite number",
                            path.display()
                        )
                    })
            };
            cols[0].push(field(it, "t")?);
            cols[1].push(field(iy, "y_d")?);
            if let Some((a, b)) = derivatives {
                cols[2].push(field(a, "y_d_dot")?);
                cols[3].push(field(b, "y_d_ddot")?);
            }
        }
        let [t, y, v, a] = cols;
        let built = if derivatives.is_some() {
            Self::hermite(t, y, v, a)
        } else {
            Self::spline(t, y)
        };
        built.map_err(|e| format!("{}: {e}", path.display()))
    }

    /// The coefficients `c0 .. c5` of interval `i`'s quintic in `t - t_i`
    /// (length `h`), matching `y`, `y'`, `y''` at both ends.
    fn quintic(&self, i: usize, h: f64) -> [f64; 6] {
        let (y0, v0, a0) = (self.y[i], self.v[i], self.a[i]);
        let (y1, v1, a1) = (self.y[i + 1], self.v[i + 1], self.a[i + 1]);
        let c2 = 0.5 * a0;
        let dy = y1 - (y0 + v0 * h + c2 * h * h);
        let dv = v1 - (v0 + 2.0 * c2 * h);
        let da = a1 - a0;
        let (h2, h3) = (h * h, h * h * h);
        let c3 = (10.0 * dy - 4.0 * dv * h + 0.5 * da * h2) / h3;
        let c4 = (-15.0 * dy + 7.0 * dv * h - da * h2) / (h3 * h);
        let c5 = (6.0 * dy - 3.0 * dv * h + 0.5 * da * h2) / (h3 * h2);
        [y0, v0, c2, c3, c4, c5]
    }

    /// `(y, y', y'')` at `t`.
    pub fn at(&self, t: f64) -> Triple {
        let n = self.t.len();
        let (Some(&first), Some(&last)) = (self.t.first(), self.t.last()) else {
            return (0.0, 0.0, 0.0);
        };
        if t.is_nan() || t <= first {
            return (self.y[0], 0.0, 0.0);
        }
        if t >= last {
            return (self.y[n - 1], 0.0, 0.0);
        }
        // the interval [t_i, t_(i+1)) holding t
        let i = self.t.partition_point(|&x| x <= t).clamp(1, n - 1) - 1;
        let h = self.t[i + 1] - self.t[i];
        let tau = t - self.t[i];
        if self.hermite {
            let [y0, v0, c2, c3, c4, c5] = self.quintic(i, h);
            let y = y0 + tau * (v0 + tau * (c2 + tau * (c3 + tau * (c4 + tau * c5))));
            let v = v0 + tau * (2.0 * c2 + tau * (3.0 * c3 + tau * (4.0 * c4 + tau * 5.0 * c5)));
            let a = 2.0 * c2 + tau * (6.0 * c3 + tau * (12.0 * c4 + tau * 20.0 * c5));
            (y, v, a)
        } else {
            let (m0, m1) = (self.a[i], self.a[i + 1]);
            let (y0, y1) = (self.y[i], self.y[i + 1]);
            let u = h - tau;
            let y = (m0 * u * u * u + m1 * tau * tau * tau) / (6.0 * h)
                + (y0 / h - m0 * h / 6.0) * u
                + (y1 / h - m1 * h / 6.0) * tau;
            let v =
                (-m0 * u * u + m1 * tau * tau) / (2.0 * h) + (y1 - y0) / h - (m1 - m0) * h / 6.0;
            let a = (m0 * u + m1 * tau) / h;
            (y, v, a)
        }
    }
}

impl Trajectory {
    /// `(y''', y'''')` at `t`, for the order-`n` laws: the Hermite
    /// quintic's (both may jump at the samples: each interval's quintic
    /// matches `y`, `y'`, `y''` only), or the spline's piecewise constant
    /// third derivative and zero fourth; zero outside the samples.
    pub(super) fn higher(&self, t: f64) -> (f64, f64) {
        let n = self.t.len();
        let (Some(&first), Some(&last)) = (self.t.first(), self.t.last()) else {
            return (0.0, 0.0);
        };
        if t.is_nan() || t <= first || t >= last {
            return (0.0, 0.0);
        }
        let i = self.t.partition_point(|&x| x <= t).clamp(1, n - 1) - 1;
        let h = self.t[i + 1] - self.t[i];
        let tau = t - self.t[i];
        if self.hermite {
            let [_, _, _, c3, c4, c5] = self.quintic(i, h);
            (
                6.0 * c3 + tau * (24.0 * c4 + tau * 60.0 * c5),
                24.0 * c4 + tau * 120.0 * c5,
            )
        } else {
            ((self.a[i + 1] - self.a[i]) / h, 0.0)
        }
    }
}

fn check_samples(t: &[f64], columns: &[&Vec<f64>]) -> Result<(), String> {
    if t.len() < 2 {
        return Err(format!("needs at least 2 samples, got {}", t.len()));
    }
    if t.len() > MAX_TRAJECTORY_ROWS {
        return Err(format!("more than {MAX_TRAJECTORY_ROWS} samples"));
    }
    if let Some(c) = columns.iter().find(|c| c.len() != t.len()) {
        return Err(format!("{} values for {} instants", c.len(), t.len()));
    }
    if let Some(x) = t
        .iter()
        .chain(columns.iter().flat_map(|c| c.iter()))
        .find(|x| !x.is_finite())
    {
        return Err(format!("{x} is not a finite number"));
    }
    if let Some(k) = t.windows(2).position(|w| w[1] <= w[0]) {
        return Err(format!(
            "`t` must increase strictly: {} at sample {} follows {}",
            t[k + 1],
            k + 2,
            t[k]
        ));
    }
    if t[0] < 0.0 {
        return Err(format!("`t` starts at {} < 0", t[0]));
    }
    Ok(())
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
    fn the_fade_in_starts_at_rest_ends_smoothly_and_its_derivatives_match_differences() {
        let secs = 0.8;
        // the envelope: 0 and 1 at its ends with every derivative 0 there,
        // monotone between, and x = 1/2 at the middle (the step is odd)
        assert_eq!(fade_envelope(secs, 0.0), [0.0; 5]);
        assert_eq!(fade_envelope(secs, secs), [1.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(fade_envelope(0.0, 0.1), [1.0, 0.0, 0.0, 0.0, 0.0]);
        assert!((fade_envelope(secs, 0.5 * secs)[0] - 0.5).abs() < 1e-12);
        for end in [1e-9, secs - 1e-9] {
            let e = fade_envelope(secs, end);
            for (j, d) in e.iter().enumerate().skip(1) {
                assert!(
                    d.abs() < 1e-3,
                    "f^({j})({end}) = {d}: not at rest at the end"
                );
            }
        }
        // the faded sine and each derivative against the central difference
        // of the one below, to the fourth (the order-4 law's y_d^(4))
        let (a, w): (f64, f64) = (0.005, 1.2566);
        let signal = |t: f64| {
            let sine: [f64; 5] = core::array::from_fn(|k| {
                a * w.powi(k as i32) * (w * t + k as f64 * core::f64::consts::FRAC_PI_2).sin()
            });
            faded(&fade_envelope(secs, t), &sine)
        };
        let h = 1e-5;
        let mut last = 0.0_f64;
        for i in 1..400 {
            let t = 1.2 * secs * f64::from(i) / 400.0;
            let (y, yp, ym) = (signal(t), signal(t + h), signal(t - h));
            for k in 1..5 {
                let d = (yp[k - 1] - ym[k - 1]) / (2.0 * h);
                let tol = 1e-6 * (1.0 + y[k].abs()) * 10f64.powi(k as i32);
                assert!((d - y[k]).abs() <= tol, "t={t}: y^({k}) {} vs {d}", y[k]);
            }
            let env = fade_envelope(secs, t)[0];
            assert!(env >= last, "monotone");
            last = env;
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
        // sampled trajectories, away from their ends (where they are held)
        let ts: Vec<f64> = (0..40)
            .map(|k| 0.05 * f64::from(k) + 0.01 * f64::from(k % 3))
            .collect();
        let ys: Vec<f64> = ts
            .iter()
            .map(|t| 0.2 * (2.0 * t).sin() + 0.05 * t)
            .collect();
        let spline = Trajectory::spline(ts.clone(), ys.clone()).unwrap();
        let end = *ts.last().unwrap();
        consistent("spline", |t| spline.at(t), end, &[0.0, end]);
        let vs: Vec<f64> = ts.iter().map(|t| 0.4 * (2.0 * t).cos() + 0.05).collect();
        let acc: Vec<f64> = ts.iter().map(|t| -0.8 * (2.0 * t).sin()).collect();
        let quintic = Trajectory::hermite(ts.clone(), ys.clone(), vs, acc).unwrap();
        consistent("hermite", |t| quintic.at(t), end, &[0.0, end]);
    }

    #[test]
    fn trajectories_pass_through_their_samples_and_a_sampled_sine_comes_back() {
        let ts: Vec<f64> = (0..=200).map(|k| 0.01 * f64::from(k)).collect();
        let f = |t: f64| {
            (
                0.3 * (3.0 * t).sin(),
                0.9 * (3.0 * t).cos(),
                -2.7 * (3.0 * t).sin(),
            )
        };
        let ys: Vec<f64> = ts.iter().map(|&t| f(t).0).collect();
        let vs: Vec<f64> = ts.iter().map(|&t| f(t).1).collect();
        let acc: Vec<f64> = ts.iter().map(|&t| f(t).2).collect();
        let spline = Trajectory::spline(ts.clone(), ys.clone()).unwrap();
        let quintic = Trajectory::hermite(ts.clone(), ys.clone(), vs, acc).unwrap();
        for (k, &t) in ts.iter().enumerate().skip(1).take(198) {
            assert!(
                (spline.at(t).0 - ys[k]).abs() < 1e-12,
                "spline through sample {k}"
            );
            let q = quintic.at(t);
            let want = f(t);
            assert!(
                (q.0 - want.0).abs() < 1e-12 && (q.1 - want.1).abs() < 1e-9,
                "{k}"
            );
        }
        // between the samples, away from the natural ends: close to the sine
        for k in 20..180 {
            let t = 0.01 * f64::from(k) + 0.005;
            let (s, q, want) = (spline.at(t), quintic.at(t), f(t));
            assert!(
                (s.0 - want.0).abs() < 1e-7 && (s.1 - want.1).abs() < 1e-4,
                "spline {t}"
            );
            assert!(
                (s.2 - want.2).abs() < 1e-2,
                "spline y'' {t}: {} vs {}",
                s.2,
                want.2
            );
            assert!(
                (q.0 - want.0).abs() < 1e-12 && (q.2 - want.2).abs() < 1e-7,
                "hermite {t}"
            );
        }
        // held outside the samples
        assert_eq!(spline.at(-1.0), (ys[0], 0.0, 0.0));
        assert_eq!(spline.at(5.0), (*ys.last().unwrap(), 0.0, 0.0));
        assert_eq!(spline.at(f64::NAN), (ys[0], 0.0, 0.0));
    }

    #[test]
    fn bad_samples_and_files_are_errors_that_say_what_is_wrong() {
        let e = Trajectory::spline(vec![0.0], vec![0.0]).unwrap_err();
        assert!(e.contains("at least 2"), "{e}");
        let e = Trajectory::spline(vec![0.0, 0.1, 0.1], vec![0.0; 3]).unwrap_err();
        assert!(e.contains("increase strictly"), "{e}");
        let e = Trajectory::spline(vec![0.0, f64::NAN], vec![0.0; 2]).unwrap_err();
        assert!(e.contains("finite"), "{e}");
        let dir = std::env::temp_dir().join(format!("bsmc-traj-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for (text, needle) in [
            ("t,yd\n0,0\n1,1\n", "unknown column `yd`"),
            ("t\n0\n1\n", "columns `t` and `y_d`"),
            (
                "t,y_d,y_d_dot\n0,0,0\n1,1,0\n",
                "both `y_d_dot` and `y_d_ddot`",
            ),
            ("t,y_d\n0,0\n1,abc\n", "line 3: `y_d` = `abc`"),
            ("t,y_d\n0,0\n1,inf\n", "not a finite number"),
        ] {
            let path = dir.join("bad.csv");
            std::fs::write(&path, text).unwrap();
            let e = Trajectory::from_csv(&path).unwrap_err();
            assert!(e.contains(needle), "{text:?}: {e}");
        }
        let path = dir.join("good.csv");
        std::fs::write(&path, "# a comment\nt, y_d\n0, 0\n0.5, 0.1\n1.0, 0.1\n").unwrap();
        let traj = Trajectory::from_csv(&path).unwrap();
        assert_eq!(traj.t.len(), 3);
        assert!((traj.at(0.5).0 - 0.1).abs() < 1e-15);
        let e = Trajectory::from_csv(&dir.join("missing.csv")).unwrap_err();
        assert!(e.contains("missing.csv"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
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
