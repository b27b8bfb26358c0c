//! One results MCAP file (`daf replay --results`, `daf run --results`): events, their
//! evidence windows and alerts with their JSON Schemas and the bridge they were computed for.

use super::{Sink, SinkError};
use crate::recording::{schemas, ChannelId, RecordingWriter};
use crate::signal::evidence::Evidence;
use crate::signal::{keys, Alert, BridgeInfo, Event};
use std::path::Path;

/// A results MCAP: `/bridge/{id}/daf/events`, `/bridge/{id}/daf/alerts` and
/// `/bridge/{id}/daf/evidence` (each event's evidence window, right after it), the
/// `bridge` metadata of the bridge the results were computed for.
pub struct McapSink {
    writer: RecordingWriter,
    events: ChannelId,
    alerts: ChannelId,
    evidence: ChannelId,
}

impl McapSink {
    /// Create the results file.
    pub fn create(path: &Path, bridge: &BridgeInfo) -> Result<McapSink, SinkError> {
        let mut writer = RecordingWriter::create(path, bridge)?;
        let events = writer.add_events_channel(&bridge.id)?;
        let alerts = writer.add_json_channel(
            &keys::topic(&keys::alerts(&bridge.id)),
            schemas::ALERT_NAME,
            schemas::ALERT,
        )?;
        let evidence = writer.add_evidence_channel(&bridge.id)?;
        Ok(McapSink {
            writer,
            events,
            alerts,
            evidence,
        })
    }
}

impl Sink for McapSink {
    fn event(&mut self, e: &Event) -> Result<(), SinkError> {
        Ok(self.writer.write_json(self.events, e.peak_time_ns, e)?)
    }
    fn alert(&mut self, a: &Alert) -> Result<(), SinkError> {
        Ok(self.writer.write_json(self.alerts, a.time_ns, a)?)
    }
    fn wants_evidence(&self) -> bool {
        true
    }
    fn evidence(&mut self, w: &Evidence) -> Result<(), SinkError> {
        Ok(self.writer.write_json(self.evidence, w.peak_time_ns, w)?)
    }
    fn finish(self: Box<Self>) -> Result<(), SinkError> {
        self.writer.finish()?;
        Ok(())
    }
}
