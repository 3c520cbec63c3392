//! The order-`n` controller from physical constants (issue 30, "an order-n
//! constructor"): `StrictConfig::motor_link` and `StrictConfig::flexible_joint`
//! in one call each give the shipped `motor-link` and `flexible-joint`
//! scenarios' controllers, for every preset, but for the two sample counts a
//! scenario states in samples (`[controller]`'s `gate_settle_samples = 10`,
//! `max_rejections = 25`, the paper's 500 Hz counts) where the constructor
//! derives them from the period (20 ms and 50 ms of samples, as
//! `ControllerConfig::for_joint` does).

use bsmc_core::{DrivenLink, Preset, StrictConfig};
use bsmc_sim::Scenario;

#[test]
fn the_constructors_give_the_shipped_scenarios_controllers() {
    let link = DrivenLink::<f64>::scorbot();
    for preset in Preset::ALL {
        let ml = Scenario::load("motor-link").unwrap();
        let mut from_scenario = ml.strict_config::<3>(preset).unwrap();
        let built = StrictConfig::<f64, 3, 7>::motor_link(&link, ml.plant.L_m, preset).unwrap();
        assert_eq!(built.gate_settle_samples, 100, "20 ms at 5 kHz");
        assert_eq!(built.gate.max_rejections, 250, "50 ms at 5 kHz");
        from_scenario.gate_settle_samples = built.gate_settle_samples;
        from_scenario.gate.max_rejections = built.gate.max_rejections;
        assert_eq!(built, from_scenario, "motor-link {preset:?}");

        let fj = Scenario::load("flexible-joint").unwrap();
        let mut from_scenario = fj.strict_config::<4>(preset).unwrap();
        let built =
            StrictConfig::<f64, 4, 7>::flexible_joint(&link, fj.plant.k_s, fj.plant.J_m, preset)
                .unwrap();
        from_scenario.gate_settle_samples = built.gate_settle_samples;
        from_scenario.gate.max_rejections = built.gate.max_rejections;
        assert_eq!(built, from_scenario, "flexible-joint {preset:?}");
    }
}
