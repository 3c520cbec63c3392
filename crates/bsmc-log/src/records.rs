//! The records written per control step, one channel (topic) per kind, and
//! their JSON Schemas. A record carries no time: its message's log time is
//! the control-instant time and its sequence number the step index.
//!
//! Each struct is declared once, through the `record!` macro: the same field
//! list gives both encodings and both schemas, so no schema can drift from
//! what is written:
//! - **protobuf** (the default, [`Encoding::Protobuf`](crate::Encoding)):
//!   the struct is a [`prost::Message`], its fields numbered 1, 2, .. in
//!   declaration order (a field is only ever added at the end), `f64` as
//!   `double`, `bool` as `bool`, `Option<f64>` as proto3 `optional double`
//!   (absent when `None`), a nested record as a message. The schema is a
//!   `google.protobuf.FileDescriptorSet` (package `bsmc`, message
//!   `bsmc.Control`, ...) whose source info carries each doc comment.
//!   A double holds NaN and infinities as they are.
//! - **JSON** ([`Encoding::Json`](crate::Encoding)): serde, with a JSON
//!   Schema whose `description`s are the doc comments.
//!
//! In JSON, every `f64` field admits `null` (`"type": ["number", "null"]`):
//! a NaN or infinite value is written as `null`, and the schema says so. Which fields
//! can be null in practice: the measurement `y` (a dropout or a failed
//! reading), the reference and the plant's truth (a diverging or broken
//! plant); the [`ControlRecord`] and [`EstimatesRecord`] built from the
//! core's step are always finite (a step with a non-finite intermediate is
//! rejected and returns finite values), so `null` there means the caller set
//! a non-finite value itself.

use prost::bytes::{Buf, BufMut};
use prost::encoding::{self as pe, DecodeContext, WireType};
use prost::DecodeError;
use prost_types::field_descriptor_proto::{Label, Type};
use prost_types::source_code_info::Location;
use prost_types::{
    DescriptorProto, FieldDescriptorProto, FileDescriptorProto, FileDescriptorSet,
    OneofDescriptorProto, SourceCodeInfo,
};
use serde::Serialize;
use serde_json::{json, Map, Value};

mod from_core;
mod kinds;
mod scalars;
pub(crate) use kinds::append_record;
pub use kinds::{AnyRecord, Kind, StepRecords};

/// The protobuf package of every record message.
pub const PROTO_PACKAGE: &str = "bsmc";

/// One message of a channel's protobuf schema, with its documentation.
#[derive(Debug)]
pub struct ProtoMessage {
    /// The message's descriptor.
    pub descriptor: DescriptorProto,
    /// The message's doc comment.
    pub doc: String,
    /// Each field's doc comment, in field order.
    pub field_docs: Vec<String>,
}

/// A field type the schema generator knows.
pub trait FieldType {
    /// Whether the field is listed in its object's `required`.
    const REQUIRED: bool = true;
    /// The JSON Schema of a field of this type.
    fn field_schema(description: &str) -> Value;
    /// `true` when the value is left out of the message (only absent options).
    fn skip(&self) -> bool {
        false
    }
    /// Protobuf: writes the field as number `tag`. A proto3 default (`+0.0`,
    /// `false`) is left out, as proto3 does (its reader gives the default
    /// back; `-0.0` is written, so the sign survives); an absent option too.
    fn proto_encode(&self, tag: u32, buf: &mut impl BufMut);
    /// The bytes [`FieldType::proto_encode`] writes.
    fn proto_len(&self, tag: u32) -> usize;
    /// Protobuf: reads one occurrence of the field into `self`.
    fn proto_merge(
        &mut self,
        wire_type: WireType,
        buf: &mut impl Buf,
        ctx: DecodeContext,
    ) -> Result<(), DecodeError>;
    /// The field's descriptor (number `number`); a nested message adds its
    /// own description to `messages` (once).
    fn proto_field(
        name: &str,
        number: i32,
        messages: &mut Vec<ProtoMessage>,
    ) -> FieldDescriptorProto;
}

fn scalar_field(name: &str, number: i32, ty: Type) -> FieldDescriptorProto {
    FieldDescriptorProto {
        name: Some(name.to_string()),
        number: Some(number),
        label: Some(Label::Optional as i32),
        r#type: Some(ty as i32),
        json_name: Some(name.to_string()),
        ..Default::default()
    }
}

/// What the description of a number field adds: when it is `null`.
pub const NULL_WHEN: &str = "null when the value is not finite (NaN or infinite).";

/// The protobuf message name of a record struct: `ControlRecord` -> `Control`.
fn message_name(rust_name: &str) -> &str {
    rust_name.strip_suffix("Record").unwrap_or(rust_name)
}

/// A message's descriptor from its fields; an optional field gets its
/// synthetic oneof (`_name`), as protoc gives a proto3 `optional`.
fn message_descriptor(name: &str, mut fields: Vec<FieldDescriptorProto>) -> DescriptorProto {
    let mut oneofs = Vec::new();
    for f in &mut fields {
        if f.proto3_optional == Some(true) {
            f.oneof_index = Some(oneofs.len() as i32);
            oneofs.push(OneofDescriptorProto {
                name: Some(format!("_{}", f.name())),
                ..Default::default()
            });
        }
    }
    DescriptorProto {
        name: Some(name.to_string()),
        field: fields,
        oneof_decl: oneofs,
        ..Default::default()
    }
}

/// The `FileDescriptorSet` of a channel: one file `bsmc/<name>.proto` in
/// package [`PROTO_PACKAGE`] with `messages` (the channel's own first), each
/// message's and field's doc comment in its source info.
fn file_descriptor_set(file: &str, messages: Vec<ProtoMessage>) -> FileDescriptorSet {
    let mut locations = Vec::new();
    let mut message_type = Vec::new();
    for (i, m) in messages.into_iter().enumerate() {
        // paths: 4 = FileDescriptorProto.message_type, 2 = DescriptorProto.field
        let comment = |path: Vec<i32>, text: &str| Location {
            path,
            span: vec![0, 0, 0],
            leading_comments: Some(format!(" {text}\n")),
            ..Default::default()
        };
        locations.push(comment(vec![4, i as i32], &m.doc));
        for (j, d) in m.field_docs.iter().enumerate() {
            locations.push(comment(vec![4, i as i32, 2, j as i32], d));
        }
        message_type.push(m.descriptor);
    }
    FileDescriptorSet {
        file: vec![FileDescriptorProto {
            name: Some(format!("{PROTO_PACKAGE}/{file}.proto")),
            package: Some(PROTO_PACKAGE.to_string()),
            message_type,
            source_code_info: Some(SourceCodeInfo {
                location: locations,
            }),
            syntax: Some("proto3".to_string()),
            ..Default::default()
        }],
    }
}

fn description(doc: &str) -> String {
    doc.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join(" ")
}

fn object_schema(title: &str, description_text: &str, fields: &[(&str, Value, bool)]) -> Value {
    let mut properties = Map::new();
    let mut required = Vec::new();
    for (name, schema, req) in fields {
        properties.insert((*name).to_string(), schema.clone());
        if *req {
            required.push(Value::String((*name).to_string()));
        }
    }
    json!({
        "type": "object",
        "title": title,
        "description": description_text,
        "properties": properties,
        "required": required,
        "additionalProperties": false,
    })
}

macro_rules! record {
    (
        $(#[doc = $sdoc:literal])*
        $name:ident {
            $( $(#[doc = $fdoc:literal])+ $field:ident : $ty:ty ),* $(,)?
        }
    ) => {
        $(#[doc = $sdoc])*
        #[derive(Clone, Copy, Debug, PartialEq, Default, Serialize)]
        pub struct $name {
            $(
                $(#[doc = $fdoc])+
                #[serde(skip_serializing_if = "FieldType::skip")]
                pub $field: $ty,
            )*
        }

        impl FieldType for $name {
            fn proto_encode(&self, tag: u32, buf: &mut impl BufMut) {
                let len = prost::Message::encoded_len(self);
                if tag < 16 && len < 128 {
                    // key and length as their one byte each (prost's
                    // general varints: two calls per nested message)
                    buf.put_slice(&[((tag << 3) | WireType::LengthDelimited as u32) as u8, len as u8]);
                    prost::Message::encode_raw(self, buf);
                } else {
                    pe::message::encode(tag, self, buf);
                }
            }
            fn proto_len(&self, tag: u32) -> usize {
                pe::message::encoded_len(tag, self)
            }
            fn proto_merge(
                &mut self,
                wire_type: WireType,
                buf: &mut impl Buf,
                ctx: DecodeContext,
            ) -> Result<(), DecodeError> {
                pe::message::merge(wire_type, self, buf, ctx)
            }
            fn proto_field(
                field: &str,
                number: i32,
                messages: &mut Vec<ProtoMessage>,
            ) -> FieldDescriptorProto {
                Self::proto_messages(messages);
                FieldDescriptorProto {
                    type_name: Some(format!(
                        ".{PROTO_PACKAGE}.{}",
                        message_name(stringify!($name))
                    )),
                    ..scalar_field(field, number, Type::Message)
                }
            }
            fn field_schema(description_text: &str) -> Value {
                object_schema(
                    stringify!($name),
                    description_text,
                    &[$(
                        (
                            stringify!($field),
                            <$ty as FieldType>::field_schema(&description(concat!($($fdoc, "\n"),+))),
                            <$ty as FieldType>::REQUIRED,
                        )
                    ),*],
                )
            }
        }

        impl $name {
            /// The doc comment of this type, used as its schema description.
            pub fn doc() -> String {
                description(concat!($($sdoc, "\n"),*))
            }

            /// This message's protobuf description, and those of the
            /// messages it nests (each once), appended to `messages`.
            pub fn proto_messages(messages: &mut Vec<ProtoMessage>) {
                let name = message_name(stringify!($name));
                if messages.iter().any(|m| m.descriptor.name() == name) {
                    return;
                }
                let at = messages.len();
                messages.push(ProtoMessage {
                    descriptor: DescriptorProto::default(),
                    doc: Self::doc(),
                    field_docs: vec![$(description(concat!($($fdoc, "\n"),+))),*],
                });
                let mut number = 0;
                let fields = vec![$({
                    number += 1;
                    <$ty as FieldType>::proto_field(stringify!($field), number, messages)
                }),*];
                messages[at].descriptor = message_descriptor(name, fields);
            }
        }

        /// The protobuf encoding: fields numbered from 1 in declaration order.
        impl prost::Message for $name {
            fn encode_raw(&self, buf: &mut impl BufMut) {
                let mut tag = 0u32;
                $(
                    tag += 1;
                    FieldType::proto_encode(&self.$field, tag, buf);
                )*
                let _ = tag;
            }

            fn merge_field(
                &mut self,
                tag: u32,
                wire_type: WireType,
                buf: &mut impl Buf,
                ctx: DecodeContext,
            ) -> Result<(), DecodeError> {
                let mut number = 0u32;
                $(
                    number += 1;
                    if tag == number {
                        return FieldType::proto_merge(&mut self.$field, wire_type, buf, ctx);
                    }
                )*
                let _ = number;
                pe::skip_field(wire_type, tag, buf, ctx)
            }

            fn encoded_len(&self) -> usize {
                let mut tag = 0u32;
                let mut len = 0;
                $(
                    tag += 1;
                    len += FieldType::proto_len(&self.$field, tag);
                )*
                let _ = tag;
                len
            }

            fn clear(&mut self) {
                *self = Self::default();
            }
        }
    };
}

/// The stable topic names (one channel per kind of record).
pub mod topics {
    /// [`ReferenceRecord`](super::ReferenceRecord): `y_d` and its derivatives.
    pub const REFERENCE: &str = "/bsmc/reference";
    /// [`MeasurementRecord`](super::MeasurementRecord): the measured angle `y`.
    pub const MEASUREMENT: &str = "/bsmc/measurement";
    /// [`ControlRecord`](super::ControlRecord): the voltage, its term breakdown, surfaces and faults.
    pub const CONTROL: &str = "/bsmc/control";
    /// [`EstimatesRecord`](super::EstimatesRecord): observer, FWNN, deadzone and friction estimates.
    pub const ESTIMATES: &str = "/bsmc/estimates";
    /// [`PlantRecord`](super::PlantRecord): the plant's truth (simulator or test rig).
    pub const PLANT: &str = "/bsmc/plant";
}

/// A record with its own channel.
pub trait Record:
    Serialize + FieldType + prost::Message + Default + Copy + Into<AnyRecord>
{
    /// Which kind (channel) it is.
    const KIND: Kind;
    /// The schema's name (`bsmc.Control`, ...): the JSON Schema's title and
    /// the protobuf message's full name.
    const SCHEMA_NAME: &'static str;
    /// The full JSON Schema document of the channel.
    fn json_schema() -> Value;
    /// The channel's protobuf schema: the file `bsmc/<kind>.proto` with the
    /// message [`Record::SCHEMA_NAME`] and the messages it nests.
    fn protobuf_schema() -> FileDescriptorSet;
}

macro_rules! top_level {
    ($name:ident, $kind:ident, $schema:literal) => {
        impl Record for $name {
            const KIND: Kind = Kind::$kind;
            const SCHEMA_NAME: &'static str = $schema;
            fn json_schema() -> Value {
                let mut v = <$name as FieldType>::field_schema(&$name::doc());
                if let Value::Object(m) = &mut v {
                    m.insert(
                        "$schema".into(),
                        "https://json-schema.org/draft/2020-12/schema".into(),
                    );
                    m.insert("title".into(), $schema.into());
                }
                v
            }
            fn protobuf_schema() -> FileDescriptorSet {
                let mut messages = Vec::new();
                $name::proto_messages(&mut messages);
                let file = message_name(stringify!($name)).to_ascii_lowercase();
                file_descriptor_set(&file, messages)
            }
        }
    };
}

record! {
    /// The reference at one control instant.
    ReferenceRecord {
        /// Reference angle y_d (rad).
        y_d: f64,
        /// Reference velocity y_d' (rad/s).
        y_d_dot: f64,
        /// Reference acceleration y_d'' (rad/s^2).
        y_d_ddot: f64,
    }
}

record! {
    /// The measurement the controller was given at one control instant.
    MeasurementRecord {
        /// Measured angle y (rad); NaN or infinite if the reading was not finite.
        y: f64,
    }
}

record! {
    /// Each term's share of the voltage before saturation (V); they add up to v_unsaturated.
    TermsRecord {
        /// Backstepping part of V_d (V).
        backstepping: f64,
        /// Sliding-mode terms over b_u_hat (V).
        sliding_mode: f64,
        /// Channel-2 FWNN compensation (V).
        fwnn: f64,
        /// Friction compensation b_hat F_f_hat / b_u_hat (V).
        friction: f64,
        /// Deadzone inverse V - V_d (V).
        deadzone: f64,
    }
}

record! {
    /// Fault flags of one step.
    FaultsRecord {
        /// The measurement or the reference was not finite: the step was rejected.
        non_finite_input: bool,
        /// A non-finite intermediate: the step was rejected.
        numerical: bool,
        /// The voltage was clipped to [-V_max, V_max].
        saturated: bool,
        /// non_finite_input or numerical: the fault voltage was returned and the state left unchanged.
        rejected: bool,
        /// The step was given the sample's time and the period since the last one was off dt by more than 25 %.
        timing: bool,
    }
}

record! {
    /// What the controller's step returned at one control instant.
    ControlRecord {
        /// Applied (saturated) drive voltage V (V).
        voltage: f64,
        /// Desired deadzone output V_d = a_d / b_u_hat (V).
        v_desired: f64,
        /// Voltage before saturation (V).
        v_unsaturated: f64,
        /// Per-term breakdown of the voltage (V).
        terms: TermsRecord,
        /// Tracking error w1 = y - y_d (rad).
        w1: f64,
        /// Second error surface w2 = x2_hat - lam1 (rad/s).
        w2: f64,
        /// Sliding surface s = gamma1 w1 + w2 (order n: gamma1 w1 + .. + gamma_(n-1) w_(n-1) + w_n).
        s: f64,
        /// Error surface w3 = x3_hat - lam2 of an order-n controller (n >= 3; absent otherwise).
        w3: Option<f64>,
        /// Error surface w4 = x4_hat - lam3 of an order-n controller (n >= 4; absent otherwise).
        w4: Option<f64>,
        /// Estimated friction torque F_f_hat (Nm).
        friction_hat: f64,
        /// Fault flags.
        faults: FaultsRecord,
    }
}

record! {
    /// Deadzone estimates.
    DeadzoneRecord {
        /// Right slope estimate mr_hat.
        mr: f64,
        /// Left slope estimate ml_hat.
        ml: f64,
        /// Right breakpoint term estimate dmr_hat (V).
        dmr: f64,
        /// Left breakpoint term estimate dml_hat (V).
        dml: f64,
    }
}

record! {
    /// Friction-observer estimates.
    FrictionRecord {
        /// Bristle stiffness estimate sigma0_hat.
        sigma0: f64,
        /// sigma3_hat.
        sigma3: f64,
        /// sigma4_hat.
        sigma4: f64,
        /// alpha_hat.
        alpha: f64,
        /// Bristle deflection estimate z_hat (rad).
        z: f64,
    }
}

record! {
    /// The controller's estimates after one step.
    EstimatesRecord {
        /// Observer angle x1_hat (rad).
        x1_hat: f64,
        /// Observer velocity x2_hat (rad/s).
        x2_hat: f64,
        /// Observer state x3_hat of an order-n controller, in its coordinates (n >= 3; absent otherwise).
        x3_hat: Option<f64>,
        /// Observer state x4_hat of an order-n controller, in its coordinates (n >= 4; absent otherwise).
        x4_hat: Option<f64>,
        /// Norm of the channel-1 FWNN weights ||theta1|| (absent when the source does not record it).
        theta1_norm: Option<f64>,
        /// Norm of the channel-2 FWNN weights ||theta2||.
        theta2_norm: f64,
        /// Norm of the channel-3 FWNN weights ||theta3|| of an order-3 controller (absent otherwise).
        theta3_norm: Option<f64>,
        /// Norm of the channel-4 FWNN weights ||theta4|| of an order-4 controller (absent otherwise).
        theta4_norm: Option<f64>,
        /// Deadzone estimates.
        deadzone: DeadzoneRecord,
        /// Friction-observer estimates.
        friction: FrictionRecord,
    }
}

record! {
    /// The plant's truth at one control instant (a simulator or an instrumented rig fills it).
    PlantRecord {
        /// True angle q (rad).
        q: f64,
        /// True velocity v (rad/s).
        v: f64,
        /// True bristle deflection z (rad).
        z: f64,
        /// True friction torque F_f (Nm).
        friction: f64,
        /// Deadzone output D(V) of the applied voltage (V).
        d_v: f64,
        /// Disturbance voltage added at the drive (V).
        v_dist: f64,
        /// True armature current i (A) of a plant with armature dynamics (absent otherwise).
        current: Option<f64>,
        /// True drive angle q2 (rad) of an elastic joint (absent otherwise).
        q_drive: Option<f64>,
        /// True drive velocity q2' (rad/s) of an elastic joint (absent otherwise).
        v_drive: Option<f64>,
    }
}

top_level!(ReferenceRecord, Reference, "bsmc.Reference");
top_level!(MeasurementRecord, Measurement, "bsmc.Measurement");
top_level!(ControlRecord, Control, "bsmc.Control");
top_level!(EstimatesRecord, Estimates, "bsmc.Estimates");
top_level!(PlantRecord, Plant, "bsmc.Plant");

#[cfg(test)]
mod tests {
    use super::*;

    /// Every key a message has is a schema property, and every required
    /// property is a key, recursively.
    fn check(schema: &Value, message: &Value, path: &str) {
        let props = schema["properties"].as_object().expect("properties");
        let msg = message.as_object().expect("object message");
        for (k, v) in msg {
            let p = props
                .get(k)
                .unwrap_or_else(|| panic!("{path}.{k} not in the schema"));
            if p["type"] == json!(["number", "null"]) {
                assert!(v.is_number() || v.is_null(), "{path}.{k}");
            } else {
                match p["type"].as_str() {
                    Some("object") => check(p, v, &format!("{path}.{k}")),
                    Some("boolean") => assert!(v.is_boolean(), "{path}.{k}"),
                    other => panic!("{path}.{k}: type {other:?}"),
                }
            }
            assert!(
                p["description"].as_str().is_some_and(|d| !d.is_empty()),
                "{path}.{k} has no description"
            );
        }
        for r in schema["required"].as_array().expect("required") {
            assert!(
                msg.contains_key(r.as_str().unwrap_or_default()),
                "{path}: {r} missing"
            );
        }
    }

    fn round<R: Record + Default>() {
        let schema = R::json_schema();
        assert_eq!(schema["title"], R::SCHEMA_NAME);
        assert_eq!(R::KIND.schema_name(), R::SCHEMA_NAME);
        let msg = serde_json::to_value(R::default()).expect("serialize");
        check(&schema, &msg, R::KIND.topic());
    }

    /// Every protobuf field number, pinned: a field is only ever added at
    /// the end of its record (README, "Topics"), so reordering or removing
    /// one fails here.
    #[test]
    fn protobuf_field_numbers_are_stable() {
        let want: [(&str, &[&str]); 9] = [
            ("Reference", &["y_d", "y_d_dot", "y_d_ddot"]),
            ("Measurement", &["y"]),
            (
                "Control",
                &[
                    "voltage",
                    "v_desired",
                    "v_unsaturated",
                    "terms",
                    "w1",
                    "w2",
                    "s",
                    "w3",
                    "w4",
                    "friction_hat",
                    "faults",
                ],
            ),
            (
                "Terms",
                &[
                    "backstepping",
                    "sliding_mode",
                    "fwnn",
                    "friction",
                    "deadzone",
                ],
            ),
            (
                "Faults",
                &[
                    "non_finite_input",
                    "numerical",
                    "saturated",
                    "rejected",
                    "timing",
                ],
            ),
            (
                "Estimates",
                &[
                    "x1_hat",
                    "x2_hat",
                    "x3_hat",
                    "x4_hat",
                    "theta1_norm",
                    "theta2_norm",
                    "theta3_norm",
                    "theta4_norm",
                    "deadzone",
                    "friction",
                ],
            ),
            ("Deadzone", &["mr", "ml", "dmr", "dml"]),
            ("Friction", &["sigma0", "sigma3", "sigma4", "alpha", "z"]),
            (
                "Plant",
                &[
                    "q", "v", "z", "friction", "d_v", "v_dist", "current", "q_drive", "v_drive",
                ],
            ),
        ];
        let mut messages = Vec::new();
        for kind in Kind::ALL {
            messages.extend(kind.protobuf_schema().file[0].message_type.clone());
        }
        for (name, fields) in want {
            let m = messages
                .iter()
                .find(|m| m.name() == name)
                .unwrap_or_else(|| panic!("{name}"));
            let got: Vec<(String, i32)> = m
                .field
                .iter()
                .map(|f| (f.name().to_string(), f.number()))
                .collect();
            let want: Vec<(String, i32)> = fields
                .iter()
                .zip(1..)
                .map(|(f, n)| (f.to_string(), n))
                .collect();
            assert_eq!(got, want, "{name}");
        }
        // the optional ones are proto3 optional, each with its synthetic oneof
        let control = messages.iter().find(|m| m.name() == "Control").unwrap();
        let w3 = control.field.iter().find(|f| f.name() == "w3").unwrap();
        assert_eq!(w3.proto3_optional, Some(true));
        assert_eq!(control.oneof_decl[w3.oneof_index() as usize].name(), "_w3");
        assert_eq!(
            control
                .field
                .iter()
                .find(|f| f.name() == "terms")
                .unwrap()
                .type_name(),
            ".bsmc.Terms"
        );
    }

    /// The wire encoding's edge cases: `-0.0` is written (only `+0.0` is a
    /// proto3 default), an optional `Some(0.0)` is present, NaN and
    /// infinities survive, and a field a newer writer added is skipped.
    #[test]
    fn protobuf_round_trips_signs_presence_and_unknown_fields() {
        use prost::Message;
        let r = ControlRecord {
            voltage: -0.0,
            v_desired: f64::NAN,
            v_unsaturated: f64::NEG_INFINITY,
            w3: Some(0.0),
            w4: None,
            terms: TermsRecord {
                fwnn: 1.5,
                ..Default::default()
            },
            faults: FaultsRecord {
                saturated: true,
                ..Default::default()
            },
            ..Default::default()
        };
        let bytes = r.encode_to_vec();
        assert_eq!(bytes.len(), r.encoded_len());
        let back = ControlRecord::decode(bytes.as_slice()).expect("decode");
        assert!(back.voltage == 0.0 && back.voltage.is_sign_negative());
        assert!(back.v_desired.is_nan());
        assert_eq!(back.v_unsaturated, f64::NEG_INFINITY);
        assert_eq!((back.w3, back.w4), (Some(0.0), None));
        assert_eq!(back.terms.fwnn, 1.5);
        assert!(back.faults.saturated && !back.faults.numerical);
        // +0.0 and false are left out: a default record is empty
        assert!(ControlRecord::default().encode_to_vec().len() < 6);
        assert!(MeasurementRecord { y: 0.0 }.encode_to_vec().is_empty());
        // field 99 (double) and field 98 (bytes) from a newer writer: skipped
        let mut newer = bytes.clone();
        pe::double::encode(99, &7.0, &mut newer);
        pe::bytes::encode(98, &vec![1u8, 2, 3], &mut newer);
        let back2 = ControlRecord::decode(newer.as_slice()).expect("decode");
        assert_eq!(back2.encode_to_vec(), bytes);
    }

    #[test]
    fn schemas_match_messages() {
        round::<ReferenceRecord>();
        round::<MeasurementRecord>();
        round::<ControlRecord>();
        round::<EstimatesRecord>();
        round::<PlantRecord>();
        let full = EstimatesRecord {
            theta1_norm: Some(1.0),
            ..Default::default()
        };
        check(
            &EstimatesRecord::json_schema(),
            &serde_json::to_value(full).expect("serialize"),
            "estimates",
        );
    }

    #[test]
    fn absent_theta1_is_left_out_and_optional() {
        let v = serde_json::to_value(EstimatesRecord::default()).expect("serialize");
        assert!(v.get("theta1_norm").is_none());
        let req = EstimatesRecord::json_schema()["required"].clone();
        assert!(!req
            .as_array()
            .expect("array")
            .contains(&"theta1_norm".into()));
    }

    #[test]
    fn descriptions_come_from_the_doc_comments() {
        let s = ControlRecord::json_schema();
        assert_eq!(
            s["properties"]["voltage"]["description"],
            format!("Applied (saturated) drive voltage V (V). {NULL_WHEN}")
        );
        assert_eq!(
            s["properties"]["terms"]["properties"]["fwnn"]["description"],
            format!("Channel-2 FWNN compensation (V). {NULL_WHEN}")
        );
        assert_eq!(
            s["description"],
            "What the controller's step returned at one control instant."
        );
    }

    #[test]
    fn non_finite_values_are_written_as_null() {
        let m = MeasurementRecord::new(f64::NAN);
        assert_eq!(
            serde_json::to_string(&m).expect("serialize"),
            r#"{"y":null}"#
        );
    }

    /// Every number field of every schema admits the `null` a non-finite
    /// value is written as, and its description says when.
    #[test]
    fn every_number_admits_null_and_says_when() {
        fn walk(schema: &Value, path: &str, n: &mut usize) {
            for (k, p) in schema["properties"].as_object().expect("properties") {
                if p["type"] == "object" {
                    walk(p, &format!("{path}.{k}"), n);
                } else if p["type"] != "boolean" {
                    assert_eq!(p["type"], json!(["number", "null"]), "{path}.{k}");
                    let d = p["description"].as_str().unwrap_or_default();
                    assert!(d.contains("null"), "{path}.{k}: {d}");
                    *n += 1;
                }
            }
        }
        let mut n = 0;
        for kind in Kind::ALL {
            walk(&kind.json_schema(), kind.topic(), &mut n);
        }
        assert!(n > 30, "{n} number fields");
    }
}
