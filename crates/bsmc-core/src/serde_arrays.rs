//! `serde` for arrays of const-generic length (feature `serde`).
//!
//! serde implements `Serialize`/`Deserialize` for `[T; 0]` .. `[T; 32]` one
//! length at a time, not for `[T; N]` with a const parameter `N`. These
//! `#[serde(with = ...)]` modules write such an array as a sequence of `N`
//! elements (a tuple in serde's data model, so no allocation and no_std) and
//! read it back, refusing any other length.

use core::fmt;
use core::marker::PhantomData;

use serde::de::{Deserialize, DeserializeOwned, Deserializer, Error, SeqAccess, Visitor};
use serde::ser::{Serialize, SerializeTuple, Serializer};

/// The bound of every serialisable type generic over the scalar `T`
/// (`#[serde(bound = "T: crate::serde_arrays::Value")]`): a [`Real`](crate::Real)
/// that serde can write and read (`f32`, `f64`).
pub trait Value: crate::Real + Serialize + DeserializeOwned {}

impl<T: crate::Real + Serialize + DeserializeOwned> Value for T {}

/// Serialize `[T; N]` as a tuple of `N` elements.
pub(crate) fn serialize<S: Serializer, T: Serialize, const N: usize>(
    array: &[T; N],
    serializer: S,
) -> Result<S::Ok, S::Error> {
    let mut tup = serializer.serialize_tuple(N)?;
    for x in array {
        tup.serialize_element(x)?;
    }
    tup.end()
}

/// Deserialize `[T; N]` from a sequence of exactly `N` elements.
pub(crate) fn deserialize<'de, D: Deserializer<'de>, T: Deserialize<'de>, const N: usize>(
    deserializer: D,
) -> Result<[T; N], D::Error> {
    deserializer.deserialize_tuple(N, ArrayVisitor::<T, N>(PhantomData))
}

struct ArrayVisitor<T, const N: usize>(PhantomData<T>);

impl<'de, T: Deserialize<'de>, const N: usize> Visitor<'de> for ArrayVisitor<T, N> {
    type Value = [T; N];

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "an array of {N} elements")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[T; N], A::Error> {
        let mut err = None;
        let slots: [Option<T>; N] = core::array::from_fn(|i| {
            if err.is_some() {
                return None;
            }
            match seq.next_element() {
                Ok(Some(x)) => Some(x),
                Ok(None) => {
                    err = Some(A::Error::invalid_length(i, &self));
                    None
                }
                Err(e) => {
                    err = Some(e);
                    None
                }
            }
        });
        if let Some(e) = err {
            return Err(e);
        }
        if seq.next_element::<serde::de::IgnoredAny>()?.is_some() {
            return Err(A::Error::invalid_length(N + 1, &self));
        }
        // No error above means every slot holds its element.
        #[allow(clippy::unreachable)]
        Ok(slots.map(|x| match x {
            Some(v) => v,
            None => unreachable!("every slot was filled"),
        }))
    }
}

/// `[[T; P]; M]` with both lengths const-generic: a tuple of `M` tuples of `P`.
pub(crate) mod nested {
    use super::*;

    struct Row<'a, T, const P: usize>(&'a [T; P]);

    impl<T: Serialize, const P: usize> Serialize for Row<'_, T, P> {
        fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            super::serialize(self.0, s)
        }
    }

    struct RowOwned<T, const P: usize>([T; P]);

    impl<'de, T: Deserialize<'de>, const P: usize> Deserialize<'de> for RowOwned<T, P> {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            super::deserialize(d).map(RowOwned)
        }
    }

    /// Serialize `[[T; P]; M]`.
    pub(crate) fn serialize<S: Serializer, T: Serialize, const P: usize, const M: usize>(
        array: &[[T; P]; M],
        serializer: S,
    ) -> Result<S::Ok, S::Error> {
        let mut tup = serializer.serialize_tuple(M)?;
        for row in array {
            tup.serialize_element(&Row(row))?;
        }
        tup.end()
    }

    /// Deserialize `[[T; P]; M]`.
    pub(crate) fn deserialize<
        'de,
        D: Deserializer<'de>,
        T: Deserialize<'de>,
        const P: usize,
        const M: usize,
    >(
        deserializer: D,
    ) -> Result<[[T; P]; M], D::Error> {
        let rows: [RowOwned<T, P>; M] = super::deserialize(deserializer)?;
        Ok(rows.map(|r| r.0))
    }
}
