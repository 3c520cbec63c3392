//! Build once, dispatch once: the one place that turns a scenario's plant
//! kind into an order `N` and a plant type ([`Scenario::at_order`]). Code
//! generic over the order implements [`AtOrder`] and is handed the parts
//! of the scenario's order ([`OrderParts`]): the plant as a run starts it,
//! the paper's law for a preset and the reference it follows. The loop
//! ([`crate::run_with_stop`], the baselines'), the Python bindings' plant
//! and controller ([`crate::AnyPlant`], [`crate::AnyController`]), the
//! step-cost timing and the reference of every order go through it; no
//! other module of the CLI, the reports, the MCAP export or the bindings
//! matches on the plant kind or the order (`scripts/order_dispatch.py`
//! checks it).

use bsmc_core::{
    BacksteppingSmc, Order, Preset, ReferenceN, StrictConfig, StrictSmc, SupportedOrder,
};

use serde_json::Value;

use crate::analysis::{self, Analysis};
use crate::any_controller::AnyController;
use crate::error::SimError;
use crate::higher_order::{FlexibleJoint, MotorLink};
use crate::plant::Plant;
use crate::scenario::{PlantKind, Scenario};
use crate::sim_plant::{AnyPlant, SimPlant};

/// Code generic over the order of a scenario's plant: [`Scenario::at_order`]
/// calls [`AtOrder::at`] with the order and the plant type of the scenario.
pub trait AtOrder {
    /// What it gives.
    type Output;
    /// Runs at order `N` with the scenario's `parts`.
    fn at<const N: usize, P>(self, parts: OrderParts<'_, N, P>) -> Self::Output
    where
        Order<N>: SupportedOrder,
        P: SimPlant + Into<AnyPlant>,
        StrictSmc<f64, N, 7>: Into<AnyController>;
}

/// A law's configuration as a run's record holds it: JSON and `Debug`.
pub type ConfigRecord = (Value, String);

/// What differs between the orders without the order in its type: the
/// link's n = 2 analysis and configuration record, the order-`n` ones
/// ([`Scenario::order_ops`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct OrderOps {
    /// [`crate::analyze_scenario`].
    pub analyze: fn(&Scenario, Preset) -> Result<Analysis, SimError>,
    /// [`crate::nominal_radius`].
    pub nominal_radius: fn(&Scenario, Preset) -> Result<f64, SimError>,
    /// The radius [`crate::radius_grid`] maps.
    pub design_radius: fn(&Scenario, Preset) -> Result<f64, SimError>,
    /// The law's configuration for a run's record: JSON and `Debug`
    /// ([`Scenario::config_record`]).
    pub describe: fn(&Scenario, Preset) -> Result<ConfigRecord, SimError>,
}

const LINK_OPS: OrderOps = OrderOps {
    analyze: analysis::analyze_link,
    nominal_radius: analysis::link_nominal_radius,
    design_radius: analysis::link_design_radius,
    describe: |s, preset| {
        let cfg = s.controller_config(preset)?;
        Ok((bsmc_log::controller_config_json(&cfg), format!("{cfg:?}")))
    },
};

/// The order-`N` operations.
struct StrictOps<const N: usize>;

impl<const N: usize> StrictOps<N>
where
    Order<N>: SupportedOrder,
{
    const OPS: OrderOps = OrderOps {
        analyze: analysis::analyze_order_n::<N>,
        nominal_radius: analysis::order_n_radius::<N>,
        design_radius: analysis::order_n_radius::<N>,
        describe: |s, preset| {
            let cfg = s.strict_config::<N>(preset)?;
            Ok((bsmc_log::strict_config_json(&cfg), format!("{cfg:?}")))
        },
    };
}

/// What a scenario is made of at its order `N` with plant type `P`.
#[derive(Debug)]
pub struct OrderParts<'a, const N: usize, P> {
    /// The scenario.
    pub scenario: &'a Scenario,
    plant: fn(&Scenario) -> P,
    controller: fn(&Scenario, Preset) -> Result<StrictSmc<f64, N, 7>, SimError>,
    reference: fn(&Scenario, f64) -> ReferenceN<f64, N>,
    ops: OrderOps,
}

impl<const N: usize, P> OrderParts<'_, N, P> {
    /// The scenario's plant as a run starts it (at rest at `q0`), fresh.
    pub fn plant(&self) -> P {
        (self.plant)(self.scenario)
    }
}

impl<'a, const N: usize, P> OrderParts<'a, N, P>
where
    Order<N>: SupportedOrder,
{
    /// The paper's law for `preset`, fresh: at `N = 2` through the link's
    /// configuration and its checks ([`Scenario::controller_config`],
    /// [`BacksteppingSmc::new`], which name the n = 2 fields), at `N > 2`
    /// through [`Scenario::strict_config`].
    pub fn controller(&self, preset: Preset) -> Result<StrictSmc<f64, N, 7>, SimError> {
        (self.controller)(self.scenario, preset)
    }

    /// Its configuration.
    pub fn config(&self, preset: Preset) -> Result<StrictConfig<f64, N, 7>, SimError> {
        self.controller(preset).map(|c| *c.config())
    }

    /// The reference the paper's law follows at `t` (s): `y_d` and its
    /// first `N` derivatives. At `N = 2` the link's closed forms
    /// ([`Scenario::reference_at`], the paper's numbers bit for bit), at
    /// `N > 2` [`Scenario::reference_n`]. (The baselines follow
    /// [`Scenario::reference_n`] at every order; at `N = 2` the two differ
    /// in the last bits of a sine.)
    pub fn reference(&self, t: f64) -> ReferenceN<f64, N> {
        (self.reference)(self.scenario, t)
    }

    /// [`OrderParts::reference`] as a function that outlives the parts.
    pub fn reference_fn(&self) -> impl Fn(f64) -> ReferenceN<f64, N> + 'a {
        let (scenario, f) = (self.scenario, self.reference);
        move |t| f(scenario, t)
    }
}

fn link_controller(s: &Scenario, preset: Preset) -> Result<StrictSmc<f64, 2, 7>, SimError> {
    Ok(
        BacksteppingSmc::<f64, 7>::new(s.controller_config(preset)?)?
            .as_strict()
            .clone(),
    )
}

fn link_reference(s: &Scenario, t: f64) -> ReferenceN<f64, 2> {
    let r = s.reference_at(t);
    ReferenceN {
        y_d: r.y_d,
        derivatives: [r.y_d_dot, r.y_d_ddot],
    }
}

fn strict_controller<const N: usize>(
    s: &Scenario,
    preset: Preset,
) -> Result<StrictSmc<f64, N, 7>, SimError>
where
    Order<N>: SupportedOrder,
{
    Ok(StrictSmc::new(s.strict_config::<N>(preset)?)?)
}

impl Scenario {
    /// Runs `f` at the order of the scenario's plant: the link at `N = 2`
    /// ([`Plant`]), `motor-link` at 3 ([`MotorLink`]), `flexible-joint` at 4
    /// ([`FlexibleJoint`]). The one `match` on the plant kind above the
    /// scenario's own construction.
    pub fn at_order<F: AtOrder>(&self, f: F) -> F::Output {
        match self.plant.kind {
            PlantKind::Link => f.at::<2, Plant>(OrderParts {
                scenario: self,
                plant: Scenario::link_plant,
                controller: link_controller,
                reference: link_reference,
                ops: LINK_OPS,
            }),
            PlantKind::MotorLink => f.at::<3, MotorLink>(OrderParts {
                scenario: self,
                plant: Scenario::motor_link,
                controller: strict_controller::<3>,
                reference: Scenario::reference_n::<3>,
                ops: StrictOps::<3>::OPS,
            }),
            PlantKind::FlexibleJoint => f.at::<4, FlexibleJoint>(OrderParts {
                scenario: self,
                plant: Scenario::flexible_joint,
                controller: strict_controller::<4>,
                reference: Scenario::reference_n::<4>,
                ops: StrictOps::<4>::OPS,
            }),
        }
    }

    /// `y_d` and its first `n` derivatives at `t` (s), `n` the plant's
    /// order: what the paper's law follows ([`OrderParts::reference`]).
    pub fn reference_values(&self, t: f64) -> Vec<f64> {
        struct Values(f64);
        impl AtOrder for Values {
            type Output = Vec<f64>;
            fn at<const N: usize, P>(self, parts: OrderParts<'_, N, P>) -> Vec<f64>
            where
                Order<N>: SupportedOrder,
            {
                let r = parts.reference(self.0);
                core::iter::once(r.y_d).chain(r.derivatives).collect()
            }
        }
        self.at_order(Values(t))
    }

    /// The order-dependent operations without the order in their type.
    pub(crate) fn order_ops(&self) -> OrderOps {
        struct Ops;
        impl AtOrder for Ops {
            type Output = OrderOps;
            fn at<const N: usize, P>(self, parts: OrderParts<'_, N, P>) -> OrderOps {
                parts.ops
            }
        }
        self.at_order(Ops)
    }

    /// The paper's law's configuration for `preset`, as a run's record
    /// holds it: JSON (the link's n = 2 configuration,
    /// [`bsmc_log::controller_config_json`], or the order-`n` one,
    /// [`bsmc_log::strict_config_json`]) and its `Debug` text.
    pub fn config_record(&self, preset: Preset) -> Result<ConfigRecord, SimError> {
        (self.order_ops().describe)(self, preset)
    }

    /// The scenario's plant as [`crate::run`] starts it, of its kind.
    pub fn any_plant(&self) -> AnyPlant {
        struct Build;
        impl AtOrder for Build {
            type Output = AnyPlant;
            fn at<const N: usize, P>(self, parts: OrderParts<'_, N, P>) -> AnyPlant
            where
                P: Into<AnyPlant>,
            {
                parts.plant().into()
            }
        }
        self.at_order(Build)
    }

    /// The paper's law for `preset` at the plant's order
    /// ([`OrderParts::controller`]).
    pub fn any_controller(&self, preset: Preset) -> Result<AnyController, SimError> {
        struct Build(Preset);
        impl AtOrder for Build {
            type Output = Result<AnyController, SimError>;
            fn at<const N: usize, P>(self, parts: OrderParts<'_, N, P>) -> Self::Output
            where
                Order<N>: SupportedOrder,
                StrictSmc<f64, N, 7>: Into<AnyController>,
            {
                parts.controller(self.0).map(Into::into)
            }
        }
        self.at_order(Build(preset))
    }
}
