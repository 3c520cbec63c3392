//! What code that feeds either logger needs (the simulator adapter, bindings).

use std::io::{Seek, Write};

use serde_json::Value;

use crate::records::{
    AnyRecord, ControlRecord, EstimatesRecord, MeasurementRecord, ReferenceRecord, StepRecords,
};
use crate::{BackgroundLogger, LogError, Logger, RunInfo};

/// A logger of either kind: [`Logger`] (on the caller's thread) or
/// [`BackgroundLogger`] (on a writer thread).
pub trait LogSink {
    /// Logs a record of any kind at `t_secs`.
    fn log_any(&mut self, t_secs: f64, record: &AnyRecord) -> Result<(), LogError>;

    /// Logs one step's four controller records at `t_secs`.
    fn log_step_records(
        &mut self,
        t_secs: f64,
        reference: ReferenceRecord,
        measurement: MeasurementRecord,
        control: ControlRecord,
        estimates: EstimatesRecord,
    ) -> Result<(), LogError> {
        self.log_any(t_secs, &reference.into())?;
        self.log_any(t_secs, &measurement.into())?;
        self.log_any(t_secs, &control.into())?;
        self.log_any(t_secs, &estimates.into())
    }

    /// Logs one step's four controller records and the plant's at `t_secs`
    /// (a simulated step: what [`LogSink::log_step_records`] and
    /// [`LogSink::log_any`] of the plant record log, as one call; a
    /// [`BackgroundLogger`] queues them as one command).
    fn log_step_and_plant(&mut self, t_secs: f64, r: &StepRecords) -> Result<(), LogError> {
        self.log_step_records(t_secs, r.reference, r.measurement, r.control, r.estimates)?;
        self.log_any(t_secs, &r.plant.into())
    }

    /// Writes the `bsmc.run` and `bsmc.config` metadata.
    fn write_run_info(&mut self, info: &RunInfo) -> Result<(), LogError>;

    /// Writes the `bsmc.summary` metadata.
    fn write_summary_value(&mut self, metrics: &Value) -> Result<(), LogError>;
}

impl<W: Write + Seek> LogSink for Logger<W> {
    fn log_any(&mut self, t_secs: f64, record: &AnyRecord) -> Result<(), LogError> {
        Logger::log_any(self, t_secs, record)
    }
    fn log_step_records(
        &mut self,
        t_secs: f64,
        reference: ReferenceRecord,
        measurement: MeasurementRecord,
        control: ControlRecord,
        estimates: EstimatesRecord,
    ) -> Result<(), LogError> {
        let r = StepRecords::controller(reference, measurement, control, estimates);
        self.log_step_at(t_secs, None, &r, false)
    }
    fn log_step_and_plant(&mut self, t_secs: f64, r: &StepRecords) -> Result<(), LogError> {
        Logger::log_step_and_plant(self, t_secs, r)
    }
    fn write_run_info(&mut self, info: &RunInfo) -> Result<(), LogError> {
        Logger::write_run_info(self, info)
    }
    fn write_summary_value(&mut self, metrics: &Value) -> Result<(), LogError> {
        Logger::write_summary(self, metrics)
    }
}

impl<W: Write + Seek + Send + 'static> LogSink for BackgroundLogger<W> {
    fn log_any(&mut self, t_secs: f64, record: &AnyRecord) -> Result<(), LogError> {
        BackgroundLogger::log_any(self, t_secs, record)
    }
    fn log_step_records(
        &mut self,
        t_secs: f64,
        reference: ReferenceRecord,
        measurement: MeasurementRecord,
        control: ControlRecord,
        estimates: EstimatesRecord,
    ) -> Result<(), LogError> {
        BackgroundLogger::log_step_records(self, t_secs, reference, measurement, control, estimates)
    }
    fn log_step_and_plant(&mut self, t_secs: f64, r: &StepRecords) -> Result<(), LogError> {
        BackgroundLogger::log_step_and_plant(self, t_secs, r)
    }
    fn write_run_info(&mut self, info: &RunInfo) -> Result<(), LogError> {
        BackgroundLogger::write_run_info(self, info)
    }
    fn write_summary_value(&mut self, metrics: &Value) -> Result<(), LogError> {
        BackgroundLogger::write_summary(self, metrics)
    }
}

/// Two sinks as one: every record and metadata call goes to both, `.0`
/// first (e.g. a [`BackgroundLogger`] writing the file and a
/// `LiveServer` (feature `live`) serving the same records to Foxglove).
/// The first error stops the call.
#[derive(Debug)]
pub struct Tee<A, B>(pub A, pub B);

impl<A: LogSink, B: LogSink> LogSink for Tee<A, B> {
    fn log_any(&mut self, t_secs: f64, record: &AnyRecord) -> Result<(), LogError> {
        self.0.log_any(t_secs, record)?;
        self.1.log_any(t_secs, record)
    }
    fn log_step_records(
        &mut self,
        t_secs: f64,
        reference: ReferenceRecord,
        measurement: MeasurementRecord,
        control: ControlRecord,
        estimates: EstimatesRecord,
    ) -> Result<(), LogError> {
        self.0
            .log_step_records(t_secs, reference, measurement, control, estimates)?;
        self.1
            .log_step_records(t_secs, reference, measurement, control, estimates)
    }
    fn log_step_and_plant(&mut self, t_secs: f64, r: &StepRecords) -> Result<(), LogError> {
        self.0.log_step_and_plant(t_secs, r)?;
        self.1.log_step_and_plant(t_secs, r)
    }
    fn write_run_info(&mut self, info: &RunInfo) -> Result<(), LogError> {
        self.0.write_run_info(info)?;
        self.1.write_run_info(info)
    }
    fn write_summary_value(&mut self, metrics: &Value) -> Result<(), LogError> {
        self.0.write_summary_value(metrics)?;
        self.1.write_summary_value(metrics)
    }
}
