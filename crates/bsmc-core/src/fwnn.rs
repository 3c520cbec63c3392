//! Fuzzy wavelet neural network (MODEL.md section 3, paper eqs. (12)-(16)).
//!
//! `P` is the number of inputs, `M` the number of fuzzy rules. Rule `l` fires
//! `psi_l(x) = prod_i mu_il(x_i)`; the output is
//! `O(x) = phi^T psi(x) + w_f^T varphi(x) = theta^T xi(x)` with the sigmoid
//! feed-forward `varphi_i(x_i) = 1 / (1 + exp(-x_i))`, so the weight vector is
//! `theta = [phi; w_f]` of length `M + P`. Because stable Rust cannot write
//! `M + P` as a const generic, the two blocks are kept as separate vectors in
//! [`FwnnWeights`] and [`Regressor`]; every operation treats them as one vector.

use nalgebra::{SMatrix, SVector};

use crate::error::{check, ConfigError};
use crate::scalar::{c, sin_cos, Real};

/// The shape of one membership function.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum MembershipShape {
    /// Mexican-hat-like wavelet `cos(omega z) exp(-z^2)`.
    Wavelet,
    /// The bell `1 / (1 + exp(z^2))` the paper uses for the outermost rules.
    Bell,
}

/// One membership function `mu(x)` with `z = (x - centre) / dilation`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct Membership<T> {
    /// Translation `b` (same unit as the input).
    pub centre: T,
    /// Dilation `a` (same unit as the input, non-zero).
    pub dilation: T,
    /// Wavelet frequency `omega` (dimensionless; unused by [`MembershipShape::Bell`]).
    pub frequency: T,
    /// Wavelet or bell.
    pub shape: MembershipShape,
}

impl<T: Real> Membership<T> {
    /// `mu(x)` alone: the same operations as [`Self::eval`]'s first
    /// component (bit for bit), without the derivative.
    #[inline]
    pub(crate) fn value(&self, x: T) -> T {
        let z = (x - self.centre) / self.dilation;
        match self.shape {
            MembershipShape::Wavelet => {
                let e = (-z * z).exp();
                sin_cos(self.frequency * z).1 * e
            }
            MembershipShape::Bell => T::one() / (T::one() + (z * z).exp()),
        }
    }

    /// `(mu(x), dmu/dx)`.
    ///
    /// Wavelet: `mu = cos(w z) e^{-z^2}`, `dmu/dz = -(w sin(w z) + 2 z cos(w z)) e^{-z^2}`.
    /// Bell: `mu = 1/(1 + e^{z^2})`, `dmu/dz = -2 z mu (1 - mu)` (written this
    /// way it stays finite when `e^{z^2}` overflows). `dmu/dx = dmu/dz / a`.
    #[inline]
    pub fn eval(&self, x: T) -> (T, T) {
        let z = (x - self.centre) / self.dilation;
        match self.shape {
            MembershipShape::Wavelet => {
                let e = (-z * z).exp();
                let (s, co) = sin_cos(self.frequency * z);
                let mu = co * e;
                let dmu_dz = -(self.frequency * s + c::<T>(2.0) * z * co) * e;
                (mu, dmu_dz / self.dilation)
            }
            MembershipShape::Bell => {
                let mu = T::one() / (T::one() + (z * z).exp());
                let dmu_dz = -c::<T>(2.0) * z * mu * (T::one() - mu);
                (mu, dmu_dz / self.dilation)
            }
        }
    }
}

/// The regressor `xi(x) = [psi(x); varphi(x)]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Regressor<T: Real, const P: usize, const M: usize> {
    /// Rule firing strengths `psi_l(x)`.
    pub psi: SVector<T, M>,
    /// Sigmoid feed-forward `varphi_i(x_i)`.
    pub varphi: SVector<T, P>,
}

impl<T: Real, const P: usize, const M: usize> Regressor<T, P, M> {
    /// `||xi||^2`.
    pub fn norm_squared(&self) -> T {
        self.psi.norm_squared() + self.varphi.norm_squared()
    }
}

/// The Jacobian of the regressor with respect to the input.
///
/// `dpsi[(l, i)] = d psi_l / d x_i`; the feed-forward block is diagonal
/// (`varphi_i` depends on `x_i` only), stored as its diagonal `dvarphi`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RegressorGradient<T: Real, const P: usize, const M: usize> {
    /// `d psi_l / d x_i`, an `M x P` matrix.
    pub dpsi: SMatrix<T, M, P>,
    /// `d varphi_i / d x_i`.
    pub dvarphi: SVector<T, P>,
}

/// The weights `theta = [phi; w_f]`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct FwnnWeights<T: Real, const P: usize, const M: usize> {
    /// Rule weights `phi`.
    pub phi: SVector<T, M>,
    /// Feed-forward weights `w_f`.
    pub wf: SVector<T, P>,
}

impl<T: Real, const P: usize, const M: usize> Default for FwnnWeights<T, P, M> {
    fn default() -> Self {
        Self::zeros()
    }
}

impl<T: Real, const P: usize, const M: usize> FwnnWeights<T, P, M> {
    /// All weights zero (the default initial estimate).
    pub fn zeros() -> Self {
        Self {
            phi: SVector::zeros(),
            wf: SVector::zeros(),
        }
    }

    /// `theta^T xi`.
    #[inline]
    pub fn output(&self, xi: &Regressor<T, P, M>) -> T {
        self.phi.dot(&xi.psi) + self.wf.dot(&xi.varphi)
    }

    /// `d(theta^T xi)/dx = theta^T dxi/dx`, a vector of length `P`.
    #[inline]
    pub fn output_gradient(&self, g: &RegressorGradient<T, P, M>) -> SVector<T, P> {
        g.dpsi.tr_mul(&self.phi) + self.wf.component_mul(&g.dvarphi)
    }

    /// `true` if `||theta|| <= radius` up to the rounding of a
    /// [`FwnnWeights::project`]ion (8 ulp): weights the law projected onto
    /// the ball's surface may lie a few ulp outside it, and projecting them
    /// again would change their last bits.
    pub fn within(&self, radius: T) -> bool {
        self.norm() <= radius * (T::one() + crate::scalar::c::<T>(8.0) * T::default_epsilon())
    }

    /// `||theta||`.
    pub fn norm(&self) -> T {
        (self.phi.norm_squared() + self.wf.norm_squared()).sqrt()
    }

    /// `theta <- theta + gain * xi`.
    #[inline]
    pub fn add_scaled(&mut self, xi: &Regressor<T, P, M>, gain: T) {
        self.phi.axpy(gain, &xi.psi, T::one());
        self.wf.axpy(gain, &xi.varphi, T::one());
    }

    /// Projection onto the ball `||theta|| <= radius` (paper (71)-(72)): a
    /// vector outside the ball is scaled back onto its surface, which removes
    /// exactly the outward component of the update that left it. Returns
    /// `true` if the vector was outside and has been scaled.
    #[inline]
    pub fn project(&mut self, radius: T) -> bool {
        let n = self.norm();
        if n > radius && n > T::zero() {
            let k = radius / n;
            self.phi *= k;
            self.wf *= k;
            true
        } else {
            false
        }
    }

    /// `true` if every weight is finite.
    #[inline]
    pub fn is_finite(&self) -> bool {
        // Two plain loops: a `Chain` of the two iterators is not inlined and
        // cost about 300 instructions per controller step (callgrind).
        self.phi.iter().all(|x| x.is_finite()) && self.wf.iter().all(|x| x.is_finite())
    }
}

/// The feed-forward sigmoid `varphi(x) = 1 / (1 + e^{-x})`.
#[inline]
pub(crate) fn sigmoid<T: Real>(x: T) -> T {
    T::one() / (T::one() + (-x).exp())
}

/// A fuzzy wavelet neural network with `P` inputs and `M` rules.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct FuzzyWaveletNetwork<T, const P: usize, const M: usize> {
    /// `rules[l][i]` is the membership of input `i` in rule `l`.
    #[cfg_attr(feature = "serde", serde(with = "crate::serde_arrays::nested"))]
    pub rules: [[Membership<T>; P]; M],
}

/// Centres of the paper's 7-rule set (section 4.1), per input.
pub const PAPER_CENTRES: [f64; 7] = [5e-3, 1e-3, 5e-4, 0.0, -5e-4, -1e-3, -5e-3];

fn paper_shape(l: usize) -> MembershipShape {
    if l == 0 || l == 6 {
        MembershipShape::Bell
    } else {
        MembershipShape::Wavelet
    }
}

impl<T: Real, const P: usize> FuzzyWaveletNetwork<T, P, 7> {
    /// The paper's 7-rule set for every input: centres
    /// `+-5e-3, +-1e-3, +-5e-4, 0`, `a = 1`, `omega = 0.1`, bells for the
    /// outermost rules.
    ///
    /// With `a = 1` every membership is ~1 over the +-5 mrad working range:
    /// the network acts as an adaptive bias plus a nearly constant
    /// feed-forward (kept as printed; see [`Self::matched`]).
    pub fn paper() -> Self {
        Self::from_pattern(|_| T::one())
    }

    /// The paper's centre pattern with dilations matched to the working range:
    /// for input `i`, centres `PAPER_CENTRES * range[i] / 5e-3` and dilation
    /// `a = 0.4 range[i]` (of the order of the centre spacing), so rules
    /// actually differ over the range and the network can shape a function.
    pub fn matched(range: [T; P]) -> Self {
        let mut net = Self::paper();
        for (l, rule) in net.rules.iter_mut().enumerate() {
            for (m, r) in rule.iter_mut().zip(range.iter()) {
                let b = PAPER_CENTRES.get(l).copied().unwrap_or(0.0);
                m.centre = c::<T>(b / 5e-3) * *r;
                m.dilation = c::<T>(0.4) * *r;
                m.frequency = c(0.1);
            }
        }
        net
    }

    fn from_pattern(dilation: impl Fn(usize) -> T) -> Self {
        let mut rules = [[Membership {
            centre: T::zero(),
            dilation: T::one(),
            frequency: c(0.1),
            shape: MembershipShape::Wavelet,
        }; P]; 7];
        for (l, (rule, b)) in rules.iter_mut().zip(PAPER_CENTRES.iter()).enumerate() {
            for (i, m) in rule.iter_mut().enumerate() {
                m.centre = c(*b);
                m.dilation = dilation(i);
                m.shape = paper_shape(l);
            }
        }
        Self { rules }
    }
}

impl<T: Real, const P: usize, const M: usize> FuzzyWaveletNetwork<T, P, M> {
    /// Checks that every centre, dilation and frequency is finite and every
    /// dilation positive. `field` names the network in errors.
    pub fn validate(&self, field: &'static str) -> Result<(), ConfigError> {
        for m in self.rules.iter().flat_map(|r| r.iter()) {
            check::finite(m.centre, field)?;
            check::finite(m.frequency, field)?;
            check::finite(m.dilation, field)?;
            if m.dilation <= T::zero() {
                return Err(ConfigError::NotPositive { field });
            }
        }
        Ok(())
    }

    /// The regressor `xi(x)`: the same values as the first component of
    /// [`Self::regressor_with_gradient`], bit for bit, without the work of the
    /// Jacobian (the controller needs the Jacobian only for channel 1).
    #[inline]
    pub fn regressor(&self, x: &SVector<T, P>) -> Regressor<T, P, M> {
        let mut psi = SVector::<T, M>::zeros();
        // Plain slices: nalgebra's strided matrix iterators do not fold away
        // completely in this loop nest (about 80 instructions per step on a
        // Cortex-M4F).
        for (p, rule) in psi.as_mut_slice().iter_mut().zip(self.rules.iter()) {
            *p = rule
                .iter()
                .zip(x.as_slice().iter())
                .fold(T::one(), |acc, (m, xi)| acc * m.value(*xi));
        }
        Regressor {
            psi,
            varphi: x.map(sigmoid),
        }
    }

    /// The regressor `xi(x)` and its Jacobian `dxi/dx`.
    ///
    /// `dpsi_l/dx_i = mu_il'(x_i) prod_{j != i} mu_jl(x_j)` (no division, so
    /// a zero membership is harmless); `varphi_i' = varphi_i (1 - varphi_i)`.
    pub fn regressor_with_gradient(
        &self,
        x: &SVector<T, P>,
    ) -> (Regressor<T, P, M>, RegressorGradient<T, P, M>) {
        let mut psi = SVector::<T, M>::zeros();
        let mut dpsi = SMatrix::<T, M, P>::zeros();
        for (l, rule) in self.rules.iter().enumerate() {
            let mut mu = [T::zero(); P];
            let mut dmu = [T::zero(); P];
            for ((m, (mu_i, dmu_i)), xi) in rule
                .iter()
                .zip(mu.iter_mut().zip(dmu.iter_mut()))
                .zip(x.iter())
            {
                let (a, b) = m.eval(*xi);
                *mu_i = a;
                *dmu_i = b;
            }
            if let Some(p) = psi.get_mut(l) {
                *p = mu.iter().fold(T::one(), |acc, v| acc * *v);
            }
            for (i, d) in dmu.iter().enumerate() {
                let others = mu
                    .iter()
                    .enumerate()
                    .filter(|(j, _)| *j != i)
                    .fold(T::one(), |acc, (_, v)| acc * *v);
                if let Some(e) = dpsi.get_mut((l, i)) {
                    *e = *d * others;
                }
            }
        }
        let varphi = x.map(sigmoid);
        let dvarphi = varphi.map(|s| s * (T::one() - s));
        (
            Regressor { psi, varphi },
            RegressorGradient { dpsi, dvarphi },
        )
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::indexing_slicing)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    fn networks() -> [FuzzyWaveletNetwork<f64, 2, 7>; 2] {
        [
            FuzzyWaveletNetwork::paper(),
            FuzzyWaveletNetwork::matched([5e-3, 6.3e-3]),
        ]
    }

    #[test]
    fn paper_regressor_norm_at_operating_point() {
        // MODEL.md section 3: ||xi2||^2 ~ 5.6 at the operating point.
        let net = FuzzyWaveletNetwork::<f64, 2, 7>::paper();
        let xi = net.regressor(&Vector2::zeros());
        assert!(
            (xi.norm_squared() - 5.625).abs() < 1e-3,
            "{}",
            xi.norm_squared()
        );
    }

    #[test]
    fn gradient_matches_central_differences() {
        let mut worst: f64 = 0.0;
        for net in networks() {
            for k in 0..200 {
                let t = k as f64 * 0.37;
                let x = Vector2::new(8e-3 * t.sin(), 9e-3 * (1.7 * t).cos());
                let (_, g) = net.regressor_with_gradient(&x);
                for i in 0..2 {
                    let scale = if net.rules[0][i].dilation == 1.0 {
                        1e-3
                    } else {
                        1e-7
                    };
                    let mut xp = x;
                    let mut xm = x;
                    xp[i] += scale;
                    xm[i] -= scale;
                    let (rp, rm) = (net.regressor(&xp), net.regressor(&xm));
                    for l in 0..7 {
                        let fd = (rp.psi[l] - rm.psi[l]) / (2.0 * scale);
                        let err = (fd - g.dpsi[(l, i)]).abs() / (1.0 + g.dpsi[(l, i)].abs());
                        worst = worst.max(err);
                    }
                    let fd = (rp.varphi[i] - rm.varphi[i]) / (2.0 * scale);
                    worst = worst.max((fd - g.dvarphi[i]).abs() / (1.0 + g.dvarphi[i].abs()));
                }
            }
        }
        assert!(worst < 1e-6, "worst relative error {worst}");
    }

    #[test]
    fn output_gradient_matches_central_differences() {
        let net = FuzzyWaveletNetwork::<f64, 2, 7>::matched([5e-3, 6.3e-3]);
        let mut w = FwnnWeights::<f64, 2, 7>::zeros();
        for (k, p) in w.phi.iter_mut().enumerate() {
            *p = (k as f64 - 3.0) * 1.3;
        }
        w.wf = Vector2::new(-2.0, 0.7);
        for k in 0..100 {
            let x = Vector2::new(
                4e-3 * (k as f64 * 0.11).sin(),
                5e-3 * (k as f64 * 0.07).cos(),
            );
            let (_, g) = net.regressor_with_gradient(&x);
            let grad = w.output_gradient(&g);
            for i in 0..2 {
                let h = 1e-8;
                let mut xp = x;
                let mut xm = x;
                xp[i] += h;
                xm[i] -= h;
                let fd =
                    (w.output(&net.regressor(&xp)) - w.output(&net.regressor(&xm))) / (2.0 * h);
                assert!(
                    (fd - grad[i]).abs() <= 1e-5 * (1.0 + grad[i].abs()),
                    "{fd} vs {}",
                    grad[i]
                );
            }
        }
    }

    #[test]
    fn regressor_is_the_first_half_of_regressor_with_gradient_bit_for_bit() {
        for net in networks() {
            for k in 0..500 {
                let t = k as f64 * 0.173;
                let x = Vector2::new(1e-2 * t.sin(), 2e-2 * (0.9 * t).cos());
                assert_eq!(net.regressor(&x), net.regressor_with_gradient(&x).0);
            }
        }
        let net32 = FuzzyWaveletNetwork::<f32, 2, 7>::matched([5e-3, 6.3e-3]);
        for k in 0..500 {
            let t = k as f32 * 0.173;
            let x = Vector2::new(1e-2 * t.sin(), 2e-2 * (0.9 * t).cos());
            assert_eq!(net32.regressor(&x), net32.regressor_with_gradient(&x).0);
        }
    }

    #[test]
    fn bell_is_finite_far_away() {
        let m = Membership {
            centre: 0.0f32,
            dilation: 1.0,
            frequency: 0.1,
            shape: MembershipShape::Bell,
        };
        let (mu, d) = m.eval(1e6);
        assert_eq!(mu, 0.0);
        assert!(d.is_finite());
    }

    #[test]
    fn projection_keeps_weights_in_ball() {
        let net = FuzzyWaveletNetwork::<f64, 2, 7>::paper();
        let xi = net.regressor(&Vector2::zeros());
        let mut w = FwnnWeights::<f64, 2, 7>::zeros();
        for _ in 0..1000 {
            w.add_scaled(&xi, 3.0);
            w.project(100.0);
            assert!(w.norm() <= 100.0 + 1e-9);
        }
        assert!((w.norm() - 100.0).abs() < 1e-9);
    }
}
