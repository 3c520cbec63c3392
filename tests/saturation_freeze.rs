//! While the voltage saturates no adaptive law moves (MODEL.md section 8,
//! "adaptation under saturation"): a blocked link, held where it is while
//! the reference moves on, leaves every FWNN, friction and deadzone estimate
//! bit for bit where it was for as long as the drive sits at its limit, for
//! every preset; with the freeze switched off the FWNN winds up; released,
//! the loop tracks again within 2 s.

use bsmc_core::{BacksteppingSmc, ControllerState, Preset, Reference, SaturationFreeze};
use bsmc_sim::{Plant, Scenario};

const BLOCK_AT: f64 = 2.0;
const BLOCK_SECS: f64 = 6.0;
/// The reference while the link is blocked: it moves 1 rad away and back.
fn blocked_reference(s: &Scenario, t: f64) -> Reference<f64> {
    let base = s.reference_at(t);
    let w = 1.0;
    let tau = t - BLOCK_AT;
    Reference {
        y_d: base.y_d + 1.0 * (w * tau).sin(),
        y_d_dot: base.y_d_dot + 1.0 * w * (w * tau).cos(),
        y_d_ddot: base.y_d_ddot - 1.0 * w * w * (w * tau).sin(),
    }
}

fn adaptive_part_equal(a: &ControllerState<f64, 7>, b: &ControllerState<f64, 7>) -> bool {
    let (fa, fb) = (&a.friction[1], &b.friction[1]);
    a.theta[0] == b.theta[0]
        && a.theta[1] == b.theta[1]
        && a.deadzone == b.deadzone
        && fa.sigma0 == fb.sigma0
        && fa.sigma3 == fb.sigma3
        && fa.sigma4 == fb.sigma4
        && fa.alpha == fb.alpha
}

struct Outcome {
    saturated_steps: usize,
    /// Saturated steps in which some adaptive estimate changed.
    moved_while_saturated: usize,
    /// Saturated steps in which the FWNN weights changed.
    fwnn_moved_while_saturated: usize,
    /// Largest `|q - y_d|` over [release + 2 s, release + 4 s] (rad).
    max_error_after_release: f64,
}

fn blocked_run(preset: Preset, freeze: SaturationFreeze) -> Outcome {
    let s = Scenario::load("paper-sim").unwrap();
    let mut cfg = s.controller_config(preset).unwrap();
    cfg.saturation_freeze = freeze;
    let mut ctl = BacksteppingSmc::new(cfg).unwrap();
    let mut plant = Plant::new(s.link_params(), s.q0_rad, s.plant.substep_secs);
    let dt = cfg.dt_secs;
    let (mut sat, mut moved, mut fwnn_moved) = (0, 0, 0);
    let mut max_err: f64 = 0.0;
    let release = BLOCK_AT + BLOCK_SECS;
    let steps = ((release + 4.0) / dt).round() as usize;
    for k in 0..steps {
        let t = k as f64 * dt;
        let blocked = (BLOCK_AT..release).contains(&t);
        let r = if blocked {
            blocked_reference(&s, t)
        } else {
            s.reference_at(t)
        };
        let before = *ctl.state();
        let out = ctl.step(plant.measure(), r);
        if blocked {
            if out.faults.saturated {
                sat += 1;
                if !adaptive_part_equal(&before, ctl.state()) {
                    moved += 1;
                }
                if before.theta[1] != ctl.state().theta[1]
                    || before.theta[0] != ctl.state().theta[0]
                {
                    fwnn_moved += 1;
                }
            }
            // the link does not move: the plant is not advanced
        } else {
            plant.advance(out.voltage, dt);
        }
        if t >= release + 2.0 {
            max_err = max_err.max((plant.state().q - r.y_d).abs());
        }
    }
    Outcome {
        saturated_steps: sat,
        moved_while_saturated: moved,
        fwnn_moved_while_saturated: fwnn_moved,
        max_error_after_release: max_err,
    }
}

#[test]
fn blocked_link_freezes_every_estimate_and_recovers() {
    for p in Preset::ALL {
        let o = blocked_run(p, SaturationFreeze::AllLaws);
        assert!(
            o.saturated_steps >= 2000,
            "{p}: only {} saturated steps",
            o.saturated_steps
        );
        assert_eq!(
            o.moved_while_saturated, 0,
            "{p}: estimates moved in {} of {} saturated steps",
            o.moved_while_saturated, o.saturated_steps
        );
        // normal tracking has max errors of 0.03-0.3 mrad (README)
        assert!(
            o.max_error_after_release < 1e-3,
            "{p}: max error {:e} rad 2-4 s after the release",
            o.max_error_after_release
        );
        // the same run without the freeze: the FWNN winds up while saturated
        let off = blocked_run(p, SaturationFreeze::Off);
        assert!(
            off.fwnn_moved_while_saturated > 0,
            "{p}: without the freeze the FWNN must move ({} saturated steps)",
            off.saturated_steps
        );
    }
}
