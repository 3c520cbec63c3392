//! The kinds of record (one channel each) and the types that hold a record
//! of any kind or a whole step's.

use prost_types::FileDescriptorSet;
use serde_json::Value;

use super::{
    topics, ControlRecord, EstimatesRecord, MeasurementRecord, PlantRecord, Record, ReferenceRecord,
};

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

    /// The kind whose channel has `topic`.
    pub fn from_topic(topic: &str) -> Option<Kind> {
        Kind::ALL.into_iter().find(|k| k.topic() == topic)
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

    /// The channel's protobuf schema (see [`Record::protobuf_schema`]).
    pub fn protobuf_schema(self) -> FileDescriptorSet {
        match self {
            Kind::Reference => ReferenceRecord::protobuf_schema(),
            Kind::Measurement => MeasurementRecord::protobuf_schema(),
            Kind::Control => ControlRecord::protobuf_schema(),
            Kind::Estimates => EstimatesRecord::protobuf_schema(),
            Kind::Plant => PlantRecord::protobuf_schema(),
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

/// One control instant as its five records, one per channel (a simulated
/// step: [`LogSink::log_step_and_plant`](crate::LogSink::log_step_and_plant)).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepRecords {
    /// On [`topics::REFERENCE`].
    pub reference: ReferenceRecord,
    /// On [`topics::MEASUREMENT`].
    pub measurement: MeasurementRecord,
    /// On [`topics::CONTROL`].
    pub control: ControlRecord,
    /// On [`topics::ESTIMATES`].
    pub estimates: EstimatesRecord,
    /// On [`topics::PLANT`].
    pub plant: PlantRecord,
}

impl StepRecords {
    /// A controller's step: its four records, the plant's left empty (not
    /// logged by [`Logger::log_step`](crate::Logger::log_step) and the
    /// other controller-only calls).
    pub(crate) fn controller(
        reference: ReferenceRecord,
        measurement: MeasurementRecord,
        control: ControlRecord,
        estimates: EstimatesRecord,
    ) -> Self {
        Self {
            reference,
            measurement,
            control,
            estimates,
            plant: PlantRecord::default(),
        }
    }

    /// [`StepRecords::controller`] from the controller's own types.
    pub(crate) fn from_step<T: Copy + Into<f64>>(
        y: T,
        reference: &bsmc_core::Reference<T>,
        output: &bsmc_core::StepOutput<T>,
        estimates: &bsmc_core::Estimates<T>,
    ) -> Self {
        Self::controller(
            ReferenceRecord::new(reference),
            MeasurementRecord::new(y),
            ControlRecord::new(output),
            EstimatesRecord::new(estimates),
        )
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
    /// Decodes a message of a bsmc log: `data` as the record of the channel
    /// `topic` in its `message_encoding` (`protobuf`; a `json` message is
    /// read with any JSON parser, so it is refused here).
    ///
    /// ```
    /// use bsmc_log::{AnyRecord, MeasurementRecord};
    /// let bytes = prost::Message::encode_to_vec(&MeasurementRecord { y: f64::NAN });
    /// let AnyRecord::Measurement(m) = AnyRecord::decode("/bsmc/measurement", "protobuf", &bytes)?
    /// else { unreachable!() };
    /// assert!(m.y.is_nan());
    /// # Ok::<(), bsmc_log::LogError>(())
    /// ```
    pub fn decode(
        topic: &str,
        message_encoding: &str,
        data: &[u8],
    ) -> Result<Self, crate::LogError> {
        use prost::Message;
        let kind = Kind::from_topic(topic)
            .ok_or_else(|| crate::LogError::UnknownChannel(format!("topic `{topic}`")))?;
        if message_encoding != crate::Encoding::Protobuf.message_encoding() {
            return Err(crate::LogError::UnknownChannel(format!(
                "`{topic}` in encoding `{message_encoding}`: decode reads protobuf \
                 messages (a json one is read with any JSON parser)"
            )));
        }
        Ok(match kind {
            Kind::Reference => ReferenceRecord::decode(data)?.into(),
            Kind::Measurement => MeasurementRecord::decode(data)?.into(),
            Kind::Control => ControlRecord::decode(data)?.into(),
            Kind::Estimates => EstimatesRecord::decode(data)?.into(),
            Kind::Plant => PlantRecord::decode(data)?.into(),
        })
    }

    /// The record as the JSON its channel carries in the JSON encoding
    /// (non-finite numbers as `null`, absent options left out).
    pub fn to_json(&self) -> Value {
        let v = match self {
            AnyRecord::Reference(r) => serde_json::to_value(r),
            AnyRecord::Measurement(r) => serde_json::to_value(r),
            AnyRecord::Control(r) => serde_json::to_value(r),
            AnyRecord::Estimates(r) => serde_json::to_value(r),
            AnyRecord::Plant(r) => serde_json::to_value(r),
        };
        // plain structs of numbers and flags always serialize
        v.unwrap_or(Value::Null)
    }

    /// Encodes the record as `encoding` into `buf` (cleared first).
    pub fn encode(
        &self,
        encoding: crate::Encoding,
        buf: &mut Vec<u8>,
    ) -> Result<(), crate::LogError> {
        match self {
            AnyRecord::Reference(r) => encode_record(r, encoding, buf),
            AnyRecord::Measurement(r) => encode_record(r, encoding, buf),
            AnyRecord::Control(r) => encode_record(r, encoding, buf),
            AnyRecord::Estimates(r) => encode_record(r, encoding, buf),
            AnyRecord::Plant(r) => encode_record(r, encoding, buf),
        }
    }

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

/// One record's message bytes in `encoding`, into `buf` (cleared first):
/// what [`AnyRecord::encode`] writes, without the copy into an `AnyRecord`
/// (as large as the largest record: the logger's per-message memcpy).
pub(crate) fn encode_record<R: Record>(
    r: &R,
    e: crate::Encoding,
    buf: &mut Vec<u8>,
) -> Result<(), crate::LogError> {
    buf.clear();
    append_record(r, e, buf)
}

/// [`encode_record`] appended to what `buf` holds (the logger encodes in
/// place, after the message record's header in the open chunk).
pub(crate) fn append_record<R: Record>(
    r: &R,
    e: crate::Encoding,
    buf: &mut Vec<u8>,
) -> Result<(), crate::LogError> {
    match e {
        crate::Encoding::Protobuf => prost::Message::encode_raw(r, buf),
        crate::Encoding::Json => serde_json::to_writer(&mut *buf, r)?,
    }
    Ok(())
}
