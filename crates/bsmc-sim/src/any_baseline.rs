//! The baselines at an order chosen at run time ([`AnyPid`],
//! [`AnyLadrc`]): `bsmc_core::Pid` and `bsmc_core::Ladrc` of order 1 to 4
//! for a loop written elsewhere (the Python `bsmc.Pid` and `bsmc.Ladrc`),
//! the one place their order is matched.

use bsmc_core::{Ladrc, LadrcConfig, Pid, PidConfig, ReferenceN, StepInput, StepOutput};

use crate::error::SimError;

/// One controller of each supported order, 1 to 4.
#[derive(Clone, Debug)]
pub enum AnyOrder<C1, C2, C3, C4> {
    /// Order 1.
    O1(C1),
    /// Order 2.
    O2(C2),
    /// Order 3.
    O3(C3),
    /// Order 4.
    O4(C4),
}

/// A PID of order 1 to 4 (the order of the reference it takes).
pub type AnyPid = AnyOrder<Pid<f64, 1>, Pid<f64, 2>, Pid<f64, 3>, Pid<f64, 4>>;

/// A linear ADRC of order 1 to 4.
pub type AnyLadrc = AnyOrder<Ladrc<f64, 1>, Ladrc<f64, 2>, Ladrc<f64, 3>, Ladrc<f64, 4>>;

/// `$body` with `$c` bound to the controller of whichever order.
macro_rules! each {
    ($any:expr, $c:ident => $body:expr) => {
        match $any {
            AnyOrder::O1($c) => $body,
            AnyOrder::O2($c) => $body,
            AnyOrder::O3($c) => $body,
            AnyOrder::O4($c) => $body,
        }
    };
}

fn order_error(order: usize) -> SimError {
    SimError::Config {
        field: "order".into(),
        message: format!("order {order}: 1 to 4"),
    }
}

/// The reference of order `N` from `y_d` and the derivatives given (none:
/// a set point; else exactly `N`).
fn reference<const N: usize>(
    y_d: f64,
    derivatives: &[f64],
) -> Result<ReferenceN<f64, N>, SimError> {
    let mut r = ReferenceN::constant(y_d);
    match derivatives.len() {
        0 => {}
        n if n == N => r.derivatives.copy_from_slice(derivatives),
        n => {
            return Err(SimError::Config {
                field: "derivatives".into(),
                message: format!(
                    "an order-{N} baseline takes y_d and either none or all {N} of its \
                     derivatives, got {n}"
                ),
            })
        }
    }
    Ok(r)
}

/// Builds the order-`order` variant with `new`, generic over the order.
macro_rules! build {
    ($order:expr, $new:path, $cfg:expr) => {
        match $order {
            1 => AnyOrder::O1($new($cfg)?),
            2 => AnyOrder::O2($new($cfg)?),
            3 => AnyOrder::O3($new($cfg)?),
            4 => AnyOrder::O4($new($cfg)?),
            n => return Err(order_error(n)),
        }
    };
}

impl AnyPid {
    /// The PID of `cfg` for a plant of order `order` (1 to 4).
    pub fn new(order: usize, cfg: PidConfig<f64>) -> Result<Self, SimError> {
        Ok(build!(order, Pid::new, cfg))
    }

    /// The integral term (V).
    pub fn integral(&self) -> f64 {
        each!(self, c => c.integral())
    }
}

impl AnyLadrc {
    /// The linear ADRC of `cfg` of order `order` (1 to 4).
    pub fn new(order: usize, cfg: LadrcConfig<f64>) -> Result<Self, SimError> {
        Ok(build!(order, Ladrc::new, cfg))
    }

    /// The observer's estimates `z_1 .. z_(n+1)`: the angle, its first
    /// `n - 1` derivatives and the total disturbance.
    pub fn estimates(&self) -> Vec<f64> {
        let order = self.order();
        let z = each!(self, c => c.estimates());
        z.iter().take(order + 1).copied().collect()
    }
}

/// What both baselines do at any order.
macro_rules! common {
    ($t:ty) => {
        impl $t {
            /// Its order `n`.
            pub fn order(&self) -> usize {
                match self {
                    AnyOrder::O1(_) => 1,
                    AnyOrder::O2(_) => 2,
                    AnyOrder::O3(_) => 3,
                    AnyOrder::O4(_) => 4,
                }
            }

            /// Back to the state before the first step.
            pub fn reset(&mut self) {
                each!(self, c => c.reset())
            }

            /// One step: `y_d` and none (a set point) or all `n` of its
            /// derivatives; another count is a [`SimError::Config`] naming
            /// `derivatives`.
            pub fn step(
                &mut self,
                y: f64,
                y_d: f64,
                derivatives: &[f64],
                input: StepInput<f64>,
            ) -> Result<StepOutput<f64>, SimError> {
                Ok(each!(self, c => c.step_with(y, reference(y_d, derivatives)?, input)))
            }
        }
    };
}

common!(AnyPid);
common!(AnyLadrc);
