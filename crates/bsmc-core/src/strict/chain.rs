//! The recursion of virtual controls `lam_1 .. lam_(n-1)` on any [`Ad`]
//! number, and the type-level recursion that nests the dual numbers.
//!
//! Step `j` (0-based, `lam[j]` is the paper's `lam_(j+1)`) on a number type
//! `S` evaluates step `j - 1` on `Dual2<S>` at the lifted state
//! `X + eps_F F(X) + eps_y e_y`, where `F` is the estimated dynamics of the
//! extended state `X = (y, x_hat, y_d, y_d', .., theta, friction estimates)`:
//!
//! - `y' = x2_hat + F_1 + theta1^T xi1 - b_1 F_f,1_hat` (the estimated output rate),
//! - `xk_hat' = x(k+1)_hat + k_k (y - x1_hat) + F_k + thetak^T xik - b_k F_f,k_hat` (the observer (21);
//!   the robust form of MODEL.md section 10 leaves out `k_k (y - x1_hat)`),
//! - `y_d^(k)' = y_d^(k+1)`,
//! - `theta', sigma_hat'` = the updates applied in the previous sample,
//! - `z_hat' = v - alpha sigma0 h(v) z_hat + l (y - x1_hat)` (the robust
//!   form without `l (y - x1_hat)`).
//!
//! The `eps_F` part of `lam[j - 1]` is `lam_j'` along `F` (its every partial
//! times the matching rate), the `eps_y` part is `dlam_j/dy`.
#![allow(clippy::indexing_slicing)]

use core::marker::PhantomData;

use crate::config::FwnnChannel;
use crate::fwnn::{FuzzyWaveletNetwork, MembershipShape};
use crate::scalar::{c, Real};

use super::ad::{Ad, Dual2, Univariate};
use super::config::StrictConfig;

/// The part of the extended state whose rate depends on the state, on
/// number type `S`. The FWNN weights and the friction parameters move at
/// constant rates (the previous sample's updates) and are read from
/// [`Ctx`] and lifted where they are used ([`Ad::with_rate`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Ext<S, const N: usize> {
    pub y: S,
    pub xh: [S; N],
    /// `y_d`.
    pub yd: S,
    /// `y_d^(k+1)` at `[k]`.
    pub ydd: [S; N],
    /// `z_hat` per channel.
    pub z: [S; N],
}

/// The rates of the adaptive estimates (the previous sample's updates), the
/// damping scales and the configuration: what the recursion reads.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Ctx<'a, T: Real, const N: usize, const M: usize> {
    pub cfg: &'a StrictConfig<T, N, M>,
    /// `d_i` per step (`[0]` unused).
    pub damping: [T; N],
    /// FWNN weights per channel at this sample.
    pub theta: &'a [crate::fwnn::FwnnWeights<T, 2, M>; N],
    /// `theta'` per channel.
    pub theta_rate: &'a [crate::fwnn::FwnnWeights<T, 2, M>; N],
    /// Friction estimates per channel at this sample (`z` is in [`Ext`]).
    pub friction: &'a [crate::friction::FrictionEstimate<T>; N],
    /// `(sigma0', sigma3', sigma4', alpha')` per channel (`z` unused).
    pub friction_rate: &'a [crate::friction::FrictionEstimate<T>; N],
    /// Friction compensation on.
    pub friction_on: bool,
    /// The output innovation `y - x1_hat` enters the derivatives
    /// ([`StrictConfig::innovation_in_derivatives`]).
    pub innovation: bool,
    /// Channel `i` has known terms (`F_i`, an FWNN or friction): when not,
    /// its terms are 0 and are not evaluated.
    pub active: [bool; N],
}

/// The parts of one channel's known terms: `F_i(x)`, `theta_i^T xi_i`,
/// `b_i F_f,i_hat`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ChannelTerms<S> {
    pub nominal: S,
    pub fwnn: S,
    pub friction: S,
}

impl<S: Copy + core::ops::Add<Output = S> + core::ops::Sub<Output = S>> ChannelTerms<S> {
    /// `F_i + theta_i^T xi_i - b_i F_f,i_hat`.
    #[inline(always)]
    pub fn total(&self) -> S {
        self.nominal + self.fwnn - self.friction
    }
}

/// `mu(x)` on `S`, as [`crate::Membership::value`].
#[inline(always)]
fn membership<T: Real, S: Ad<T>>(m: &crate::fwnn::Membership<T>, x: S) -> S {
    let z = (x - S::cst(m.centre)) / S::cst(m.dilation);
    match m.shape {
        MembershipShape::Wavelet => {
            let e = (-(z * z)).exp();
            z.scale(m.frequency).sin_cos().1 * e
        }
        MembershipShape::Bell => S::cst(T::one()) / (S::cst(T::one()) + (z * z).exp()),
    }
}

#[inline(always)]
fn sigmoid<T: Real, S: Ad<T>>(x: S) -> S {
    S::cst(T::one()) / (S::cst(T::one()) + (-x).exp())
}

/// `theta^T xi(x)` on `S`; channel 1 (`first_only`) on `x0` alone.
#[inline(always)]
fn fwnn_output<T: Real, S: Ad<T>, const M: usize>(
    net: &FuzzyWaveletNetwork<T, 2, M>,
    theta: &crate::fwnn::FwnnWeights<T, 2, M>,
    rate: &crate::fwnn::FwnnWeights<T, 2, M>,
    x0: S,
    x1: S,
    first_only: bool,
) -> S {
    let mut out = S::cst(T::zero());
    for ((rule, w), r) in net.rules.iter().zip(theta.phi.iter()).zip(rate.phi.iter()) {
        let mut psi = membership(&rule[0], x0);
        if !first_only {
            psi = psi * membership(&rule[1], x1);
        }
        out = out + S::with_rate(*w, *r) * psi;
    }
    out = out + S::with_rate(theta.wf[0], rate.wf[0]) * sigmoid(x0);
    if !first_only {
        out = out + S::with_rate(theta.wf[1], rate.wf[1]) * sigmoid(x1);
    }
    out
}

/// `F_f_hat = sigma0 z - alpha sigma3 h(v) z + sigma4 v` and `h(v) = |v| / g(v)`.
#[inline(always)]
fn friction_force<T: Real, S: Ad<T>>(
    st: &crate::friction::Stribeck<T>,
    e: &crate::friction::FrictionEstimate<T>,
    r: &crate::friction::FrictionEstimate<T>,
    z: S,
    v: S,
) -> S {
    let h = h_of(st, v);
    let (s0, s3, s4, al) = (
        S::with_rate(e.sigma0, r.sigma0),
        S::with_rate(e.sigma3, r.sigma3),
        S::with_rate(e.sigma4, r.sigma4),
        S::with_rate(e.alpha, r.alpha),
    );
    s0 * z - al * s3 * h * z + s4 * v
}

#[inline(always)]
fn h_of<T: Real, S: Ad<T>>(st: &crate::friction::Stribeck<T>, v: S) -> S {
    let r = v / S::cst(st.v_s);
    let g = S::cst(st.f_c) + (-(r * r)).exp().scale(st.f_s - st.f_c);
    v.abs() / g
}

/// The known terms of channels `0 .. upto` (the rest left zero).
#[inline(always)]
pub(crate) fn channel_terms<T: Real, S: Ad<T>, const N: usize, const M: usize>(
    ctx: &Ctx<'_, T, N, M>,
    x: &Ext<S, N>,
    upto: usize,
) -> [ChannelTerms<S>; N] {
    let cfg = ctx.cfg;
    let zero = S::cst(T::zero());
    let mut out = [ChannelTerms {
        nominal: zero,
        fwnn: zero,
        friction: zero,
    }; N];
    let x0 = x.xh[0];
    let x0_rel = x0 - S::cst(cfg.nominal.q0_rad);
    let x1 = x.xh.get(1).copied().unwrap_or(zero);
    let gravity = cfg
        .nominal
        .gravity
        .iter()
        .take(upto)
        .any(|g| *g != T::zero());
    let cos_x0 = if gravity { x0.sin_cos().1 } else { zero };
    for (i, ((o, fw), fr_cfg)) in out
        .iter_mut()
        .zip(cfg.fwnn.iter())
        .zip(cfg.friction.iter())
        .enumerate()
        .take(upto)
    {
        if !ctx.active[i] {
            continue;
        }
        o.nominal = nominal_term(cfg, &x.xh, i, cos_x0);
        if fwnn_on(fw) {
            let (th, rate) = (&ctx.theta[i], &ctx.theta_rate[i]);
            o.fwnn = fwnn_output(&fw.network, th, rate, x0_rel, x1, i == 0);
        }
        if let (true, Some(f)) = (ctx.friction_on, fr_cfg) {
            let v = x.xh[i].scale(f.velocity_scale);
            let (e, r) = (&ctx.friction[i], &ctx.friction_rate[i]);
            o.friction = friction_force(&f.observer.stribeck, e, r, x.z[i], v).scale(f.b_hat);
        }
    }
    out
}

/// `F_i(x) = sum_(j <= i) a_ij x_j + g_i cos(x_1)` on `S` (`cos_x1` given),
/// skipping the zero coefficients.
#[inline(always)]
pub(crate) fn nominal_term<T: Real, S: Ad<T>, const N: usize, const M: usize>(
    cfg: &StrictConfig<T, N, M>,
    xh: &[S; N],
    i: usize,
    cos_x1: S,
) -> S {
    let mut nominal = S::cst(T::zero());
    for (a, xj) in cfg.nominal.linear.row(i).iter().zip(xh.iter()).take(i + 1) {
        if *a != T::zero() {
            nominal = nominal + xj.scale(*a);
        }
    }
    let g = cfg.nominal.gravity[i];
    if g != T::zero() {
        nominal = nominal + cos_x1.scale(g);
    }
    nominal
}

#[inline(always)]
fn fwnn_on<T: Real, const M: usize>(f: &FwnnChannel<T, 2, M>) -> bool {
    f.enabled
}

/// `X + eps_F F(X) + eps_y e_y`, with `F` evaluated for what `lam[0 ..
/// upto - 1]` depends on (channels `0 .. upto`); the other rates are 0.
#[inline(always)]
fn lift<T: Real, S: Ad<T>, const N: usize, const M: usize>(
    ctx: &Ctx<'_, T, N, M>,
    x: &Ext<S, N>,
    terms: &[ChannelTerms<S>; N],
    upto: usize,
) -> Ext<Dual2<S>, N> {
    let cfg = ctx.cfg;
    let zero = S::cst(T::zero());
    // the output correction along the estimated dynamics: the literal form only
    let x1t = if ctx.innovation { x.y - x.xh[0] } else { zero };
    let pair = |v: S, a: S| Dual2::new(v, a, zero);
    let mut out = Ext {
        y: Dual2::new(
            x.y,
            x.xh.get(1).copied().unwrap_or(zero) + terms[0].total(),
            S::cst(T::one()),
        ),
        xh: x.xh.map(|v| pair(v, zero)),
        yd: pair(x.yd, x.ydd[0]),
        ydd: x.ydd.map(|v| pair(v, zero)),
        z: x.z.map(|v| pair(v, zero)),
    };
    for (k, (o, t)) in out.xh.iter_mut().zip(terms.iter()).enumerate().take(upto) {
        let next = x.xh.get(k + 1).copied().unwrap_or(zero);
        o.a = next + x1t.scale(cfg.observer_gains[k]) + t.total();
    }
    for k in 0..N - 1 {
        out.ydd[k].a = x.ydd[k + 1];
    }
    // z_hat of the channels 0 .. upto the lower levels read
    for k in 0..upto {
        if let (true, Some(f)) = (ctx.friction_on, &cfg.friction[k]) {
            let v = x.xh[k].scale(f.velocity_scale);
            let h = h_of(&f.observer.stribeck, v);
            let e = &ctx.friction[k];
            let r = &ctx.friction_rate[k];
            let (s0, al) = (
                S::with_rate(e.sigma0, r.sigma0),
                S::with_rate(e.alpha, r.alpha),
            );
            let mut zdot = v - al * s0 * h * x.z[k];
            if f.innovation_gain != T::zero() {
                zdot = zdot + x1t.scale(f.innovation_gain);
            }
            out.z[k].a = zdot;
        }
    }
    out
}

/// `lam[0 ..= J]` and `w[0 ..= J]` on `S`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Chain<S, T, const N: usize> {
    pub lam: [S; N],
    pub w: [S; N],
    /// `tanh(rho1 w1 / kappa1)` (real value).
    pub tanh1: T,
}

mod sealed {
    pub trait Sealed {}
    impl Sealed for super::Base {}
    impl<L: super::Level> Sealed for super::Up<L> {}
}

/// One level of the recursion: step `J` (sealed: [`Base`] and [`Up`] only).
pub trait Level: sealed::Sealed {
    /// The 0-based step this level computes.
    const J: usize;
    #[doc(hidden)]
    #[allow(private_interfaces)]
    fn eval<T: Real, S: Ad<T>, const N: usize, const M: usize>(
        ctx: &Ctx<'_, T, N, M>,
        x: &Ext<S, N>,
    ) -> Chain<S, T, N>;
}

/// Step 0: `lam_1 = -(c1 + 1/2) w1 - (F_1 + theta1^T xi1 - b_1 F_f,1) - rho1 tanh(rho1 w1/kappa1) + y_d'`.
#[derive(Debug)]
pub struct Base;

/// `u(w1) = -(c1 + 1/2) w1 - rho1 tanh(rho1 w1 / kappa1)`, the part of
/// `lam_1` in `w1`, with `u'(w1) = -(c1 + 1/2) - (rho1^2/kappa1) sech^2(rho1 w1/kappa1)`
/// (MODEL.md section 5's `dlam1/dy`, written in the same operations).
pub(crate) struct Step1<T> {
    /// `c1 + 1/2`.
    pub c: T,
    pub rho: T,
    pub kappa: T,
}

impl<T: Real> Univariate<T> for Step1<T> {
    #[inline(always)]
    fn value_and_derivative<S: Ad<T>>(&self, w1: S) -> (S, S, S) {
        let t = (w1.scale(self.rho) / S::cst(self.kappa)).tanh();
        (
            -w1.scale(self.c) - t.scale(self.rho),
            S::cst(-self.c) - (S::cst(T::one()) - t * t).scale(self.rho * self.rho / self.kappa),
            t,
        )
    }
}

/// Step `L::J + 1`, on top of `L`.
#[derive(Debug)]
pub struct Up<L>(PhantomData<L>);

impl Level for Base {
    const J: usize = 0;
    #[allow(private_interfaces)]
    #[inline(always)]
    fn eval<T: Real, S: Ad<T>, const N: usize, const M: usize>(
        ctx: &Ctx<'_, T, N, M>,
        x: &Ext<S, N>,
    ) -> Chain<S, T, N> {
        let g = &ctx.cfg.gains;
        let terms = channel_terms(ctx, x, 1);
        let zero = S::cst(T::zero());
        let w1 = x.y - x.yd;
        let u = Step1 {
            c: g.c[0] + c::<T>(0.5),
            rho: g.rho[0],
            kappa: g.kappa[0],
        };
        let (part, tanh1) = w1.apply(&u);
        let mut out = Chain {
            lam: [zero; N],
            w: [zero; N],
            tanh1,
        };
        out.lam[0] = part - terms[0].total() + x.ydd[0];
        out.w[0] = w1;
        out
    }
}

impl<L: Level> Level for Up<L> {
    const J: usize = L::J + 1;
    #[allow(private_interfaces)]
    #[inline(always)]
    fn eval<T: Real, S: Ad<T>, const N: usize, const M: usize>(
        ctx: &Ctx<'_, T, N, M>,
        x: &Ext<S, N>,
    ) -> Chain<S, T, N> {
        let j = Self::J;
        let terms = channel_terms(ctx, x, j + 1);
        let lifted = lift(ctx, x, &terms, j);
        let lower = L::eval(ctx, &lifted);
        let zero = S::cst(T::zero());
        let mut out = Chain {
            lam: [zero; N],
            w: [zero; N],
            tanh1: lower.tanh1,
        };
        for k in 0..j {
            out.lam[k] = lower.lam[k].v;
            out.w[k] = lower.w[k].v;
        }
        let prev = lower.lam[j - 1];
        let g = &ctx.cfg.gains;
        let w = x.xh[j] - prev.v;
        let mut omega = terms[j].total() - prev.a;
        if ctx.innovation {
            omega = omega + (x.y - x.xh[0]).scale(ctx.cfg.observer_gains[j]);
        }
        let damping = prev.b * prev.b * w;
        let t = (w.scale(g.rho[j]) / S::cst(g.kappa[j])).tanh();
        out.lam[j] = -w.scale(g.c[j])
            - out.w[j - 1]
            - omega
            - damping.scale(ctx.damping[j])
            - t.scale(g.rho[j]);
        out.w[j] = w;
        out
    }
}

/// What the top of the recursion gives the law at `T`: `lam[0 .. n-1]`,
/// `w[0 .. n]`, `dlam[k]/dy`, and `lam_(n-1)'` along the estimated
/// dynamics without its `y_d^(n)` term (`Omega_n = k_n x1t + F_n + ... -
/// lam_last_rate - y_d^(n)`, the `k_n x1t` term in the literal form only).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Top<T, const N: usize> {
    pub lam: [T; N],
    pub w: [T; N],
    pub dlam_dy: [T; N],
    /// `lam_(n-1)'` along `F`, less `y_d^(n)`.
    pub lam_last_rate: T,
    /// `tanh(rho1 w1 / kappa1)`.
    pub tanh1: T,
}

/// Evaluates `lam[0 ..= L::J]` on `Dual2<T>` (so `L::J = n - 2`), giving
/// each `lam`'s partial in `y` and the last one's rate along `F`.
#[inline(always)]
pub(crate) fn top<L: Level, T: Real, const N: usize, const M: usize>(
    ctx: &Ctx<'_, T, N, M>,
    x: &Ext<T, N>,
    terms: &[ChannelTerms<T>; N],
) -> Top<T, N> {
    let j = L::J + 1; // = n - 1: the channels lam[0 ..= n-2] depend on
    let mut lifted = lift(ctx, x, terms, j);
    // y_d^(n) enters lam_(n-1)' once, with coefficient 1 (as the rate of
    // y_d^(n-1)); it is left out here and subtracted by the caller, which
    // for n = 2 is the order of MODEL.md section 5's Omega2 to the bit.
    lifted.ydd[N - 2].a = T::zero();
    let chain = L::eval(ctx, &lifted);
    let mut out = Top {
        lam: [T::zero(); N],
        w: [T::zero(); N],
        dlam_dy: [T::zero(); N],
        lam_last_rate: chain.lam[L::J].a,
        tanh1: chain.tanh1,
    };
    for k in 0..j {
        out.lam[k] = chain.lam[k].v;
        out.w[k] = chain.w[k].v;
        out.dlam_dy[k] = chain.lam[k].b;
    }
    out
}

/// The recursion for order `N`: `Order<N>: SupportedOrder` for `N = 2 ..= 8`.
pub trait SupportedOrder {
    /// The level of step `n - 2`.
    type Chain: Level;
}

/// The order `N` as a type.
#[derive(Debug)]
pub struct Order<const N: usize>;

impl SupportedOrder for Order<2> {
    type Chain = Base;
}
impl SupportedOrder for Order<3> {
    type Chain = Up<Base>;
}
impl SupportedOrder for Order<4> {
    type Chain = Up<Up<Base>>;
}
impl SupportedOrder for Order<5> {
    type Chain = Up<Up<Up<Base>>>;
}
impl SupportedOrder for Order<6> {
    type Chain = Up<Up<Up<Up<Base>>>>;
}
impl SupportedOrder for Order<7> {
    type Chain = Up<Up<Up<Up<Up<Base>>>>>;
}
impl SupportedOrder for Order<8> {
    type Chain = Up<Up<Up<Up<Up<Up<Base>>>>>>;
}
