//! Does the model fit? (issue 33: standard errors 18-93x smaller than the
//! actual errors on a plant that is not exactly bsmc's model.)
//!
//! The Gauss-Newton standard errors hold when the model's structure is right
//! and the residuals are the angle's white noise. Model error (a friction
//! law the model lacks, unmodelled dynamics) is neither: its residuals are
//! systematic and depend on where the data were taken. So the fit is
//! repeated with one of [`FOLDS`] groups of windows left out, in two
//! schemes (a delete-a-group jackknife): contiguous stretches of every run
//! (each a different part of the excitation: steps, slow and fast ramps,
//! chirp), and strata of the windows' speed (a friction law the model lacks
//! shows most between slow and fast motion). Then
//! 1. each left-out stretch is predicted by the fit of the others: the
//!    prediction's residual RMS over the fit's own (`prediction_ratio`, ~1
//!    when the model fits, the noise being the same in and out);
//! 2. the spread of the refits gives each parameter's jackknife standard
//!    error, `sqrt((K-1)/K sum (p_k - p_mean)^2)`, the larger of the two
//!    schemes'; its largest ratio to the white-noise one is `dispersion`
//!    (~1 when the model fits), its largest size relative to the estimate
//!    `spread`.
//!
//! The model does not fit when the prediction ratio is above its limit, or
//! the dispersion and the spread both are (a dispersion far above 1 with a
//! negligible spread is the integration's own error on noise-free data).
//! Then the report says so and each standard error is widened to the
//! jackknife's (the covariance scaled to match, its correlations kept).

use super::design::{lstsq, Design};
use super::N_PARAMS;
use nalgebra::{DMatrix, DVector};
use serde::Serialize;

/// Asked between the fit's steps: `true` stops it ([`identify_with_stop`](super::identify_with_stop)).
pub(super) type Stop<'a> = dyn Fn() -> bool + Sync + 'a;

/// Contiguous stretches of every run left out in turn.
pub const FOLDS: usize = 5;
/// Above this `prediction_ratio` the model does not fit.
pub const MAX_PREDICTION_RATIO: f64 = 1.5;
/// Above this `dispersion` the model does not fit, when the spread is
/// also above [`MAX_SPREAD`].
pub const MAX_DISPERSION: f64 = 3.0;
/// The largest spread of the refits that is not a misfit whatever the
/// dispersion: 1 % of a gain, friction or gravity estimate, 10 mV of a
/// breakpoint.
pub const MAX_SPREAD: f64 = 0.01;

/// The model-fit check of a [`Fit`](super::Fit).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ModelCheck {
    /// Both statistics within their limits: the white-noise standard errors
    /// stand. `false`: the model does not fit the data (the standard errors
    /// are widened, see [`ModelCheck::widened_by`]).
    pub fits: bool,
    /// RMS residual of each left-out stretch predicted by the fit of the
    /// rest, over the fit's own RMS residual (limit
    /// [`MAX_PREDICTION_RATIO`]).
    pub prediction_ratio: f64,
    /// The largest ratio of a parameter's jackknife standard error to its
    /// white-noise one (limit [`MAX_DISPERSION`]).
    pub dispersion: f64,
    /// The largest jackknife standard error relative to its estimate (the
    /// breakpoints' in volts), limit [`MAX_SPREAD`].
    pub spread: f64,
    /// The stretches (folds) left out in turn, in each of the two schemes.
    pub folds: usize,
    /// Jackknife standard errors in [`PARAM_NAMES`](super::PARAM_NAMES)
    /// order (0 for a parameter the data leave fixed).
    pub jackknife_std_errors: [f64; N_PARAMS],
    /// The factor each standard error was widened by (1 when the model fits).
    pub widened_by: [f64; N_PARAMS],
}

/// Gauss-Newton from `p0` (step halving on an increase; at most
/// `iterations`), on all windows or on `rows` only: the fit's refinement
/// ([`identify`](super::identify)) and the refits of the check.
pub(super) fn gauss_newton(
    design: &Design,
    p0: &[f64; N_PARAMS],
    rows: Option<&[usize]>,
    iterations: usize,
    stop: &Stop<'_>,
) -> Option<[f64; N_PARAMS]> {
    let free = design.free();
    let sub = |r: DVector<f64>| match rows {
        Some(rows) => DVector::from_iterator(rows.len(), rows.iter().map(|&i| r[i])),
        None => r,
    };
    let rss_of = |p: &[f64; N_PARAMS]| sub(design.residuals(p)).norm_squared();
    let mut p = *p0;
    let mut rss = rss_of(&p);
    for _ in 0..iterations {
        if stop() {
            return None;
        }
        let r = sub(design.residuals(&p));
        let jm = design.jacobian(&p);
        let js = match rows {
            Some(rows) => DMatrix::from_fn(rows.len(), jm.ncols(), |i, j| jm[(rows[i], j)]),
            None => jm,
        };
        let Some((delta, _)) = lstsq(&js, &(-&r)) else {
            // a refit that cannot move would count as no spread at all
            if rows.is_some() && p == *p0 {
                return None;
            }
            break;
        };
        let mut step = 1.0;
        let mut improved = false;
        for _ in 0..12 {
            let mut trial = p;
            for (c, &j) in free.iter().enumerate() {
                trial[j] += step * delta[c];
            }
            let t_rss = rss_of(&trial);
            if t_rss < rss {
                let gain = rss - t_rss;
                p = trial;
                rss = t_rss;
                improved = gain > 1e-12 * rss.max(f64::MIN_POSITIVE);
                break;
            }
            step *= 0.5;
        }
        if !improved {
            break;
        }
    }
    p.iter().all(|x| x.is_finite()).then_some(p)
}

/// The check of the fit `p` (white-noise standard errors `std_errors`) on
/// `design`; `None` when a refit fails (too few windows in a stretch).
pub(super) fn check(
    design: &Design,
    p: &[f64; N_PARAMS],
    std_errors: &[f64; N_PARAMS],
    stop: &Stop<'_>,
) -> Option<ModelCheck> {
    let n = design.windows.len();
    let runs = design.windows.iter().map(|w| w.run).max()? + 1;
    // 1. the used windows of each run in time order, cut into FOLDS stretches
    let mut by_time = vec![0usize; n];
    for run in 0..runs {
        let idx: Vec<usize> = (0..n).filter(|&i| design.windows[i].run == run).collect();
        for (k, &i) in idx.iter().enumerate() {
            by_time[i] = k * FOLDS / idx.len().max(1);
        }
    }
    // 2. all windows by their speed (`|int w' q dt| = |int w q' dt|`), cut
    // into FOLDS strata: a friction law the model lacks shows most between
    // slow and fast motion
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| {
        design.windows[a]
            .visc
            .abs()
            .total_cmp(&design.windows[b].visc.abs())
    });
    let mut by_speed = vec![0usize; n];
    for (k, &i) in order.iter().enumerate() {
        by_speed[i] = k * FOLDS / n.max(1);
    }
    let in_rss = design.residuals(p).norm_squared();
    let mut out_rss = 0.0;
    let mut jk = [0.0f64; N_PARAMS];
    for (scheme, fold_of) in [by_time, by_speed].iter().enumerate() {
        let mut refits = Vec::with_capacity(FOLDS);
        for f in 0..FOLDS {
            let keep: Vec<usize> = (0..n).filter(|&i| fold_of[i] != f).collect();
            let left: Vec<usize> = (0..n).filter(|&i| fold_of[i] == f).collect();
            if left.is_empty() || keep.len() < 3 * N_PARAMS {
                return None;
            }
            let pf = gauss_newton(design, p, Some(&keep), 20, stop)?;
            if scheme == 0 {
                let r = design.residuals(&pf);
                out_rss += left.iter().map(|&i| r[i] * r[i]).sum::<f64>();
            }
            refits.push(pf);
        }
        let k = refits.len() as f64;
        for (i, s) in jk.iter_mut().enumerate() {
            let mean = refits.iter().map(|r| r[i]).sum::<f64>() / k;
            let ss: f64 = refits.iter().map(|r| (r[i] - mean).powi(2)).sum();
            *s = s.max(((k - 1.0) / k * ss).sqrt());
        }
    }
    let prediction_ratio = if in_rss > 0.0 {
        (out_rss / in_rss).sqrt()
    } else {
        1.0
    };
    let dispersion = design
        .free()
        .iter()
        .map(|&i| {
            if std_errors[i] > 0.0 {
                jk[i] / std_errors[i]
            } else {
                1.0
            }
        })
        .fold(0.0, f64::max);
    // how far the refits spread, relative to the estimates (the
    // breakpoints in volts): a spread far above the white-noise errors but
    // negligible in itself is the integration's own error on noise-free
    // data, not a model that does not fit
    let spread = design
        .free()
        .iter()
        .map(|&i| {
            if i >= 5 {
                jk[i]
            } else if p[i] != 0.0 {
                jk[i] / p[i].abs()
            } else {
                0.0
            }
        })
        .fold(0.0, f64::max);
    let fits = prediction_ratio <= MAX_PREDICTION_RATIO
        && (dispersion <= MAX_DISPERSION || spread <= MAX_SPREAD);
    let widened_by = std::array::from_fn(|i| {
        if fits || std_errors[i] <= 0.0 {
            1.0
        } else {
            (jk[i] / std_errors[i]).max(1.0)
        }
    });
    Some(ModelCheck {
        fits,
        prediction_ratio,
        dispersion,
        spread,
        folds: FOLDS,
        jackknife_std_errors: jk,
        widened_by,
    })
}
