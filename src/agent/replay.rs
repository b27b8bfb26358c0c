//! Replay of recordings through the agent's pipeline: MCAP files (streamed, memory bounded by
//! the largest chunk) or WAV + sidecar pairs, in the order given, as one continuous stream.
//! The synchronous edge of the same pipeline that `daf run` feeds from Zenoh.
//!
//! Bad input loses nothing: a message that cannot be decoded becomes a fault alert and the
//! replay goes on; a damaged file (truncated, corrupt chunk) ends that file, every event
//! complete before the damage is still emitted, and the damage is reported.

use super::config::{AgentConfig, ConfigError};
use super::pipeline::{daf_alert, Counters, Pipeline, PipelineError};
use super::sink::{Sink, SinkError};
use crate::recording::{wav::WavReader, Payload, RecordingError, RecordingReader};
use crate::signal::{Alert, AlertKind, BridgeInfo, Channel, Event, SampleBatch, Truth};
use std::path::{Path, PathBuf};

/// Errors that stop a replay before it starts.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// An input cannot be opened.
    #[error(transparent)]
    Open(#[from] RecordingError),
    /// No bridge description: neither the recording nor the configuration has one.
    #[error("{file}: no `bridge` metadata record, and the configuration's [bridge] section does not give span_m, ei_nm2, fn_hz and gauge_c_m")]
    NoBridge { file: String },
    /// The configuration and the recording's bridge do not make a valid setup.
    #[error("configuration:\n  {}", .0.iter().map(|e| e.to_string()).collect::<Vec<_>>().join("\n  "))]
    Config(Vec<ConfigError>),
    /// The pipeline refused the setup.
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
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
}

enum Source {
    Mcap(RecordingReader),
    Wav {
        strain: std::iter::Peekable<WavReader>,
        accel: std::iter::Peekable<WavReader>,
    },
}

enum Item {
    Batch(Channel, SampleBatch),
    Truth(Truth),
    Skip,
}

/// A WAV input is given as the directory holding `strain.wav`/`accel.wav` and sidecars.
fn open(path: &Path) -> Result<(Source, Option<BridgeInfo>), RecordingError> {
    if path.is_dir() {
        let strain = WavReader::open_channel(path, Channel::Strain, 1000)?;
        let accel = WavReader::open_channel(path, Channel::Accel, 1000)?;
        let bridge = Some(strain.sidecar().bridge.clone());
        Ok((
            Source::Wav {
                strain: strain.peekable(),
                accel: accel.peekable(),
            },
            bridge,
        ))
    } else {
        let r = RecordingReader::open(path)?;
        let b = r.bridge().cloned();
        Ok((Source::Mcap(r), b))
    }
}

impl Source {
    fn next_item(&mut self) -> Option<Result<Item, RecordingError>> {
        match self {
            Source::Mcap(r) => r.next().map(|res| {
                res.map(|it| match it.payload {
                    Payload::Batch(c, b) => Item::Batch(c, b),
                    Payload::Truth(t) => Item::Truth(t),
                    Payload::Json(_) => Item::Skip,
                })
            }),
            Source::Wav { strain, accel } => {
                // Merge the two channels by batch start time.
                let ts = match strain.peek() {
                    Some(Ok(b)) => Some(b.t0_ns),
                    Some(Err(_)) => Some(0),
                    None => None,
                };
                let ta = match accel.peek() {
                    Some(Ok(b)) => Some(b.t0_ns),
                    Some(Err(_)) => Some(0),
                    None => None,
                };
                let pick_strain = match (ts, ta) {
                    (None, None) => return None,
                    (Some(_), None) => true,
                    (None, Some(_)) => false,
                    (Some(a), Some(b)) => a <= b,
                };
                if pick_strain {
                    strain
                        .next()
                        .map(|r| r.map(|b| Item::Batch(Channel::Strain, b)))
                } else {
                    accel
                        .next()
                        .map(|r| r.map(|b| Item::Batch(Channel::Accel, b)))
                }
            }
        }
    }
}

fn is_fatal(e: &RecordingError) -> bool {
    matches!(
        e,
        RecordingError::Truncated { .. }
            | RecordingError::Corrupt { .. }
            | RecordingError::Io { .. }
    )
}

/// Replay `inputs` through one pipeline into `sinks`.
pub fn replay(
    inputs: &[PathBuf],
    cfg: AgentConfig,
    sinks: &mut [Box<dyn Sink>],
) -> Result<ReplayOutcome, ReplayError> {
    let first = inputs.first().ok_or(ReplayError::NoInput)?;
    if let Err(errs) = cfg.validate() {
        return Err(ReplayError::Config(errs));
    }
    let (mut source, meta) = open(first)?;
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
    let bridge = cfg.resolve_bridge(&base).map_err(|errs| {
        if base.id == "unknown" {
            ReplayError::NoBridge {
                file: first.display().to_string(),
            }
        } else {
            ReplayError::Config(errs)
        }
    })?;
    let mut pipeline = Pipeline::new(cfg, bridge.clone())?;
    let threshold = pipeline.alert_threshold_daf();
    let mut out = ReplayOutcome {
        bridge: Some(bridge.clone()),
        ..ReplayOutcome::default()
    };
    let emit = |events: Vec<Event>,
                out: &mut ReplayOutcome,
                sinks: &mut [Box<dyn Sink>]|
     -> Result<(), SinkError> {
        for e in events {
            for s in sinks.iter_mut() {
                s.event(&e)?;
            }
            if let Some(a) = daf_alert(&e, threshold) {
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
            source = match open(path) {
                Ok((s, _)) => s,
                Err(e) => {
                    fault(e.to_string(), last_ns, &mut out, sinks)?;
                    continue;
                }
            };
        }
        while let Some(item) = source.next_item() {
            match item {
                Ok(Item::Batch(ch, b)) => {
                    last_ns = last_ns.max(b.t0_ns);
                    let ev = pipeline.push(ch, &b);
                    emit(ev, &mut out, sinks)?;
                }
                Ok(Item::Truth(t)) => {
                    for s in sinks.iter_mut() {
                        s.truth(&t)?;
                    }
                    out.truth.push(t)
                }
                Ok(Item::Skip) => {}
                Err(e) => {
                    let fatal = is_fatal(&e);
                    fault(e.to_string(), last_ns, &mut out, sinks)?;
                    if fatal {
                        break;
                    }
                }
            }
        }
    }
    let ev = pipeline.finish();
    emit(ev, &mut out, sinks)?;
    let counters = pipeline.counters();
    let rejected = counters.strain_rejected.total() + counters.accel_rejected.total();
    if rejected > 0 {
        let detail: Vec<String> = pipeline
            .recent_rejections()
            .map(|e| e.to_string())
            .collect();
        fault(
            format!(
                "{rejected} samples rejected (strain {}, accel {}); latest: {}",
                counters.strain_rejected.total(),
                counters.accel_rejected.total(),
                detail.last().cloned().unwrap_or_default()
            ),
            last_ns,
            &mut out,
            sinks,
        )?;
    }
    out.counters = Some(counters);
    Ok(out)
}

/// The truth record whose peak is nearest to an event's peak, within `window_ns`.
pub fn match_truth<'a>(truth: &'a [Truth], e: &Event, window_ns: u64) -> Option<&'a Truth> {
    truth
        .iter()
        .filter(|t| t.peak_time_ns.abs_diff(e.peak_time_ns) <= window_ns)
        .min_by_key(|t| t.peak_time_ns.abs_diff(e.peak_time_ns))
}
