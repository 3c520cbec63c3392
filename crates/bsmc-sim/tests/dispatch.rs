//! Build once, dispatch once (issue 30, acceptance 3): what
//! `Scenario::at_order` hands out is of the scenario's order on every
//! plant, and the one loop it drives is the loop every caller runs.

use bsmc_core::Preset;
use bsmc_sim::{run, AnyPlant, AtOrder, OrderParts, RunOptions, Scenario, SimPlant};

const PLANTS: [(&str, usize); 3] = [
    ("paper-sim", 2),
    ("motor-link-vertical", 3),
    ("flexible-joint-vertical", 4),
];

/// The order and the plant's state names `at_order` runs with.
struct Probe;

impl AtOrder for Probe {
    type Output = (usize, Vec<&'static str>, usize);
    fn at<const N: usize, P>(self, parts: OrderParts<'_, N, P>) -> Self::Output
    where
        bsmc_core::Order<N>: bsmc_core::SupportedOrder,
        P: SimPlant,
    {
        let names = parts.plant().full_state().iter().map(|(k, _)| *k).collect();
        let derivatives = parts.reference(0.3).derivatives.len();
        (N, names, derivatives)
    }
}

#[test]
fn every_plant_is_dispatched_at_its_order() {
    for (name, order) in PLANTS {
        let s = Scenario::load(name).unwrap();
        let (n, names, derivatives) = s.at_order(Probe);
        assert_eq!((n, derivatives), (order, order), "{name}");
        assert_eq!(s.reference_values(0.3).len(), order + 1, "{name}");
        assert_eq!(
            s.any_controller(Preset::Bsdfc).unwrap().order(),
            order,
            "{name}"
        );
        let plant = s.any_plant();
        assert_eq!(
            plant
                .full_state()
                .iter()
                .map(|(k, _)| *k)
                .collect::<Vec<_>>(),
            names,
            "{name}"
        );
        let kind = match plant {
            AnyPlant::Link(_) => 2,
            AnyPlant::MotorLink(_) => 3,
            AnyPlant::FlexibleJoint(_) => 4,
        };
        assert_eq!(kind, order, "{name}");
    }
}

/// Stepping `AnyController` and `AnyPlant` by hand, as the Python bindings
/// do, reproduces the loop's run bit for bit on every plant (no sensor
/// noise or faults in these scenarios' way: the reading is the sensor's).
#[test]
fn the_dispatched_parts_step_as_the_loop_runs() {
    for (name, _) in PLANTS {
        let s = Scenario::load(name).unwrap();
        let opts = RunOptions {
            t_end: Some(0.5),
            record: true,
        };
        let rec = run(&s, Preset::Bsdfc, opts).unwrap().recording.unwrap();
        let mut ctl = s.any_controller(Preset::Bsdfc).unwrap();
        let mut plant = s.any_plant();
        let mut sensor = s.sensor();
        let dt = s.controller.dt_secs;
        for (k, v) in rec.voltage.iter().enumerate() {
            let t = k as f64 * dt;
            let y = sensor.read(plant.link().0);
            let r = s.reference_values(t);
            let out = ctl.step(y, r[0], &r[1..], Default::default());
            assert_eq!(out.voltage.to_bits(), v.to_bits(), "{name} at step {k}");
            plant.advance(out.voltage + s.disturbances.voltage_at(t), dt);
        }
    }
}
