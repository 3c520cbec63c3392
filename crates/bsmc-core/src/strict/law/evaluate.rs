//! The law at one sample: the virtual controls, errors, compensation
//! terms and voltage (`evaluate`), before the updates.
#![allow(clippy::indexing_slicing)]

use super::*;

impl<T: Real, const N: usize, const M: usize> StrictSmc<T, N, M>
where
    Order<N>: SupportedOrder,
{
    /// The virtual controls, errors and `Omega_n` at this sample.
    #[inline]
    ///
    /// `known` is [`StepInput::known_accel`]: it joins the last channel's
    /// nominal term `F_n`, in the law and in the observer's prediction.
    pub(super) fn evaluate(
        &self,
        y: T,
        r: &ReferenceN<T, N>,
        st: &StrictState<T, N, M>,
        known: T,
    ) -> Law<T, N, M> {
        let cfg = &self.cfg;
        let g = &cfg.gains;
        let sw = cfg.switches;
        let half = c::<T>(0.5);
        let b_u = cfg.nominal.b_u_hat;
        let x1t = y - st.x_hat[0];
        // the observer's output correction inside `Omega_i`: the literal
        // form (and n = 2) only, MODEL.md section 10
        let x1t_in_omega = if cfg.innovation_in_derivatives() {
            x1t
        } else {
            T::zero()
        };
        let x1_rel = st.x_hat[0] - cfg.nominal.q0_rad;
        let x2h = st.x_hat[1];

        // Each channel's known terms at T, with the regressors the updates need.
        let zero = T::zero();
        let mut terms = [ChannelTerms {
            nominal: zero,
            fwnn: zero,
            friction: zero,
        }; N];
        let gravity = cfg.nominal.gravity.iter().any(|g| *g != zero);
        let cos_x1 = if gravity {
            crate::scalar::sin_cos(st.x_hat[0]).1
        } else {
            zero
        };
        if self.nominal_active {
            let mut xh = [zero; N];
            xh.iter_mut()
                .zip(st.x_hat.iter())
                .for_each(|(o, v)| *o = *v);
            for (i, t) in terms.iter_mut().enumerate() {
                t.nominal = chain::nominal_term(cfg, &xh, i, cos_x1);
            }
        }
        // `F_n` enters only `Omega_n` and the observer's last row: no partial
        // derivative of a lower virtual control contains it.
        if known != zero {
            terms[N - 1].nominal += known;
        }
        let mut xi = [Regressor {
            psi: SVector::zeros(),
            varphi: SVector::zeros(),
        }; N];
        let mut h_v = [(T::zero(), T::zero()); N];
        for (i, ((t, xi_i), h)) in terms
            .iter_mut()
            .zip(xi.iter_mut())
            .zip(h_v.iter_mut())
            .enumerate()
        {
            let fw = &cfg.fwnn[i];
            if i == 0 {
                if fw.enabled {
                    let mut r = fw.network.regressor(&Vector2::new(x1_rel, T::zero()));
                    // channel 1: the first input's memberships alone
                    for (p, rule) in r.psi.iter_mut().zip(fw.network.rules.iter()) {
                        *p = rule[0].value(x1_rel);
                    }
                    r.varphi[1] = T::zero();
                    t.fwnn = st.theta[0].output(&r);
                    *xi_i = r;
                }
            } else {
                if fw.enabled {
                    *xi_i = fw.network.regressor(&Vector2::new(x1_rel, x2h));
                    t.fwnn = st.theta[i].output(xi_i);
                }
            }
            if let (true, Some(f)) = (sw.friction_compensation, &cfg.friction[i]) {
                let v = st.x_hat[i] * f.velocity_scale;
                let hv = f.observer.stribeck.h(v);
                *h = (hv, v);
                t.friction = f.b_hat * st.friction[i].force_with_h(hv, v);
            }
        }

        let mut w = [T::zero(); N];
        let mut dy = [T::zero(); N];
        let mut lam0 = [T::zero(); N];
        let mut filter = st.filter;
        let filtered = matches!(cfg.derivatives, Derivatives::CommandFiltered { .. });
        // e: the errors the law and the adaptation use (compensated when filtered)
        let mut e = [T::zero(); N];
        let omega_n;
        let tanh1;
        if !filtered {
            let top = self.exact_chain(y, r, st, &terms);
            tanh1 = top.tanh1;
            w = top.w;
            w[N - 1] = st.x_hat[N - 1] - top.lam[N - 2];
            dy = top.dlam_dy;
            omega_n =
                x1t_in_omega * cfg.observer_gains[N - 1] + terms[N - 1].nominal + terms[N - 1].fwnn
                    - terms[N - 1].friction
                    - top.lam_last_rate
                    - r.derivatives[N - 1];
            e = w;
        } else {
            // lam_1 and its y-partial (one dual level), then the filtered chain
            w[0] = y - r.y_d;
            let u = chain::Step1 {
                c: g.c[0] + half,
                rho: g.rho[0],
                kappa: g.kappa[0],
            };
            // Farrell's structure (MODEL.md section 9, "command filtering as
            // Farrell wrote it"): the linear gains act on the uncompensated
            // errors, whose lag the compensation states carry with the same
            // gains; every other term (robust, damping) acts on the
            // compensated errors `e`, so that `e_i' = e_(i+1) - c_i e_i -
            // e_(i-1) - (terms in e_i)` is autonomous.
            e[0] = w[0] - st.compensation[0];
            // u(e1) - (c1 + 1/2) xi_1 = -(c1 + 1/2) w1 - rho1 tanh(rho1 e1 / kappa1)
            let (value, slope, t1) = u.value_and_derivative(e[0]);
            lam0[0] = value - u.c * st.compensation[0] - terms[0].total() + r.derivatives[0];
            dy[0] = slope;
            tanh1 = t1;
            if !st.filters_set {
                filter[0] = [lam0[0], T::zero()];
            }
            for j in 1..N - 1 {
                w[j] = st.x_hat[j] - filter[j - 1][0];
                e[j] = w[j] - st.compensation[j];
                let omega =
                    cfg.observer_gains[j] * x1t_in_omega + terms[j].total() - filter[j - 1][1];
                let damping = if j == 1 {
                    self.damping[1] * dy[0] * dy[0] * e[j]
                } else {
                    T::zero()
                };
                let t = (g.rho[j] * e[j] / g.kappa[j]).tanh();
                lam0[j] = -g.c[j] * w[j] - e[j - 1] - omega - damping - g.rho[j] * t;
                if !st.filters_set {
                    filter[j] = [lam0[j], T::zero()];
                }
            }
            w[N - 1] = st.x_hat[N - 1] - filter[N - 2][0];
            e[N - 1] = w[N - 1];
            omega_n =
                cfg.observer_gains[N - 1] * x1t_in_omega + terms[N - 1].total() - filter[N - 2][1];
        }

        // The last step (45): damping and the cross term, then sliding mode or
        // plain backstepping.
        let last = N - 1;
        let d_last = if filtered && last >= 2 {
            T::zero()
        } else {
            self.damping[last]
        };
        let damping = d_last * dy[last - 1] * dy[last - 1] * w[last];
        let (a_sliding, a_rest, s) = if sw.sliding_mode {
            let mut s = T::zero();
            for (k, ek) in e.iter().enumerate().take(last) {
                s += g.gamma[k] * *ek;
            }
            let s = s + e[last];
            let switching = if self.phi > T::zero() {
                sat(s / self.phi)
            } else {
                sgn(s)
            };
            // sum gamma_k e_k' (its known part), e_k' = e_(k+1) - c_k e_k - e_(k-1) - d_k (..)^2 e_k - rho_k tanh_k
            let mut known = T::zero();
            for k in 0..last {
                // the robust and damping terms act on `e` (= `w` in exact mode)
                let tk = if k == 0 {
                    tanh1
                } else {
                    (g.rho[k] * e[k] / g.kappa[k]).tanh()
                };
                let ek_dot = if k == 0 {
                    e[1] - (g.c[0] + half) * e[0] - g.rho[0] * tk
                } else {
                    let dk = if filtered && k >= 2 {
                        T::zero()
                    } else {
                        self.damping[k]
                    };
                    e[k + 1]
                        - g.c[k] * e[k]
                        - e[k - 1]
                        - dk * dy[k - 1] * dy[k - 1] * e[k]
                        - g.rho[k] * tk
                };
                known += g.gamma[k] * ek_dot;
            }
            let a_sm = -known
                - g.rho[last] * (g.rho[last] * s / g.kappa[last]).tanh()
                - g.big_k1 * s
                - g.big_k2 * switching;
            (a_sm, -e[last - 1] - damping, s)
        } else {
            (
                T::zero(),
                -e[last - 1]
                    - damping
                    - g.c[last] * w[last]
                    - g.rho[last] * (g.rho[last] * w[last] / g.kappa[last]).tanh(),
                e[last],
            )
        };
        let a_d = -omega_n + a_sliding + a_rest;
        let v_d = a_d / b_u;
        let v = if sw.deadzone_compensation {
            st.deadzone.inverse(v_d)
        } else {
            v_d
        };
        let v_max = cfg.v_max_volts;
        let v_sat = clamp(v, -v_max, v_max);
        let saturated = v_sat != v;

        let mut driver = [T::zero(); N];
        for (k, d) in driver.iter_mut().enumerate() {
            *d = if k == last {
                s
            } else if sw.sliding_mode {
                g.gamma[k] * s + e[k]
            } else {
                e[k]
            };
        }
        let tl = &terms[last];
        let friction_hat = cfg
            .friction
            .iter()
            .zip(terms.iter())
            .rev()
            .find_map(|(f, t)| f.as_ref().map(|f| t.friction / f.b_hat))
            .unwrap_or(T::zero());
        let out = StepOutput {
            voltage: v_sat,
            v_desired: v_d,
            v_unsaturated: v,
            terms: Terms {
                sliding_mode: a_sliding / b_u,
                fwnn: -tl.fwnn / b_u,
                friction: tl.friction / b_u,
                deadzone: v - v_d,
                backstepping: (a_d - a_sliding + tl.fwnn - tl.friction) / b_u,
            },
            w1: w[0],
            // the second surface at every order (`errors()` has them all)
            w2: w[1],
            s,
            friction_hat,
            faults: Faults {
                saturated,
                ..Faults::default()
            },
        };
        Law {
            // the drivers too: a projection would turn a NaN update into a bound
            finite: v.is_finite()
                && a_d.is_finite()
                && s.is_finite()
                && driver.iter().all(|d| d.is_finite()),
            out,
            x1t,
            a_d,
            known,
            terms,
            xi,
            h_v,
            driver,
            lam0,
            w,
            filter,
        }
    }
}
