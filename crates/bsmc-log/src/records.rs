//! The records written per control step, one channel (topic) per kind, and
//! their JSON Schemas. A record carries no time: its message's log time is
//! the control-instant time and its sequence number the step index.
//!
//! Each struct is declared once, through the `record!` macro: the same field
//! list gives the serde encoding and the JSON Schema, and each field's doc
//! comment is also its schema `description`, so the schema cannot drift from
//! what is written.
//!
//! Every `f64` field admits `null` (`"type": ["number", "null"]`): a NaN or
//! infinite value is written as `null`, and the schema says so. Which fields
//! can be null in practice: the measurement `y` (a dropout or a failed
//! reading), the reference and the plant's truth (a diverging or broken
//! plant); the [`ControlRecord`] and [`EstimatesRecord`] built from the
//! core's step are always finite (a step with a non-finite intermediate is
//! rejected and returns finite values), so `null` there means the caller set
//! a non-finite value itself.

use bsmc_core::{Estimates, Faults, Reference, StepOutput};
use serde::Serialize;
use serde_json::{json, Map, Value};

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
}

/// What the description of a number field adds: when it is `null`.
pub const NULL_WHEN: &str = "null when the value is not finite (NaN or infinite).";

/// The schema of a number that is written as `null` when not finite.
fn nullable_number(description: &str) -> Value {
    let description = if description.contains("null") {
        description.to_string()
    } else {
        format!("{description} {NULL_WHEN}")
    };
    json!({ "type": ["number", "null"], "description": description })
}

impl FieldType for f64 {
    fn field_schema(description: &str) -> Value {
        nullable_number(description)
    }
}

impl FieldType for bool {
    fn field_schema(description: &str) -> Value {
        json!({ "type": "boolean", "description": description })
    }
}

impl FieldType for Option<f64> {
    const REQUIRED: bool = false;
    fn field_schema(description: &str) -> Value {
        nullable_number(description)
    }
    fn skip(&self) -> bool {
        self.is_none()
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
        }
    };
}

/// The kinds of record, one channel each.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Kind {
    /// [`ReferenceRecord`] on [`topics::REFERENCE`].
    Reference,
    /// [`MeasurementRecord`] on [`topics::MEASUREMENT`].
    Measurement,
    /// [`ControlRecord`] on [`topics::CONTROL`].
    Control,
    /// [`EstimatesRecord`] on [`topics::ESTIMATES`].
    Estimates,
    /// [`PlantRecord`] on [`topics::PLANT`].
    Plant,
}

impl Kind {
    /// Every kind, in channel order.
    pub const ALL: [Kind; 5] = [
        Kind::Reference,
        Kind::Measurement,
        Kind::Control,
        Kind::Estimates,
        Kind::Plant,
    ];

    /// Index into [`Kind::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// The channel's topic.
    pub fn topic(self) -> &'static str {
        match self {
            Kind::Reference => topics::REFERENCE,
            Kind::Measurement => topics::MEASUREMENT,
            Kind::Control => topics::CONTROL,
            Kind::Estimates => topics::ESTIMATES,
            Kind::Plant => topics::PLANT,
        }
    }

    /// The schema's name.
    pub fn schema_name(self) -> &'static str {
        match self {
            Kind::Reference => ReferenceRecord::SCHEMA_NAME,
            Kind::Measurement => MeasurementRecord::SCHEMA_NAME,
            Kind::Control => ControlRecord::SCHEMA_NAME,
            Kind::Estimates => EstimatesRecord::SCHEMA_NAME,
            Kind::Plant => PlantRecord::SCHEMA_NAME,
        }
    }

    /// The channel's JSON Schema.
    pub fn json_schema(self) -> Value {
        match self {
            Kind::Reference => ReferenceRecord::json_schema(),
            Kind::Measurement => MeasurementRecord::json_schema(),
            Kind::Control => ControlRecord::json_schema(),
            Kind::Estimates => EstimatesRecord::json_schema(),
            Kind::Plant => PlantRecord::json_schema(),
        }
    }
}

/// A record of any kind (what the [`BackgroundLogger`](crate::BackgroundLogger) queues).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AnyRecord {
    /// On [`topics::REFERENCE`].
    Reference(ReferenceRecord),
    /// On [`topics::MEASUREMENT`].
    Measurement(MeasurementRecord),
    /// On [`topics::CONTROL`].
    Control(ControlRecord),
    /// On [`topics::ESTIMATES`].
    Estimates(EstimatesRecord),
    /// On [`topics::PLANT`].
    Plant(PlantRecord),
}

impl AnyRecord {
    /// Its kind (channel).
    pub fn kind(&self) -> Kind {
        match self {
            AnyRecord::Reference(_) => Kind::Reference,
            AnyRecord::Measurement(_) => Kind::Measurement,
            AnyRecord::Control(_) => Kind::Control,
            AnyRecord::Estimates(_) => Kind::Estimates,
            AnyRecord::Plant(_) => Kind::Plant,
        }
    }
}

macro_rules! any_from {
    ($($name:ident => $variant:ident),*) => {$(
        impl From<$name> for AnyRecord {
            fn from(r: $name) -> Self {
                AnyRecord::$variant(r)
            }
        }
    )*};
}

any_from!(
    ReferenceRecord => Reference,
    MeasurementRecord => Measurement,
    ControlRecord => Control,
    EstimatesRecord => Estimates,
    PlantRecord => Plant
);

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
pub trait Record: Serialize + FieldType + Copy + Into<AnyRecord> {
    /// Which kind (channel) it is.
    const KIND: Kind;
    /// The schema's name (`bsmc.Control`, ...).
    const SCHEMA_NAME: &'static str;
    /// The full JSON Schema document of the channel.
    fn json_schema() -> Value;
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
        /// Measured angle y (rad); null if the reading was not finite.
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

impl ReferenceRecord {
    /// From the core's [`Reference`].
    pub fn new<T: Copy + Into<f64>>(r: &Reference<T>) -> Self {
        Self {
            y_d: r.y_d.into(),
            y_d_dot: r.y_d_dot.into(),
            y_d_ddot: r.y_d_ddot.into(),
        }
    }
}

impl MeasurementRecord {
    /// The measurement `y`.
    pub fn new<T: Into<f64>>(y: T) -> Self {
        Self { y: y.into() }
    }
}

impl From<&Faults> for FaultsRecord {
    fn from(f: &Faults) -> Self {
        Self {
            non_finite_input: f.non_finite_input,
            numerical: f.numerical,
            saturated: f.saturated,
            rejected: f.rejected(),
        }
    }
}

impl ControlRecord {
    /// From the core's [`StepOutput`].
    pub fn new<T: Copy + Into<f64>>(o: &StepOutput<T>) -> Self {
        Self {
            voltage: o.voltage.into(),
            v_desired: o.v_desired.into(),
            v_unsaturated: o.v_unsaturated.into(),
            terms: TermsRecord {
                backstepping: o.terms.backstepping.into(),
                sliding_mode: o.terms.sliding_mode.into(),
                fwnn: o.terms.fwnn.into(),
                friction: o.terms.friction.into(),
                deadzone: o.terms.deadzone.into(),
            },
            w1: o.w1.into(),
            w2: o.w2.into(),
            s: o.s.into(),
            w3: None,
            w4: None,
            friction_hat: o.friction_hat.into(),
            faults: FaultsRecord::from(&o.faults),
        }
    }
}

impl EstimatesRecord {
    /// From the core's [`Estimates`].
    pub fn new<T: Copy + Into<f64>>(e: &Estimates<T>) -> Self {
        Self {
            x1_hat: e.x1_hat.into(),
            x2_hat: e.x2_hat.into(),
            x3_hat: None,
            x4_hat: None,
            theta1_norm: Some(e.theta1_norm.into()),
            theta2_norm: e.theta2_norm.into(),
            theta3_norm: None,
            theta4_norm: None,
            deadzone: DeadzoneRecord {
                mr: e.deadzone.mr.into(),
                ml: e.deadzone.ml.into(),
                dmr: e.deadzone.dmr.into(),
                dml: e.deadzone.dml.into(),
            },
            friction: FrictionRecord {
                sigma0: e.friction.sigma0.into(),
                sigma3: e.friction.sigma3.into(),
                sigma4: e.friction.sigma4.into(),
                alpha: e.friction.alpha.into(),
                z: e.friction.z.into(),
            },
        }
    }
}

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
