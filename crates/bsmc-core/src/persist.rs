//! `serde` for the controllers themselves (feature `serde`).
//!
//! A controller serialises as `{ config, snapshot }`: its configuration and
//! [`StrictSnapshot`], everything it carries between steps. Deserialising
//! builds a controller from the configuration (validated, as by `new`) and
//! restores the snapshot (finite, projected into the bounds), so a restored
//! controller continues bit-identically to the one that was saved. The
//! caches derived from the configuration (discretised matrices, damping
//! scales) are recomputed, not stored.

use serde::de::{Deserialize, Deserializer, Error as _};
use serde::ser::{Serialize, Serializer};

use crate::config::ControllerConfig;
use crate::controller::BacksteppingSmc;
use crate::scalar::Real;
use crate::serde_arrays::Value;
use crate::strict::{Order, StrictConfig, StrictSmc, StrictSnapshot, SupportedOrder};

#[derive(serde::Serialize)]
#[serde(bound(serialize = "C: Serialize, T: Value"))]
struct SavedRef<'a, C, T: Real, const N: usize, const M: usize> {
    config: &'a C,
    snapshot: StrictSnapshot<T, N, M>,
}

#[derive(serde::Deserialize)]
#[serde(bound(deserialize = "C: Deserialize<'de>, T: Value"))]
struct Saved<C, T: Real, const N: usize, const M: usize> {
    config: C,
    snapshot: StrictSnapshot<T, N, M>,
}

impl<T: Value, const N: usize, const M: usize> Serialize for StrictSmc<T, N, M>
where
    Order<N>: SupportedOrder,
{
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        SavedRef {
            config: self.config(),
            snapshot: self.snapshot(),
        }
        .serialize(serializer)
    }
}

impl<'de, T: Value, const N: usize, const M: usize> Deserialize<'de> for StrictSmc<T, N, M>
where
    Order<N>: SupportedOrder,
{
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let saved = Saved::<StrictConfig<T, N, M>, T, N, M>::deserialize(deserializer)?;
        let mut ctl = StrictSmc::new(saved.config).map_err(D::Error::custom)?;
        ctl.restore(&saved.snapshot).map_err(D::Error::custom)?;
        Ok(ctl)
    }
}

impl<T: Value, const M: usize> Serialize for BacksteppingSmc<T, M> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        SavedRef {
            config: self.config(),
            snapshot: self.snapshot(),
        }
        .serialize(serializer)
    }
}

impl<'de, T: Value, const M: usize> Deserialize<'de> for BacksteppingSmc<T, M> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let saved = Saved::<ControllerConfig<T, M>, T, 2, M>::deserialize(deserializer)?;
        let mut ctl = BacksteppingSmc::new(saved.config).map_err(D::Error::custom)?;
        ctl.restore(&saved.snapshot).map_err(D::Error::custom)?;
        Ok(ctl)
    }
}
