//! The modulating-function design: each window's integrals of the angle and
//! the voltage terms, and the least-squares solve on them.

use super::*;

/// Samples of one window: the angle integrals' weights and the voltage's.
pub(super) struct Window {
    pub(super) run: usize,
    pub(super) t: f64,
    pub(super) lhs: f64,
    /// `int w cos q dt`.
    pub(super) cos: f64,
    /// `int w sgn(q') dt`.
    pub(super) sgn: f64,
    /// `int w' q dt`.
    pub(super) visc: f64,
    /// Range into [`Design::zoh`].
    pub(super) zoh: std::ops::Range<usize>,
    /// Range into [`Design::angle`].
    pub(super) angle: std::ops::Range<usize>,
}

/// All windows of all runs.
pub(super) struct Design {
    pub(super) windows: Vec<Window>,
    /// `(V_i, int_(t_i)^(t_(i+1)) w dt)` of every window.
    pub(super) zoh: Vec<(f64, f64)>,
    /// How each window's sums depend on each angle sample: `(sample,
    /// d lhs / d q_i, d visc / d q_i, d cos / d q_i)`.
    pub(super) angle: Vec<(usize, f64, f64, f64)>,
    pub(super) gravity: bool,
}

/// `w(u) = (1 - u^2)^4`, `u = s / h`.
pub(super) fn bump(u: f64) -> f64 {
    if u.abs() >= 1.0 {
        0.0
    } else {
        let a = 1.0 - u * u;
        a * a * a * a
    }
}

/// `dw/ds`.
pub(super) fn bump_d1(u: f64, h: f64) -> f64 {
    if u.abs() >= 1.0 {
        0.0
    } else {
        let a = 1.0 - u * u;
        -8.0 * u * a * a * a / h
    }
}

/// `d^2w/ds^2`.
pub(super) fn bump_d2(u: f64, h: f64) -> f64 {
    if u.abs() >= 1.0 {
        0.0
    } else {
        let a = 1.0 - u * u;
        a * a * (56.0 * u * u - 8.0) / (h * h)
    }
}

/// `int_(-1)^u (1 - x^2)^4 dx` (u clipped to [-1, 1]).
pub(super) fn bump_integral(u: f64) -> f64 {
    let u = u.clamp(-1.0, 1.0);
    let f = |x: f64| {
        let x2 = x * x;
        x * (1.0 + x2 * (-4.0 / 3.0 + x2 * (6.0 / 5.0 + x2 * (-4.0 / 7.0 + x2 / 9.0))))
    };
    f(u) - f(-1.0)
}

/// Central-difference velocity over `m` samples each side.
pub(super) fn smoothed_velocity(t: &[f64], y: &[f64], m: usize) -> Vec<f64> {
    let n = t.len();
    (0..n)
        .map(|i| {
            let a = i.saturating_sub(m);
            let b = (i + m).min(n - 1);
            if b > a {
                (y[b] - y[a]) / (t[b] - t[a])
            } else {
                0.0
            }
        })
        .collect()
}

pub(super) fn build_design(
    runs: &[RunData],
    o: &IdentifyOptions,
) -> Result<(Design, Vec<usize>), IdentifyError> {
    let h = o.half_width_secs;
    let mut windows = Vec::new();
    let mut zoh = Vec::new();
    let mut angle = Vec::new();
    let mut totals = Vec::new();
    for (r, run) in runs.iter().enumerate() {
        let n = run.t.len();
        let dur = run.duration_secs();
        if n < 20 || dur < 2.0 * h {
            return Err(IdentifyError::TooShort {
                source_name: run.name.clone(),
                duration_secs: dur,
                samples: n,
                needed_secs: 2.0 * h,
            });
        }
        let dt = dur / (n - 1) as f64;
        if 2.0 * h < 10.0 * dt {
            return Err(IdentifyError::BadOption {
                option: "half_width_secs",
                message: format!(
                    "{h} s: a window needs at least 10 samples ({}: one every {dt:.3e} s on average)",
                    run.name
                ),
            });
        }
        let m = ((0.5 * o.velocity_span_secs / dt).round() as usize).max(1);
        let vel = smoothed_velocity(&run.t, &run.y, m);
        let (t, q, volts) = (&run.t, &run.y, &run.volts);
        let mut total = 0usize;
        let mut tc = t[0] + h;
        let mut lo = 0usize;
        while tc + h <= t[n - 1] {
            total += 1;
            while lo + 1 < n && t[lo + 1] <= tc - h {
                lo += 1;
            }
            // samples lo ..= hi cover [tc - h, tc + h]
            let mut hi = lo;
            while hi + 1 < n && t[hi] < tc + h {
                hi += 1;
            }
            let inside = (lo..=hi).filter(|&i| (t[i] - tc).abs() < h).count();
            let stuck = (lo..=hi)
                .filter(|&i| (t[i] - tc).abs() < h && vel[i].abs() < o.stick_velocity_rad_s)
                .count();
            if inside >= 5 && (stuck as f64) <= o.max_stuck_fraction * inside as f64 {
                let (mut lhs, mut cs, mut sg, mut vi) = (0.0, 0.0, 0.0, 0.0);
                let start = zoh.len();
                let a_start = angle.len();
                // trapezoid weights of the samples lo ..= hi
                let mut trap = vec![0.0; hi - lo + 1];
                for i in lo..hi {
                    let dt_i = t[i + 1] - t[i];
                    trap[i - lo] += 0.5 * dt_i;
                    trap[i + 1 - lo] += 0.5 * dt_i;
                }
                for (j, tw) in trap.iter().enumerate() {
                    let i = lo + j;
                    let u = (t[i] - tc) / h;
                    if u.abs() < 1.0 {
                        angle.push((
                            i,
                            tw * bump_d2(u, h),
                            tw * bump_d1(u, h),
                            -tw * bump(u) * q[i].sin(),
                        ));
                    }
                }
                for i in lo..hi {
                    let (ua, ub) = ((t[i] - tc) / h, (t[i + 1] - tc) / h);
                    let dt_i = t[i + 1] - t[i];
                    let tr = |fa: f64, fb: f64| 0.5 * (fa + fb) * dt_i;
                    lhs += tr(bump_d2(ua, h) * q[i], bump_d2(ub, h) * q[i + 1]);
                    cs += tr(bump(ua) * q[i].cos(), bump(ub) * q[i + 1].cos());
                    sg += tr(bump(ua) * sgn(vel[i]), bump(ub) * sgn(vel[i + 1]));
                    vi += tr(bump_d1(ua, h) * q[i], bump_d1(ub, h) * q[i + 1]);
                    let wz = h * (bump_integral(ub) - bump_integral(ua));
                    if wz != 0.0 {
                        zoh.push((volts[i], wz));
                    }
                }
                windows.push(Window {
                    run: r,
                    t: tc,
                    lhs,
                    cos: cs,
                    sgn: sg,
                    visc: vi,
                    zoh: start..zoh.len(),
                    angle: a_start..angle.len(),
                });
            }
            tc += o.stride_secs;
        }
        totals.push(total);
    }
    Ok((
        Design {
            windows,
            zoh,
            angle,
            gravity: o.gravity,
        },
        totals,
    ))
}

impl Design {
    /// Number of linear parameters (without gravity: 4).
    pub(super) fn n_linear(&self) -> usize {
        if self.gravity {
            5
        } else {
            4
        }
    }

    /// The deadzone columns of window `w`.
    pub(super) fn dz_columns(&self, w: &Window, d_r: f64, d_l: f64) -> (f64, f64) {
        let (mut a, mut b) = (0.0, 0.0);
        for &(v, wz) in &self.zoh[w.zoh.clone()] {
            if v > d_r {
                a += wz * (v - d_r);
            }
            if v < d_l {
                b += wz * (v - d_l);
            }
        }
        (a, b)
    }

    /// `d(col_br)/d(d_r)` and `d(col_bl)/d(d_l)` of window `w`.
    pub(super) fn dz_slopes(&self, w: &Window, d_r: f64, d_l: f64) -> (f64, f64) {
        let (mut a, mut b) = (0.0, 0.0);
        for &(v, wz) in &self.zoh[w.zoh.clone()] {
            if v > d_r {
                a -= wz;
            }
            if v < d_l {
                b -= wz;
            }
        }
        (a, b)
    }

    /// The linear regressor row of window `w` (`b_r, b_l, [a_g,] a_c, a_v`).
    pub(super) fn row(&self, w: &Window, d_r: f64, d_l: f64) -> [f64; 5] {
        let (a, b) = self.dz_columns(w, d_r, d_l);
        if self.gravity {
            [a, b, -w.cos, -w.sgn, w.visc]
        } else {
            [a, b, -w.sgn, w.visc, 0.0]
        }
    }

    /// The linear parameters solved for fixed breakpoints, and the residual
    /// sum of squares; `None` when the normal equations are singular.
    pub(super) fn solve_linear(&self, d_r: f64, d_l: f64) -> Option<([f64; 5], f64)> {
        let k = self.n_linear();
        let n = self.windows.len();
        let mut a = DMatrix::<f64>::zeros(n, k);
        let mut b = DVector::<f64>::zeros(n);
        for (i, w) in self.windows.iter().enumerate() {
            let r = self.row(w, d_r, d_l);
            for j in 0..k {
                a[(i, j)] = r[j];
            }
            b[i] = w.lhs;
        }
        let (theta, _) = lstsq(&a, &b)?;
        let mut out = [0.0; 5];
        for j in 0..k {
            out[j] = theta[j];
        }
        let res = &b - &a * &theta;
        Some((out, res.norm_squared()))
    }

    /// The full parameter vector from linear parameters and breakpoints.
    pub(super) fn params(&self, lin: &[f64; 5], d_r: f64, d_l: f64) -> [f64; N_PARAMS] {
        if self.gravity {
            [lin[0], lin[1], lin[2], lin[3], lin[4], d_r, d_l]
        } else {
            [lin[0], lin[1], 0.0, lin[2], lin[3], d_r, d_l]
        }
    }

    /// Residuals `lhs - model` of every window at `p`.
    pub(super) fn residuals(&self, p: &[f64; N_PARAMS]) -> DVector<f64> {
        DVector::from_iterator(
            self.windows.len(),
            self.windows.iter().map(|w| w.lhs - self.predict(w, p)),
        )
    }

    pub(super) fn predict(&self, w: &Window, p: &[f64; N_PARAMS]) -> f64 {
        let (a, b) = self.dz_columns(w, p[5], p[6]);
        p[0] * a + p[1] * b - p[2] * w.cos - p[3] * w.sgn + p[4] * w.visc
    }

    /// The indices of the estimated parameters (without gravity, `a_g` is fixed).
    pub(super) fn free(&self) -> Vec<usize> {
        if self.gravity {
            (0..N_PARAMS).collect()
        } else {
            vec![0, 1, 3, 4, 5, 6]
        }
    }

    /// Jacobian of the residuals at `p`, the free parameters' columns.
    pub(super) fn jacobian(&self, p: &[f64; N_PARAMS]) -> DMatrix<f64> {
        let free = self.free();
        let mut jm = DMatrix::<f64>::zeros(self.windows.len(), free.len());
        for (i, w) in self.windows.iter().enumerate() {
            let (a, b) = self.dz_columns(w, p[5], p[6]);
            let (sa, sb) = self.dz_slopes(w, p[5], p[6]);
            let full = [-a, -b, w.cos, w.sgn, -w.visc, -p[0] * sa, -p[1] * sb];
            for (c, &j) in free.iter().enumerate() {
                jm[(i, c)] = full[j];
            }
        }
        jm
    }
}

/// The SVD of `m`, `None` if it does not converge (non-finite entries)
/// within a bounded number of iterations.
pub(super) fn svd_of(
    m: DMatrix<f64>,
    u: bool,
    v: bool,
) -> Option<nalgebra::linalg::SVD<f64, nalgebra::Dyn, nalgebra::Dyn>> {
    if m.iter().any(|x| !x.is_finite()) {
        return None;
    }
    m.try_svd(u, v, 5.0 * f64::EPSILON, 10_000)
}

/// Least squares by SVD with column scaling: the solution and the
/// condition number of the scaled matrix; `None` if rank-deficient.
pub(super) fn lstsq(a: &DMatrix<f64>, b: &DVector<f64>) -> Option<(DVector<f64>, f64)> {
    let k = a.ncols();
    let scale: Vec<f64> = (0..k)
        .map(|j| {
            let n = a.column(j).norm();
            if n > 0.0 {
                n
            } else {
                1.0
            }
        })
        .collect();
    let mut s = a.clone();
    for (j, sc) in scale.iter().enumerate() {
        s.column_mut(j).unscale_mut(*sc);
    }
    let svd = svd_of(s, true, true)?;
    let smax = svd.singular_values.max();
    let smin = svd.singular_values.min();
    if smax.is_nan() || smax <= 0.0 || smin <= smax * 1e-10 {
        return None;
    }
    let x = svd.solve(b, 0.0).ok()?;
    let x = DVector::from_iterator(k, (0..k).map(|j| x[j] / scale[j]));
    Some((x, smax / smin))
}
