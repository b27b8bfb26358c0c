//! Replay of recordings through the agent's pipeline: MCAP files (streamed, memory bounded by
//! the largest chunk) or WAV + sidecar pairs, in the order given, as one continuous stream.
//! The synchronous edge of the same pipeline that `daf run` feeds from Zenoh.
//!
//! Bad input loses nothing: a message that cannot be decoded becomes a fault alert and the
//! replay goes on; a damaged file (truncated, corrupt chunk) ends that file, every event
//! complete before the damage is still emitted, and the damage is reported. Each file's
//! rejected samples, and a stream that delivered no sample at all, are faults naming the file.
//!
//! When a sink takes evidence windows (a results MCAP), the recent batches of both streams
//! are kept (`CompiledConfig::evidence_span_ns`) and each event's window is cut as it comes
//! out of the pipeline, exactly as `daf run` does, and given to that sink after the event.

use super::core::alert::daf_alert;
use super::core::config::{AgentConfig, CompiledConfig};
use super::core::modal::{ModalStatus, TailRecord};
use super::core::pipeline::{Counters, Pipeline};
use super::sink::{Sink, SinkError};
use super::source::recording::{is_fatal, Item, RecordingSource};
use crate::check::ConfigError;
use crate::recording::RecordingError;
use crate::signal::evidence::{Evidence, RecentStreams};
use crate::signal::{keys, Alert, AlertKind, BridgeInfo, Event, Truth};
use std::path::PathBuf;

/// Errors that stop a replay before it starts (or a sink that fails).
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// An input cannot be opened.
    #[error(transparent)]
    Open(#[from] RecordingError),
    /// No bridge description: neither the recording nor the configuration has one.
    #[error("{file}: no `bridge` metadata record, and the configuration's [bridge] section does not give {}", .missing.join(", "))]
    NoBridge {
        file: String,
        /// The `[bridge]` keys the configuration would have to give.
        missing: Vec<&'static str>,
    },
    /// The configuration and the recording's bridge do not make a valid setup.
    #[error("configuration:\n  {}", .0.iter().map(|e| e.to_string()).collect::<Vec<_>>().join("\n  "))]
    Config(Vec<ConfigError>),
    /// A sink failed (output is incomplete).
    #[error(transparent)]
    Sink(#[from] SinkError),
    /// No input given.
    #[error("no input files")]
    NoInput,
}

/// What a replay did.
#[derive(Debug, Default)]
pub struct ReplayOutcome {
    /// Events emitted.
    pub events: Vec<Event>,
    /// Alerts emitted.
    pub alerts: u64,
    /// Pipeline counters.
    pub counters: Option<Counters>,
    /// Ground truth found in the recordings (simulated data).
    pub truth: Vec<Truth>,
    /// Input faults (file, record and what was wrong); non-empty means exit code 1.
    pub faults: Vec<String>,
    /// The bridge the results were computed for.
    pub bridge: Option<BridgeInfo>,
    /// Modal tracking at the end (`[modal] enabled`), and what happened to each tail.
    pub modal: Option<(ModalStatus, Vec<TailRecord>)>,
}

/// A replay ready to run: the first input opened, the configuration compiled with its bridge
/// (the first input's MCAP `bridge` metadata or WAV sidecar with the `[bridge]` overrides, or
/// `[bridge]` alone when the input has none).
pub struct Replay {
    inputs: Vec<PathBuf>,
    source: RecordingSource,
    compiled: CompiledConfig,
    vehicle_records: bool,
}

impl Replay {
    /// Checks the configuration, opens the first input and compiles the configuration with
    /// its bridge. Errors as [`replay`] gives them before reading any message.
    pub fn start(inputs: &[PathBuf], cfg: AgentConfig) -> Result<Replay, ReplayError> {
        let first = inputs.first().ok_or(ReplayError::NoInput)?;
        if let Err(errs) = cfg.validate() {
            return Err(ReplayError::Config(errs));
        }
        let (source, meta) = RecordingSource::open(first)?;
        let base = meta.unwrap_or_else(|| BridgeInfo {
            id: "unknown".into(),
            span_m: f64::NAN,
            ei_nm2: f64::NAN,
            mass_per_m_kg: f64::NAN,
            fn_hz: f64::NAN,
            damping_ratio: f64::NAN,
            gauge_c_m: f64::NAN,
            dls: None,
        });
        let o = &cfg.bridge;
        let missing: Vec<&'static str> = [
            ("span_m", o.span_m),
            ("ei_nm2", o.ei_nm2),
            ("fn_hz", o.fn_hz),
            ("gauge_c_m", o.gauge_c_m),
        ]
        .into_iter()
        .filter(|(_, v)| v.is_none())
        .map(|(k, _)| k)
        .collect();
        let compiled = cfg.compile(&base).map_err(|errs| {
            if base.id == "unknown" && !missing.is_empty() {
                ReplayError::NoBridge {
                    file: first.display().to_string(),
                    missing,
                }
            } else {
                ReplayError::Config(errs)
            }
        })?;
        Ok(Replay {
            inputs: inputs.to_vec(),
            source,
            compiled,
            vehicle_records: true,
        })
    }

    /// Ignore the recordings' vehicle records (`bridge/{id}/vehicles`): the results of a
    /// site without a WIM station or camera (`daf accuracy` measures both).
    pub fn without_vehicle_records(mut self) -> Self {
        self.vehicle_records = false;
        self
    }

    /// The bridge the results are computed for.
    pub fn bridge(&self) -> &BridgeInfo {
        self.compiled.bridge()
    }

    /// Replays every input through one pipeline into `sinks`.
    pub fn run(self, sinks: &mut [Box<dyn Sink>]) -> Result<ReplayOutcome, ReplayError> {
        run(self, sinks)
    }
}

/// Replay `inputs` through one pipeline into `sinks`.
pub fn replay(
    inputs: &[PathBuf],
    cfg: AgentConfig,
    sinks: &mut [Box<dyn Sink>],
) -> Result<ReplayOutcome, ReplayError> {
    Replay::start(inputs, cfg)?.run(sinks)
}

/// Items per message from the decoding thread, and messages it may be ahead by: enough to
/// amortise the channel (a message per batch cost more than it saved, issue 18), little
/// memory (16 × 64 batches of 100 samples).
const DECODE_CHUNK_ITEMS: usize = 64;
const DECODE_QUEUE_CHUNKS: usize = 16;

type Decoded = Vec<Result<Item, RecordingError>>;

/// The decoding side of [`run`]: the file's items in order, in chunks, stopping after a
/// fatal error (as the reading side does) or when the reading side has gone.
fn decode_ahead(source: &mut RecordingSource, tx: std::sync::mpsc::SyncSender<Decoded>) {
    let mut chunk = Vec::with_capacity(DECODE_CHUNK_ITEMS);
    while let Some(item) = source.next_item() {
        let fatal = matches!(&item, Err(e) if is_fatal(e));
        chunk.push(item);
        if fatal || chunk.len() == DECODE_CHUNK_ITEMS {
            let full = std::mem::replace(&mut chunk, Vec::with_capacity(DECODE_CHUNK_ITEMS));
            if tx.send(full).is_err() || fatal {
                return;
            }
        }
    }
    if !chunk.is_empty() {
        let _ = tx.send(chunk);
    }
}

fn run(r: Replay, sinks: &mut [Box<dyn Sink>]) -> Result<ReplayOutcome, ReplayError> {
    let Replay {
        inputs,
        mut source,
        compiled,
        vehicle_records,
    } = r;
    let bridge = compiled.bridge().clone();
    let mut recent = sinks
        .iter()
        .any(|s| s.wants_evidence())
        .then(|| RecentStreams::new(compiled.evidence_span_ns()));
    let mut pipeline = Pipeline::new(compiled);
    let threshold = pipeline.alert_threshold_daf();
    let alert_on = pipeline.alert_on();
    let mut out = ReplayOutcome {
        bridge: Some(bridge.clone()),
        ..ReplayOutcome::default()
    };
    let emit = |events: Vec<Event>,
                out: &mut ReplayOutcome,
                recent: &mut Option<RecentStreams>,
                sinks: &mut [Box<dyn Sink>]|
     -> Result<(), SinkError> {
        for e in events {
            for s in sinks.iter_mut() {
                s.event(&e)?;
            }
            let window = recent.as_mut().and_then(|r| r.window(&e));
            if let Some(w) = window.as_ref().map(Evidence::from) {
                for s in sinks.iter_mut().filter(|s| s.wants_evidence()) {
                    s.evidence(&w)?;
                }
            }
            if let Some(a) = daf_alert(&e, threshold, alert_on) {
                for s in sinks.iter_mut() {
                    s.alert(&a)?;
                }
                out.alerts += 1;
            }
            out.events.push(e);
        }
        Ok(())
    };
    let fault = |msg: String,
                 time_ns: u64,
                 out: &mut ReplayOutcome,
                 sinks: &mut [Box<dyn Sink>]|
     -> Result<(), SinkError> {
        let a = Alert {
            bridge: bridge.id.clone(),
            time_ns,
            kind: AlertKind::Fault,
            event_id: None,
            daf: None,
            threshold_daf: None,
            message: msg.clone(),
        };
        for s in sinks.iter_mut() {
            s.alert(&a)?;
        }
        out.alerts += 1;
        out.faults.push(msg);
        Ok(())
    };
    let mut last_ns = 0u64;
    for (k, path) in inputs.iter().enumerate() {
        if k > 0 {
            source = match RecordingSource::open(path) {
                Ok((s, _)) => s,
                Err(e) => {
                    fault(e.to_string(), last_ns, &mut out, sinks)?;
                    continue;
                }
            };
        }
        let before = pipeline.counters();
        let mut damaged = false;
        // The file is decoded ahead on a second thread (issue 18), in order, so the
        // pipeline sees exactly the items it would see reading them itself.
        std::thread::scope(|scope| -> Result<(), ReplayError> {
            let (tx, rx) = std::sync::mpsc::sync_channel(DECODE_QUEUE_CHUNKS);
            let src = &mut source;
            scope.spawn(move || decode_ahead(src, tx));
            'items: for chunk in rx {
                for item in chunk {
                    match item {
                        Ok(Item::Batch(ch, b, log_ns)) => {
                            last_ns = last_ns.max(b.t0_ns);
                            // The agent's clock is the log time; where a file logs the batch start
                            // (`log_time = t0`), the batch end.
                            let end_ns = b.values.len().checked_sub(1).map_or(b.t0_ns, |l| {
                                b.t0_ns.saturating_add(b.period_ns.saturating_mul(l as u64))
                            });
                            let arrival_ns = log_ns.map_or(end_ns, |t| t.max(end_ns));
                            if let Some(r) = &mut recent {
                                r.push(ch, &b);
                            }
                            let ev = pipeline.push_at(ch, &b, arrival_ns);
                            emit(ev, &mut out, &mut recent, sinks)?;
                            for a in pipeline
                                .take_health_alerts()
                                .into_iter()
                                .chain(pipeline.take_modal_alerts())
                            {
                                for s in sinks.iter_mut() {
                                    s.alert(&a)?;
                                }
                                out.alerts += 1;
                            }
                        }
                        Ok(Item::Truth(t)) => {
                            for s in sinks.iter_mut() {
                                s.truth(&t)?;
                            }
                            out.truth.push(t)
                        }
                        Ok(Item::Vehicle(v)) if vehicle_records => pipeline.push_vehicle(v),
                        Ok(Item::Vehicle(_)) => {}
                        Ok(Item::Temperature(b)) => pipeline.push_temperature(&b),
                        Ok(Item::Skip) => {}
                        Err(e) => {
                            let fatal = is_fatal(&e);
                            fault(e.to_string(), last_ns, &mut out, sinks)?;
                            if fatal {
                                damaged = true;
                                break 'items;
                            }
                        }
                    }
                }
            }
            Ok(())
        })?;
        let now = pipeline.counters();
        // A stream that never delivered a sample (a damaged file ends early: that is said).
        if !damaged {
            let got_strain = now.strain_samples_in > before.strain_samples_in;
            let got_accel = now.accel_samples_in > before.accel_samples_in;
            let (strain_key, accel_key) = (keys::strain(&bridge.id), keys::accel(&bridge.id));
            let missing = match (got_strain, got_accel) {
                (true, true) => None,
                (true, false) => Some(format!(
                    "no acceleration samples ({accel_key}): the acceleration stream is missing, \
                     events are reported without a DAF (flag accel_unavailable)"
                )),
                (false, true) => Some(format!(
                    "no strain samples ({strain_key}): the strain stream is missing, no vehicle \
                     can be detected"
                )),
                (false, false) => Some(format!(
                    "no strain ({strain_key}) and no acceleration ({accel_key}) samples"
                )),
            };
            if let Some(m) = missing {
                fault(format!("{}: {m}", path.display()), last_ns, &mut out, sinks)?;
            }
        }
        // Rejected samples are reported per file, so the message can name it.
        let strain = now.strain_rejected.total() - before.strain_rejected.total();
        let accel = now.accel_rejected.total() - before.accel_rejected.total();
        if strain + accel > 0 {
            let latest = pipeline
                .recent_rejections()
                .last()
                .map(|e| e.to_string())
                .unwrap_or_default();
            fault(
                format!(
                    "{}: {} samples rejected (strain {strain}, accel {accel}); latest: {latest}",
                    path.display(),
                    strain + accel
                ),
                last_ns,
                &mut out,
                sinks,
            )?;
        }
    }
    let ev = pipeline.finish();
    emit(ev, &mut out, &mut recent, sinks)?;
    for a in pipeline.take_modal_alerts() {
        for s in sinks.iter_mut() {
            s.alert(&a)?;
        }
        out.alerts += 1;
    }
    out.counters = Some(pipeline.counters());
    let m = pipeline.modal();
    if m.enabled() {
        out.modal = Some((m.status(), m.records().cloned().collect()));
    }
    Ok(out)
}
