//! The record fields' scalar types: `double` (written as `null` in JSON
//! when not finite), `bool` and proto3 `optional double`, with the log
//! writer's fast path for a `double`.

use prost::bytes::{Buf, BufMut};
use prost::encoding::{self as pe, DecodeContext, WireType};
use prost::DecodeError;
use prost_types::field_descriptor_proto::Type;
use prost_types::FieldDescriptorProto;
use serde_json::{json, Value};

use super::{scalar_field, FieldType, ProtoMessage, NULL_WHEN};

/// The schema of a number that is written as `null` when not finite.
fn nullable_number(description: &str) -> Value {
    let description = if description.contains("null") {
        description.to_string()
    } else {
        format!("{description} {NULL_WHEN}")
    };
    json!({ "type": ["number", "null"], "description": description })
}

/// The protobuf methods of a proto3 scalar: prost's `$codec`, the field
/// left out when `$present` (of the value `$v`) is false.
macro_rules! proto_scalar {
    ($codec:ident, $ty:expr, |$v:ident| $present:expr) => {
        fn proto_encode(&self, tag: u32, buf: &mut impl BufMut) {
            let $v = self;
            if $present {
                pe::$codec::encode(tag, self, buf);
            }
        }
        proto_scalar!(@rest $codec, $ty, |$v| $present);
    };
    (@rest $codec:ident, $ty:expr, |$v:ident| $present:expr) => {
        fn proto_len(&self, tag: u32) -> usize {
            let $v = self;
            if $present {
                pe::$codec::encoded_len(tag, self)
            } else {
                0
            }
        }
        fn proto_merge(
            &mut self,
            wire_type: WireType,
            buf: &mut impl Buf,
            ctx: DecodeContext,
        ) -> Result<(), DecodeError> {
            pe::$codec::merge(wire_type, self, buf, ctx)
        }
        fn proto_field(name: &str, number: i32, _: &mut Vec<ProtoMessage>) -> FieldDescriptorProto {
            scalar_field(name, number, $ty)
        }
    };
}

/// A `double` field: its key and the 8 bytes, as prost writes them, with
/// the key of a field below 16 written as its one byte (prost's general
/// varint was a fifth of the log writer's instructions: one call a field).
#[inline]
fn put_double(tag: u32, v: f64, buf: &mut impl BufMut) {
    if tag < 16 {
        // key and value as one slice: one capacity check, one copy
        let mut field = [0u8; 9];
        field[0] = ((tag << 3) | WireType::SixtyFourBit as u32) as u8;
        field[1..].copy_from_slice(&v.to_le_bytes());
        buf.put_slice(&field);
    } else {
        pe::encode_key(tag, WireType::SixtyFourBit, buf);
        buf.put_f64_le(v);
    }
}

impl FieldType for f64 {
    fn field_schema(description: &str) -> Value {
        nullable_number(description)
    }
    // `+0.0` is the proto3 default; `-0.0` is written, so its sign survives
    proto_scalar!(@rest double, Type::Double, |v| v.to_bits() != 0);
    fn proto_encode(&self, tag: u32, buf: &mut impl BufMut) {
        if self.to_bits() != 0 {
            put_double(tag, *self, buf);
        }
    }
}

impl FieldType for bool {
    fn field_schema(description: &str) -> Value {
        json!({ "type": "boolean", "description": description })
    }
    proto_scalar!(bool, Type::Bool, |v| *v);
}

/// A proto3 `optional double`: present (even `+0.0`) exactly when `Some`.
impl FieldType for Option<f64> {
    const REQUIRED: bool = false;
    fn field_schema(description: &str) -> Value {
        nullable_number(description)
    }
    fn skip(&self) -> bool {
        self.is_none()
    }
    fn proto_encode(&self, tag: u32, buf: &mut impl BufMut) {
        if let Some(v) = self {
            put_double(tag, *v, buf);
        }
    }
    fn proto_len(&self, tag: u32) -> usize {
        self.as_ref().map_or(0, |v| pe::double::encoded_len(tag, v))
    }
    fn proto_merge(
        &mut self,
        wire_type: WireType,
        buf: &mut impl Buf,
        ctx: DecodeContext,
    ) -> Result<(), DecodeError> {
        pe::double::merge(wire_type, self.get_or_insert(0.0), buf, ctx)
    }
    fn proto_field(name: &str, number: i32, _: &mut Vec<ProtoMessage>) -> FieldDescriptorProto {
        FieldDescriptorProto {
            proto3_optional: Some(true),
            ..scalar_field(name, number, Type::Double)
        }
    }
}
