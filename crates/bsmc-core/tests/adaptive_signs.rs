//! Every adaptive law has the right sign: it moves its estimate toward the
//! truth (and the printed deadzone laws, which have the wrong sign, away).
//!
//! Each test starts one estimate off the truth with everything else exact
//! and the other laws frozen (rate 0), runs the closed loop on a minimal test
//! plant whose model the controller knows exactly apart from that estimate,
//! and checks that the estimate moved toward the truth. For the deadzone
//! laws, the printed (wrong-sign) laws must move it away.
//!
//! The test plant: `q'' = b_u D(V) - b F_f(z, v) + f(q, v)`, RK4 with 0.1 ms
//! sub-steps under the 2 ms zero-order hold, no gravity (`f` is the FWNN's
//! target, zero unless a test sets it), friction from the core's pure
//! functions (or none), deadzone from the core's pure function.

use bsmc_core::{
    AdhesionModel, BacksteppingSmc, ControllerConfig, Deadzone, DeadzoneLaw, ElastoPlastic,
    FwnnWeights, Preset, Reference,
};
use nalgebra::Vector2;

type Cfg = ControllerConfig<f64, 7>;

struct TestPlant {
    q: f64,
    v: f64,
    z: f64,
    b: f64,
    b_u: f64,
    deadzone: Deadzone<f64>,
    friction: Option<ElastoPlastic<f64>>,
    /// unknown acceleration `theta*^T xi2(q, v)`.
    target: Option<(
        FwnnWeights<f64, 2, 7>,
        bsmc_core::FuzzyWaveletNetwork<f64, 2, 7>,
    )>,
}

impl TestPlant {
    fn deriv(&self, q: f64, v: f64, z: f64, u: f64) -> (f64, f64, f64) {
        let (zd, ff) = match &self.friction {
            Some(f) => f.z_dot_and_force(z, v),
            None => (0.0, 0.0),
        };
        let extra = match &self.target {
            Some((w, net)) => w.output(&net.regressor(&Vector2::new(q, v))),
            None => 0.0,
        };
        (v, self.b_u * u - self.b * ff + extra, zd)
    }

    fn advance(&mut self, voltage: f64, dt: f64) {
        let u = self.deadzone.output(voltage);
        let n = 20;
        let h = dt / n as f64;
        for _ in 0..n {
            let (q, v, z) = (self.q, self.v, self.z);
            let k1 = self.deriv(q, v, z, u);
            let k2 = self.deriv(
                q + 0.5 * h * k1.0,
                v + 0.5 * h * k1.1,
                z + 0.5 * h * k1.2,
                u,
            );
            let k3 = self.deriv(
                q + 0.5 * h * k2.0,
                v + 0.5 * h * k2.1,
                z + 0.5 * h * k2.2,
                u,
            );
            let k4 = self.deriv(q + h * k3.0, v + h * k3.1, z + h * k3.2, u);
            self.q += h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
            self.v += h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
            self.z += h / 6.0 * (k1.2 + 2.0 * k2.2 + 2.0 * k3.2 + k4.2);
        }
    }
}

/// All adaptation off; FWNN off; q0 = 0 with no gravity in the test plant.
/// The deadzone gate is opened: these tests check the sign of each law, and
/// with a 30 % slope mismatch the innovation stays above the 1 mrad gate
/// for most of the run (the gate has tests of its own, in
/// `tests/closed_loop.rs` and the controller's unit tests).
fn frozen(preset: Preset) -> Cfg {
    let mut c = Cfg::paper_simulation(preset);
    c.deadzone.gate_rad = None;
    c.fwnn2.rate = 0.0;
    c.deadzone.rates = bsmc_core::DeadzoneRates {
        eta_mr: 0.0,
        eta_ml: 0.0,
        eta_dr: 0.0,
        eta_dl: 0.0,
    };
    c.friction.rates = bsmc_core::FrictionRates {
        eta_0: 0.0,
        eta_3: 0.0,
        eta_4: 0.0,
        eta_alpha: 0.0,
    };
    c
}

fn plant(cfg: &Cfg, friction: Option<ElastoPlastic<f64>>) -> TestPlant {
    TestPlant {
        q: 0.0,
        v: 0.0,
        z: 0.0,
        b: cfg.nominal.b_hat,
        b_u: cfg.nominal.b_u_hat,
        deadzone: Deadzone::paper(),
        friction,
        target: None,
    }
}

/// Runs `secs` of the paper reference; `probe` reads the estimate each step.
fn run<F: FnMut(&BacksteppingSmc<f64, 7>) -> f64>(
    cfg: Cfg,
    mut p: TestPlant,
    theta2: Option<FwnnWeights<f64, 2, 7>>,
    secs: f64,
    (amplitude, w): (f64, f64),
    mut probe: F,
) -> (f64, f64) {
    let mut ctl = BacksteppingSmc::new(cfg).unwrap();
    if let Some(th) = theta2 {
        let mut st = *ctl.state();
        st.theta[1] = th;
        ctl.set_state(st).unwrap();
    }
    let start = probe(&ctl);
    let steps = (secs / cfg.dt_secs) as usize;
    for k in 0..steps {
        let t = k as f64 * cfg.dt_secs;
        let r = Reference {
            y_d: amplitude * (w * t).sin(),
            y_d_dot: amplitude * w * (w * t).cos(),
            y_d_ddot: -amplitude * w * w * (w * t).sin(),
        };
        let out = ctl.step(p.q, r);
        assert!(!out.faults.rejected());
        p.advance(out.voltage, cfg.dt_secs);
    }
    (start, probe(&ctl))
}

fn assert_toward(name: &str, truth: f64, start: f64, end: f64) {
    let (d0, d1) = ((start - truth).abs(), (end - truth).abs());
    assert!(
        d1 < 0.95 * d0,
        "{name}: |{start} - {truth}| = {d0} -> |{end} - {truth}| = {d1}: not toward the truth"
    );
}

fn assert_away(name: &str, truth: f64, start: f64, end: f64) {
    let (d0, d1) = ((start - truth).abs(), (end - truth).abs());
    assert!(
        d1 > d0,
        "{name}: printed law should move away: {d0} -> {d1}"
    );
}

#[derive(Clone, Copy)]
enum Dz {
    Mr,
    Ml,
    Dmr,
    Dml,
}

fn deadzone_case(which: Dz, offset: f64, law: DeadzoneLaw) -> (f64, f64, f64) {
    let mut cfg = frozen(Preset::Bsdc);
    cfg.deadzone.law = law;
    let truth = Deadzone::<f64>::paper().as_estimate();
    let r = &mut cfg.deadzone.rates;
    let (t, get): (f64, fn(&BacksteppingSmc<f64, 7>) -> f64) = match which {
        Dz::Mr => {
            r.eta_mr = 10.0;
            cfg.deadzone.initial.mr += offset;
            (truth.mr, |c| c.estimates().deadzone.mr)
        }
        Dz::Ml => {
            r.eta_ml = 10.0;
            cfg.deadzone.initial.ml += offset;
            (truth.ml, |c| c.estimates().deadzone.ml)
        }
        Dz::Dmr => {
            r.eta_dr = 30.0;
            cfg.deadzone.initial.dmr += offset;
            (truth.dmr, |c| c.estimates().deadzone.dmr)
        }
        Dz::Dml => {
            r.eta_dl = 30.0;
            cfg.deadzone.initial.dml += offset;
            (truth.dml, |c| c.estimates().deadzone.dml)
        }
    };
    // A known load (the FWNN holds it exactly, frozen) keeps V_d on one side
    // of the deadzone: around +1 V for the right-hand laws, -1 V for the left;
    // 0.05 rad at 1 Hz swings V_d by +-0.3 V around it. (Near V_d = 0 the
    // inverse jumps between its branches and the sign of V s within a branch
    // says nothing about the estimate: that regime is not a sign test.)
    let side = if matches!(which, Dz::Mr | Dz::Dmr) {
        1.0
    } else {
        -1.0
    };
    let mut p = plant(&cfg, None);
    let net = cfg.fwnn2.network;
    let xi0 = net.regressor(&Vector2::zeros());
    let mut load = FwnnWeights::<f64, 2, 7>::zeros();
    load.add_scaled(&xi0, -side * cfg.nominal.b_u_hat / xi0.norm_squared());
    p.target = Some((load, net));
    let (s, e) = run(cfg, p, Some(load), 10.0, (0.05, std::f64::consts::TAU), get);
    (t, s, e)
}

#[test]
fn deadzone_laws_move_toward_truth_and_printed_away() {
    for (which, name, offsets) in [
        (Dz::Mr, "mr", [0.3, -0.3]),
        (Dz::Ml, "ml", [0.3, -0.3]),
        (Dz::Dmr, "dmr", [0.15, -0.15]),
        (Dz::Dml, "dml", [0.15, -0.15]),
    ] {
        for off in offsets {
            let (t, s, e) = deadzone_case(which, off, DeadzoneLaw::Corrected);
            assert_toward(&format!("{name} offset {off}"), t, s, e);
            let (t, s, e) = deadzone_case(which, off, DeadzoneLaw::Printed);
            assert_away(&format!("{name} offset {off} (printed)"), t, s, e);
        }
    }
}

fn friction_case(field: usize, factor: f64, lugre: bool) -> (f64, f64, f64) {
    let mut cfg = frozen(Preset::Bsdfc);
    let mut model = ElastoPlastic::<f64>::paper();
    if lugre {
        model.adhesion = AdhesionModel::LuGre;
    }
    let exact = cfg.friction.initial;
    let rates = [3e9, 3e10, 3e4, 3e3];
    cfg.friction.initial.alpha = 1.0; // exact for LuGre
    let r = &mut cfg.friction.rates;
    let i = &mut cfg.friction.initial;
    let (truth, get): (f64, fn(&BacksteppingSmc<f64, 7>) -> f64) = match field {
        0 => {
            r.eta_0 = rates[0];
            i.sigma0 = exact.sigma0 * factor;
            (exact.sigma0, |c| c.estimates().friction.sigma0)
        }
        1 => {
            r.eta_3 = rates[1];
            i.sigma3 = exact.sigma3 * factor;
            (exact.sigma3, |c| c.estimates().friction.sigma3)
        }
        2 => {
            r.eta_4 = rates[2];
            i.sigma4 = exact.sigma4 * factor;
            (exact.sigma4, |c| c.estimates().friction.sigma4)
        }
        _ => {
            r.eta_alpha = rates[3];
            i.alpha = factor;
            (1.0, |c| c.estimates().friction.alpha)
        }
    };
    let p = plant(&cfg, Some(model));
    let (s, e) = run(cfg, p, None, 10.0, (0.05, 1.2566), get);
    (truth, s, e)
}

#[test]
fn friction_laws_move_toward_truth() {
    for (field, name, factors) in [
        (0, "sigma0", [1.5, 0.7]),
        (1, "sigma3", [1.5, 0.7]),
        (2, "sigma4", [1.5, 0.7]),
        (3, "alpha", [0.5, 0.5]),
    ] {
        for f in factors {
            let (t, s, e) = friction_case(field, f, true);
            assert_toward(&format!("{name} x{f}"), t, s, e);
        }
    }
}

#[test]
fn fwnn_law_moves_toward_truth() {
    // The plant has an unknown acceleration theta*^T xi2(q, v); theta starts at 0.
    let mut cfg = frozen(Preset::Bsc);
    cfg.fwnn2.rate = 1000.0;
    let net = cfg.fwnn2.network;
    let xi0 = net.regressor(&Vector2::zeros());
    let mut star = FwnnWeights::<f64, 2, 7>::zeros();
    star.add_scaled(&xi0, -20.0 / xi0.norm_squared()); // -20 rad/s^2 at rest
    star.phi[1] += 0.5;
    let mut p = plant(&cfg, None);
    p.target = Some((star, net));
    let dist = move |c: &BacksteppingSmc<f64, 7>| {
        let th = c.state().theta[1];
        ((th.phi - star.phi).norm_squared() + (th.wf - star.wf).norm_squared()).sqrt()
    };
    let (s, e) = run(cfg, p, None, 10.0, (0.005, 1.2566), dist);
    assert!(e < 0.8 * s, "||theta - theta*||: {s} -> {e}");
}
