//! The estimator state in and out of a controller: export and import as a
//! flat array, snapshots, warm starts, reset.
#![allow(clippy::indexing_slicing)]

use super::*;

impl<T: Real, const N: usize, const M: usize> StrictSmc<T, N, M>
where
    Order<N>: SupportedOrder,
{
    /// The number of values [`StrictSmc::export`] writes: the whole
    /// estimator state of an order-`N` controller with `M` rules.
    pub const EXPORT_LEN: usize = N // x_hat
        + 2 * N * (M + 2) // theta, theta_rate (phi, then wf, per channel)
        + 4 // deadzone
        + 2 * 5 * N // friction, friction_rate (sigma0, sigma3, sigma4, alpha, z)
        + 2 * N // filter
        + N // compensation
        + 2 // last_voltage, last_drive
        + 3 // initialized, observer_age, filters_set
        + 1 // consecutive gate rejections
        + N; // the last step's errors w

    /// Writes the estimator state as a flat array of `T`, for those who log
    /// or persist it themselves (a warm start after a restart): `x_hat`,
    /// the FWNN weights per channel (`phi` then `w_f`) and their last
    /// updates, the deadzone estimates, the friction estimates and their
    /// last updates, the command filters and compensation, the last voltage
    /// and observer input, the flags and counters (as 0/1 and whole
    /// numbers), the gate's rejection count and the last errors:
    /// [`StrictSmc::EXPORT_LEN`] values. [`StrictSmc::import`] on a
    /// controller of the same configuration continues bit-identically.
    /// Returns the count written, or an error if `out` is shorter.
    pub fn export(&self, out: &mut [T]) -> Result<usize, ConfigError> {
        if out.len() < Self::EXPORT_LEN {
            return Err(ConfigError::OutOfRange {
                field: "export: output length",
            });
        }
        let st = &self.state;
        let mut k = 0usize;
        let mut put = |x: T| {
            if let Some(o) = out.get_mut(k) {
                *o = x;
            }
            k += 1;
        };
        let flag = |b: bool| if b { T::one() } else { T::zero() };
        // counters beyond 2^24 are exact in f32 no more; they only matter
        // below the gate's settle count
        let count = |n: u32| c::<T>(f64::from(n.min(1 << 24)));
        st.x_hat.iter().for_each(|x| put(*x));
        for w in st.theta.iter().chain(st.theta_rate.iter()) {
            w.phi.iter().chain(w.wf.iter()).for_each(|x| put(*x));
        }
        let d = &st.deadzone;
        [d.mr, d.ml, d.dmr, d.dml].into_iter().for_each(&mut put);
        for f in st.friction.iter().chain(st.friction_rate.iter()) {
            [f.sigma0, f.sigma3, f.sigma4, f.alpha, f.z]
                .into_iter()
                .for_each(&mut put);
        }
        st.filter.iter().flatten().for_each(|x| put(*x));
        st.compensation.iter().for_each(|x| put(*x));
        put(st.last_voltage);
        put(st.last_drive);
        put(flag(st.initialized));
        put(count(st.observer_age));
        put(flag(st.filters_set));
        put(count(self.rejections));
        self.last_w.iter().for_each(|x| put(*x));
        Ok(k)
    }

    /// Restores what [`StrictSmc::export`] wrote (the configuration is not
    /// in it: restore into a controller built from the same configuration).
    /// The state goes through [`StrictSmc::set_state`]: a non-finite value
    /// is refused, estimates are projected into their bounds. A slice of
    /// another length is refused and the controller left as it was.
    pub fn import(&mut self, values: &[T]) -> Result<(), ConfigError> {
        if values.len() != Self::EXPORT_LEN {
            return Err(ConfigError::OutOfRange {
                field: "import: input length",
            });
        }
        let mut it = values.iter().copied();
        let mut next = || it.next().unwrap_or_else(T::zero);
        let mut st = self.state;
        st.x_hat.iter_mut().for_each(|x| *x = next());
        for w in st.theta.iter_mut().chain(st.theta_rate.iter_mut()) {
            w.phi
                .iter_mut()
                .chain(w.wf.iter_mut())
                .for_each(|x| *x = next());
        }
        let d = &mut st.deadzone;
        for x in [&mut d.mr, &mut d.ml, &mut d.dmr, &mut d.dml] {
            *x = next();
        }
        for f in st.friction.iter_mut().chain(st.friction_rate.iter_mut()) {
            for x in [
                &mut f.sigma0,
                &mut f.sigma3,
                &mut f.sigma4,
                &mut f.alpha,
                &mut f.z,
            ] {
                *x = next();
            }
        }
        st.filter.iter_mut().flatten().for_each(|x| *x = next());
        st.compensation.iter_mut().for_each(|x| *x = next());
        st.last_voltage = next();
        st.last_drive = next();
        let count = |x: T| -> u32 {
            let v: f64 = x.to_subset().unwrap_or(0.0);
            if v.is_finite() && v > 0.0 {
                v.min(f64::from(u32::MAX)) as u32
            } else {
                0
            }
        };
        st.initialized = next() != T::zero();
        st.observer_age = count(next());
        st.filters_set = next() != T::zero();
        let rejections = count(next());
        let mut last_w = [T::zero(); N];
        last_w.iter_mut().for_each(|x| *x = next());
        if !last_w.iter().all(|x| x.is_finite()) {
            return Err(ConfigError::NonFinite { field: "import: w" });
        }
        self.set_state(st)?;
        self.rejections = rejections;
        self.last_w = last_w;
        // the clock is not part of the state: the next timestamped step
        // starts the period check afresh
        self.last_timestamp = None;
        Ok(())
    }

    /// Back to the initial estimates.
    pub fn reset(&mut self) {
        self.state = Self::initial_state(&self.cfg);
        self.rejections = 0;
        self.last_w = [T::zero(); N];
        self.last_timestamp = None;
    }

    /// Everything the controller carries from one step to the next beyond
    /// its configuration: [`StrictSmc::restore`] on a controller built
    /// from the same configuration continues bit-identically. With the
    /// `serde` feature the controller itself serialises as its
    /// configuration and this snapshot.
    pub fn snapshot(&self) -> StrictSnapshot<T, N, M> {
        StrictSnapshot {
            state: self.state,
            rejections: self.rejections,
            last_w: self.last_w,
        }
    }

    /// Restores a [`StrictSmc::snapshot`] (through
    /// [`StrictSmc::set_state`]: projected, a non-finite one refused and
    /// the controller left as it was).
    pub fn restore(&mut self, snapshot: &StrictSnapshot<T, N, M>) -> Result<(), ConfigError> {
        if !snapshot.last_w.iter().all(|w| w.is_finite()) {
            return Err(ConfigError::NonFinite { field: "last_w" });
        }
        self.set_state(snapshot.state)?;
        self.rejections = snapshot.rejections;
        self.last_w = snapshot.last_w;
        self.last_timestamp = None;
        Ok(())
    }

    /// A warm start with a fresh observer: back to the initial state
    /// ([`StrictSmc::reset`]), then the *learned* estimates of `learned`
    /// (a state saved from an earlier run, of this or another
    /// controller of the same order and rules): the FWNN weights, the
    /// deadzone and the friction parameters (`sigma0`, `sigma3`,
    /// `sigma4`, `alpha`), projected into this configuration's bounds.
    /// Everything that describes the plant's motion at the moment it was
    /// saved starts afresh: the observer (the next step sets `x1_hat = y`),
    /// the bristle estimates `z_hat`, the estimates' rates, the last
    /// voltage and the command filters. Use it after a restart, when the
    /// link has moved while the controller was off; use
    /// [`StrictSmc::restore`] to continue a run exactly.
    pub fn warm_start(&mut self, learned: &StrictState<T, N, M>) -> Result<(), ConfigError> {
        let mut st = Self::initial_state(&self.cfg);
        st.theta = learned.theta;
        st.deadzone = learned.deadzone;
        for (f, l) in st.friction.iter_mut().zip(learned.friction.iter()) {
            *f = FrictionEstimate { z: f.z, ..*l };
        }
        self.set_state(st)?;
        self.rejections = 0;
        self.last_w = [T::zero(); N];
        self.last_timestamp = None;
        Ok(())
    }

    /// Replaces the estimator state; projected into its bounds; a
    /// non-finite state is refused.
    pub fn set_state(&mut self, mut state: StrictState<T, N, M>) -> Result<(), ConfigError> {
        let rates_finite = state.theta_rate.iter().all(FwnnWeights::is_finite)
            && state.friction_rate.iter().all(|f| {
                [f.sigma0, f.sigma3, f.sigma4, f.alpha]
                    .iter()
                    .all(|x| x.is_finite())
            });
        if !(state.is_finite() && rates_finite) {
            return Err(ConfigError::NonFinite { field: "state" });
        }
        self.cfg.deadzone.bounds.project(&mut state.deadzone);
        for (f, c) in state.friction.iter_mut().zip(self.cfg.friction.iter()) {
            if let Some(c) = c {
                c.observer.project(f);
            }
        }
        for (th, fw) in state.theta.iter_mut().zip(self.cfg.fwnn.iter()) {
            // weights the law left on the ball stay as they are, to the bit
            if !th.within(fw.radius) {
                th.project(fw.radius);
            }
        }
        state.last_voltage = clamp(
            state.last_voltage,
            -self.cfg.v_max_volts,
            self.cfg.v_max_volts,
        );
        self.state = state;
        Ok(())
    }
}
