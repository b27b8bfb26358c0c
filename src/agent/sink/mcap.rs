//! One results MCAP file (`daf replay --results`, `daf run --results`): events, their
//! evidence windows and alerts with their JSON Schemas and the bridge they were computed for.

use super::{Sink, SinkError};
use crate::recording::{schemas, ChannelId, RecordingError, RecordingWriter};
use crate::signal::evidence::Evidence;
use crate::signal::{keys, Alert, BridgeInfo, Event};
use std::path::Path;

/// A results MCAP: `/bridge/{id}/daf/events`, `/bridge/{id}/daf/alerts` and
/// `/bridge/{id}/daf/evidence` (each event's evidence window, right after it), the
/// `bridge` metadata of the bridge the results were computed for.
pub struct McapSink {
    writer: RecordingWriter,
    channels: ResultChannels,
}

/// The channels of a results file, registered in this order by this sink and by the live
/// agent's results directory ([`super::results`]), so both write the same layout.
pub(super) struct ResultChannels {
    pub(super) events: ChannelId,
    pub(super) alerts: ChannelId,
    pub(super) evidence: ChannelId,
}

impl ResultChannels {
    /// Registers the events, alerts and evidence channels of `bridge`.
    pub(super) fn add(w: &mut RecordingWriter, bridge: &str) -> Result<Self, RecordingError> {
        let events = w.add_events_channel(bridge)?;
        let alerts = w.add_json_channel(
            &keys::topic(&keys::alerts(bridge)),
            schemas::ALERT_NAME,
            schemas::ALERT,
        )?;
        let evidence = w.add_evidence_channel(bridge)?;
        Ok(ResultChannels {
            events,
            alerts,
            evidence,
        })
    }
}

impl McapSink {
    /// Create the results file.
    pub fn create(path: &Path, bridge: &BridgeInfo) -> Result<McapSink, SinkError> {
        let mut writer = RecordingWriter::create(path, bridge)?;
        let channels = ResultChannels::add(&mut writer, &bridge.id)?;
        Ok(McapSink { writer, channels })
    }
}

impl Sink for McapSink {
    fn event(&mut self, e: &Event) -> Result<(), SinkError> {
        Ok(self
            .writer
            .write_json(self.channels.events, e.peak_time_ns, e)?)
    }
    fn alert(&mut self, a: &Alert) -> Result<(), SinkError> {
        Ok(self.writer.write_json(self.channels.alerts, a.time_ns, a)?)
    }
    fn wants_evidence(&self) -> bool {
        true
    }
    fn evidence(&mut self, w: &Evidence) -> Result<(), SinkError> {
        Ok(self
            .writer
            .write_json(self.channels.evidence, w.peak_time_ns, w)?)
    }
    fn finish(self: Box<Self>) -> Result<(), SinkError> {
        self.writer.finish()?;
        Ok(())
    }
}
