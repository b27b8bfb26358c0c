//! The live agent's results directory: events, their evidence windows and alerts in MCAP
//! files (as [`super::mcap`] writes them) that rotate by size
//! and age, where every closed file is a complete, valid MCAP (issue 6).
//!
//! ```text
//! {dir}/{bridge}_{UTC of first record}_{seq}.mcap        closed: summary, footer, fsync'd
//! {dir}/{bridge}_{UTC of first record}_{seq}.mcap.part   the open file
//! ```
//!
//! - **Closed files only carry `.mcap`.** The open file is `.part`; closing writes the
//!   summary and footer, `fsync`s, and renames it, so anything that copies `*.mcap` off the
//!   device (rsync, a storage sync) only ever sees complete files. `seq` counts up across
//!   restarts; the time is the first record's (`YYYYMMDDTHHMMSSZ`).
//! - **Rotation.** A file is closed before the next record once it has reached
//!   `max_bytes` (so it ends at most one record and the summary above that), or before a
//!   record whose time is `max_age_s` after the file's first record; and on
//!   the agent's tick once it has been open `max_age_s` on the wall clock, so a quiet bridge's
//!   last file is closed too.
//! - **Crash safety.** Each record is flushed as its own chunk and `fdatasync`'d, so after
//!   `kill -9` or a power cut the `.part` file holds every record but the one being written. On start,
//!   every `.part` left behind is *recovered*: its messages are read up to the first damaged
//!   byte and written to a closed file of the same name (through a `.tmp` and a rename); the
//!   `.part` is then removed.
//! - **A full disk.** A write that fails abandons the open file (its writer takes no more
//!   bytes, see `recording::writer`), keeps the record in memory (bounded by `max_held`,
//!   oldest dropped first and counted) and returns the error; the caller raises one alert
//!   and calls [`ResultsDir::tick`] until the disk takes everything again: the abandoned
//!   file is then recovered like a crashed one and the held records go to a new file, in
//!   order, none twice.
//!
//! Plain synchronous file I/O, called by the live agent's owning task between publications.

use super::mcap::ResultChannels;
use crate::check::{Checker, ConfigError};
use crate::recording::{Payload, RecordingError, RecordingReader, RecordingWriter};
use crate::signal::evidence::Evidence;
use crate::signal::{keys, Alert, BridgeInfo, Event};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Default size at which a results file is closed, bytes.
pub const DEFAULT_MAX_BYTES: u64 = 16 << 20;
/// Default age at which a results file is closed, s.
pub const DEFAULT_MAX_AGE_S: f64 = 3600.0;
/// Default number of records kept in memory while the disk refuses them.
pub const DEFAULT_MAX_HELD: usize = 100_000;
/// Smallest accepted `max_bytes`.
pub const MIN_MAX_BYTES: u64 = 1024;

/// `[results]`: the rotating results directory of `daf run` (unset: none).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ResultsConfig {
    /// Directory of the results files (created if missing). Unset: no results directory.
    pub dir: Option<PathBuf>,
    /// Close a file once it has reached this size, bytes (default 16 MiB).
    pub max_bytes: Option<u64>,
    /// Close a file once it spans this long, by record time or open on the wall clock, s
    /// (default 3600).
    pub max_age_s: Option<f64>,
    /// Records held in memory while the disk refuses them (default 100 000).
    pub max_held: Option<usize>,
}

impl ResultsConfig {
    /// Range errors of the `[results]` values.
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checker::section("results");
        if let Some(b) = self.max_bytes.filter(|&b| b < MIN_MAX_BYTES) {
            c.fail("max_bytes", &format!(">= {MIN_MAX_BYTES}"), b);
        }
        if let Some(a) = self.max_age_s {
            c.check("max_age_s", a, a > 0.0, "> 0 (seconds)");
        }
        if self.max_held == Some(0) {
            c.fail("max_held", ">= 1", 0);
        }
        c.into_errors()
    }
}

/// A results directory that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ResultsError {
    /// A file operation failed.
    #[error("results {path}: {action}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// What was being done.
        action: &'static str,
        /// The OS error.
        source: std::io::Error,
    },
    /// Writing or reading a results MCAP failed.
    #[error("results: {0}")]
    Recording(#[from] RecordingError),
    /// Records were still held in memory when the agent stopped.
    #[error(
        "results {dir}: {held} record(s) could not be written before the agent stopped: {last}"
    )]
    Unwritten {
        /// The directory.
        dir: PathBuf,
        /// Records not written.
        held: usize,
        /// The last write error.
        last: String,
    },
}

fn io<'a>(
    path: &'a Path,
    action: &'static str,
) -> impl FnOnce(std::io::Error) -> ResultsError + 'a {
    move |source| ResultsError::Io {
        path: path.to_path_buf(),
        action,
        source,
    }
}

/// One record of a results file.
#[derive(Debug, Clone, PartialEq)]
pub enum Record {
    /// On `/bridge/{id}/daf/events`, at the peak time.
    Event(Box<Event>),
    /// On `/bridge/{id}/daf/alerts`, at the alert time.
    Alert(Box<Alert>),
    /// On `/bridge/{id}/daf/evidence`, at the peak time of its event.
    Evidence(Box<Evidence>),
}

impl Record {
    fn time_ns(&self) -> u64 {
        match self {
            Record::Event(e) => e.peak_time_ns,
            Record::Alert(a) => a.time_ns,
            Record::Evidence(w) => w.peak_time_ns,
        }
    }
}

/// Writes `r` on its channel of a results file.
fn write_record(
    ch: &ResultChannels,
    w: &mut RecordingWriter,
    r: &Record,
) -> Result<(), RecordingError> {
    let t = r.time_ns();
    match r {
        Record::Event(e) => w.write_json(ch.events, t, e),
        Record::Alert(a) => w.write_json(ch.alerts, t, a),
        Record::Evidence(x) => w.write_json(ch.evidence, t, x),
    }
}

/// What [`ResultsDir::open`] found left behind.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Recovered {
    /// `.part` files turned into closed files.
    pub files: usize,
    /// Records they held.
    pub records: usize,
    /// Damage found at their ends (`file: reason`): the records before it were kept.
    pub damaged: Vec<String>,
}

/// The results directory in the status reply.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ResultsStatus {
    /// The directory.
    pub dir: String,
    /// The file being written.
    pub open_file: Option<String>,
    /// Files closed since the start (recovered ones included).
    pub files_closed: u64,
    /// Records written since the start.
    pub records_written: u64,
    /// Records waiting for the disk.
    pub held: usize,
    /// Records dropped because more than `max_held` were waiting.
    pub dropped_held: u64,
    /// The last write error while records are held.
    pub last_error: Option<String>,
}

struct Open {
    writer: RecordingWriter,
    channels: ResultChannels,
    part: PathBuf,
    first_time_ns: u64,
    opened: Instant,
    bytes: u64,
}

/// The results directory (see the module doc).
pub struct ResultsDir {
    dir: PathBuf,
    bridge: BridgeInfo,
    max_bytes: u64,
    max_age_ns: u64,
    max_held: usize,
    seq: u64,
    open: Option<Open>,
    /// Abandoned `.part` files to recover once the disk takes writes again.
    broken: Vec<PathBuf>,
    held: VecDeque<Record>,
    dropped_held: u64,
    last_error: Option<String>,
    files_closed: u64,
    records_written: u64,
}

impl std::fmt::Debug for ResultsDir {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ResultsDir")
            .field("dir", &self.dir)
            .field("seq", &self.seq)
            .field("held", &self.held.len())
            .finish_non_exhaustive()
    }
}

/// `{seq}` of a file name `{bridge}_{YYYYMMDDTHHMMSSZ}_{seq}.mcap[.part|.tmp]` of `bridge`
/// (not of a bridge whose id merely starts with `bridge`, e.g. `b1_x` for `b1`).
fn seq_of(name: &str, bridge: &str) -> Option<u64> {
    let rest = name.strip_prefix(bridge)?.strip_prefix('_')?;
    let (stem, ext) = rest.split_once(".mcap")?;
    if !matches!(ext, "" | ".part" | ".tmp") {
        return None;
    }
    let (time, seq) = stem.split_once('_')?;
    let t = time.as_bytes();
    let time_ok = t.len() == 16
        && t[8] == b'T'
        && t[15] == b'Z'
        && t[..8].iter().chain(&t[9..15]).all(u8::is_ascii_digit);
    if !time_ok || seq.is_empty() || !seq.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    seq.parse().ok()
}

/// `YYYYMMDDTHHMMSSZ` of ns since the Unix epoch.
fn compact_utc(t_ns: u64) -> String {
    let s = super::utc(t_ns);
    // 2026-01-01T00:00:00.123Z → 20260101T000000Z
    let digits: String = s[..19].chars().filter(|c| c.is_ascii_digit()).collect();
    format!("{}T{}Z", &digits[..8], &digits[8..])
}

fn sync_dir(dir: &Path) {
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
}

impl ResultsDir {
    /// Opens (or creates) the directory, recovers the `.part` files left by a crash, and
    /// continues the file sequence.
    pub fn open(
        dir: &Path,
        cfg: &ResultsConfig,
        bridge: &BridgeInfo,
    ) -> Result<(ResultsDir, Recovered), ResultsError> {
        std::fs::create_dir_all(dir).map_err(io(dir, "create the directory"))?;
        let mut seq = 0u64;
        let mut parts = Vec::new();
        for entry in std::fs::read_dir(dir).map_err(io(dir, "list the directory"))? {
            let entry = entry.map_err(io(dir, "list the directory"))?;
            let name = entry.file_name().to_string_lossy().into_owned();
            if let Some(s) = seq_of(&name, &bridge.id) {
                seq = seq.max(s + 1);
                if name.ends_with(".mcap.part") {
                    parts.push(entry.path());
                } else if name.ends_with(".mcap.tmp") {
                    // A recovery cut short: its .part is still there.
                    let _ = std::fs::remove_file(entry.path());
                }
            }
        }
        parts.sort();
        let mut r = ResultsDir {
            dir: dir.to_path_buf(),
            bridge: bridge.clone(),
            max_bytes: cfg.max_bytes.unwrap_or(DEFAULT_MAX_BYTES),
            max_age_ns: (cfg.max_age_s.unwrap_or(DEFAULT_MAX_AGE_S) * 1e9) as u64,
            max_held: cfg.max_held.unwrap_or(DEFAULT_MAX_HELD),
            seq,
            open: None,
            broken: Vec::new(),
            held: VecDeque::new(),
            dropped_held: 0,
            last_error: None,
            files_closed: 0,
            records_written: 0,
        };
        let mut rec = Recovered::default();
        for p in parts {
            let (n, damage) = r.recover(&p)?;
            rec.files += 1;
            rec.records += n;
            if let Some(d) = damage {
                tracing::warn!(place = %d, "results: damaged end of a crashed file; the records before it were kept");
                rec.damaged.push(d);
            }
        }
        Ok((r, rec))
    }

    /// The directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Records waiting for the disk.
    pub fn held(&self) -> usize {
        self.held.len()
    }

    /// For the status reply.
    pub fn status(&self) -> ResultsStatus {
        ResultsStatus {
            dir: self.dir.display().to_string(),
            open_file: self.open.as_ref().map(|o| o.part.display().to_string()),
            files_closed: self.files_closed,
            records_written: self.records_written,
            held: self.held.len(),
            dropped_held: self.dropped_held,
            last_error: self.last_error.clone(),
        }
    }

    /// Writes an event (see [`Self::write`]).
    pub fn event(&mut self, e: &Event) -> Result<(), ResultsError> {
        self.write(Record::Event(Box::new(e.clone())))
    }

    /// Writes an evidence window (see [`Self::write`]).
    pub fn evidence(&mut self, w: &Evidence) -> Result<(), ResultsError> {
        self.write(Record::Evidence(Box::new(w.clone())))
    }

    /// Writes an alert (see [`Self::write`]).
    pub fn alert(&mut self, a: &Alert) -> Result<(), ResultsError> {
        self.write(Record::Alert(Box::new(a.clone())))
    }

    /// Writes `r` after any held records. On an error the record is held (nothing is lost
    /// up to `max_held`) and the error returned.
    pub fn write(&mut self, r: Record) -> Result<(), ResultsError> {
        if self.held.is_empty() && self.broken.is_empty() {
            match self.try_write(&r) {
                Ok(()) => return Ok(()),
                Err(e) => {
                    self.hold(r);
                    return Err(self.failed(e));
                }
            }
        }
        self.hold(r);
        self.catch_up()
    }

    /// The agent's periodic call: writes what the disk refused before, and closes a file
    /// open longer than `max_age_s`.
    pub fn tick(&mut self) -> Result<(), ResultsError> {
        if !self.held.is_empty() || !self.broken.is_empty() {
            return self.catch_up();
        }
        let age_ns = self
            .open
            .as_ref()
            .map_or(0, |o| o.opened.elapsed().as_nanos() as u64);
        if self.open.is_some() && age_ns >= self.max_age_ns {
            if let Err(e) = self.close_open() {
                return Err(self.failed(e));
            }
        }
        Ok(())
    }

    /// Closes the open file and writes what is held; the error if records are left.
    pub fn finish(mut self) -> Result<(), ResultsError> {
        let res = self.catch_up().and_then(|()| self.close_open());
        if let Err(e) = res {
            return Err(ResultsError::Unwritten {
                dir: self.dir.clone(),
                held: self.held.len(),
                last: e.to_string(),
            });
        }
        Ok(())
    }

    fn failed(&mut self, e: ResultsError) -> ResultsError {
        self.last_error = Some(e.to_string());
        e
    }

    fn hold(&mut self, r: Record) {
        if self.held.len() >= self.max_held {
            self.held.pop_front();
            self.dropped_held += 1;
        }
        self.held.push_back(r);
    }

    /// Recovers the abandoned files, then writes the held records in order.
    fn catch_up(&mut self) -> Result<(), ResultsError> {
        let res = (|| {
            while let Some(p) = self.broken.first().cloned() {
                self.recover(&p)?;
                self.broken.remove(0);
            }
            while let Some(r) = self.held.front().cloned() {
                self.try_write(&r)?;
                self.held.pop_front();
            }
            Ok(())
        })();
        match res {
            Ok(()) => {
                if self.last_error.take().is_some() {
                    tracing::info!(dir = %self.dir.display(), "results directory writable again: every held record written");
                }
                Ok(())
            }
            Err(e) => Err(self.failed(e)),
        }
    }

    fn try_write(&mut self, r: &Record) -> Result<(), ResultsError> {
        let t = r.time_ns();
        if let Some(o) = &self.open {
            let full = o.bytes >= self.max_bytes;
            let old = t.saturating_sub(o.first_time_ns) >= self.max_age_ns;
            if full || old {
                self.close_open()?;
            }
        }
        if self.open.is_none() {
            self.open = Some(self.create(t)?);
        }
        let Some(o) = self.open.as_mut() else {
            return Ok(());
        };
        let res = write_record(&o.channels, &mut o.writer, r)
            .and_then(|()| o.writer.flush())
            // On the disk before the next record: a power cut keeps it.
            .and_then(|()| o.writer.sync_data());
        match res {
            Ok(()) => {
                // The file's size so far (header, schemas, one chunk per record).
                if let Ok(m) = std::fs::metadata(&o.part) {
                    o.bytes = m.len();
                }
                self.records_written += 1;
                Ok(())
            }
            Err(e) => {
                self.abandon_open();
                Err(e.into())
            }
        }
    }

    fn create(&mut self, first_time_ns: u64) -> Result<Open, ResultsError> {
        let name = format!(
            "{}_{}_{:06}.mcap.part",
            self.bridge.id,
            compact_utc(first_time_ns),
            self.seq
        );
        self.seq += 1;
        let part = self.dir.join(name);
        let made = (|| {
            let mut writer = RecordingWriter::create(&part, &self.bridge)?;
            let channels = ResultChannels::add(&mut writer, &self.bridge.id)?;
            writer.flush()?;
            Ok::<_, RecordingError>((writer, channels))
        })();
        match made {
            Ok((writer, channels)) => Ok(Open {
                writer,
                channels,
                part,
                first_time_ns,
                opened: Instant::now(),
                bytes: 0,
            }),
            Err(e) => {
                // Nothing of value in it: a header at most.
                let _ = std::fs::remove_file(&part);
                Err(e.into())
            }
        }
    }

    /// Closes the open file: summary, footer, fsync, rename to `.mcap`.
    fn close_open(&mut self) -> Result<(), ResultsError> {
        let Some(o) = self.open.take() else {
            return Ok(());
        };
        let closed = closed_name(&o.part);
        let part = o.part.clone();
        if let Err(e) = o.writer.finish_synced() {
            // Its records are in the .part up to the failure: recovered later.
            self.broken.push(part);
            return Err(e.into());
        }
        if let Err(e) = std::fs::rename(&part, &closed) {
            self.broken.push(part.clone());
            return Err(io(&part, "rename the closed file")(e));
        }
        sync_dir(&self.dir);
        self.files_closed += 1;
        tracing::info!(file = %closed.display(), "results file closed");
        Ok(())
    }

    /// Gives up the open file after a failed write; recovered once the disk takes writes.
    fn abandon_open(&mut self) {
        if let Some(o) = self.open.take() {
            // The writer's file refuses further bytes after the failure, so its Drop adds
            // nothing to the damaged tail.
            drop(o.writer);
            self.broken.push(o.part);
        }
    }

    /// Turns the `.part` file `part` into a closed file of the same name: its records up to
    /// the first damaged byte, through `.tmp` and a rename. A held record that made it into
    /// the file before its write failed is not written twice. The records kept and the
    /// damage found.
    fn recover(&mut self, part: &Path) -> Result<(usize, Option<String>), ResultsError> {
        let closed = closed_name(part);
        if closed.exists() {
            // Crashed between the rename of a recovery and the removal of its .part.
            std::fs::remove_file(part).map_err(io(part, "remove the recovered .part"))?;
            return Ok((0, None));
        }
        let (records, damage, bridge) = read_records(part, &self.bridge);
        // The record whose write failed is the oldest held one; it may still have reached
        // the file whole (the chunk written, a later step refused).
        let dup = matches!((self.held.front(), records.last()), (Some(h), Some(r)) if h == r);
        if !records.is_empty() {
            let tmp = part.with_extension("tmp");
            let write = || -> Result<(), ResultsError> {
                let mut w = RecordingWriter::create(&tmp, &bridge)?;
                let ch = ResultChannels::add(&mut w, &bridge.id)?;
                for r in &records {
                    write_record(&ch, &mut w, r)?;
                }
                w.finish_synced()?;
                Ok(())
            };
            if let Err(e) = write() {
                let _ = std::fs::remove_file(&tmp);
                return Err(e);
            }
            std::fs::rename(&tmp, &closed).map_err(io(&tmp, "rename the recovered file"))?;
            self.files_closed += 1;
        }
        std::fs::remove_file(part).map_err(io(part, "remove the recovered .part"))?;
        sync_dir(&self.dir);
        if dup {
            self.held.pop_front();
        }
        tracing::info!(file = %closed.display(), records = records.len(), "results: unfinished file recovered");
        Ok((records.len(), damage))
    }
}

/// `X.mcap` of `X.mcap.part`.
fn closed_name(part: &Path) -> PathBuf {
    part.with_extension("")
}

/// The results files of `bridge` in `dir` (closed `.mcap` and open `.mcap.part`), in their
/// sequence order (oldest first). A directory that does not exist has none.
pub fn files_of(dir: &Path, bridge: &str) -> Result<Vec<PathBuf>, ResultsError> {
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(io(dir, "list the directory")(e)),
    };
    let mut files = Vec::new();
    for entry in entries {
        let entry = entry.map_err(io(dir, "list the directory"))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        let Some(seq) = seq_of(&name, bridge) else {
            continue;
        };
        if name.ends_with(".mcap") || name.ends_with(".mcap.part") {
            files.push((seq, entry.path()));
        }
    }
    files.sort();
    Ok(files.into_iter().map(|(_, p)| p).collect())
}

/// The events, evidence windows and alerts of a results file up to its first damaged byte,
/// the damage (if any), and its bridge (`fallback` when it has none).
pub fn read_records(
    path: &Path,
    fallback: &BridgeInfo,
) -> (Vec<Record>, Option<String>, BridgeInfo) {
    let mut out = Vec::new();
    let mut reader = match RecordingReader::open(path) {
        Ok(r) => r,
        Err(e) => return (out, Some(e.to_string()), fallback.clone()),
    };
    let events_topic = keys::topic(&keys::events(&fallback.id));
    let alerts_topic = keys::topic(&keys::alerts(&fallback.id));
    let evidence_topic = keys::topic(&keys::evidence(&fallback.id));
    let mut damage = None;
    for item in reader.by_ref() {
        let item = match item {
            Ok(i) => i,
            Err(e) => {
                damage = Some(e.to_string());
                break;
            }
        };
        let Payload::Json(v) = item.payload else {
            continue;
        };
        let rec = if item.topic == events_topic {
            serde_json::from_value::<Event>(v).map(|e| Record::Event(Box::new(e)))
        } else if item.topic == alerts_topic {
            serde_json::from_value::<Alert>(v).map(|a| Record::Alert(Box::new(a)))
        } else if item.topic == evidence_topic {
            serde_json::from_value::<Evidence>(v).map(|w| Record::Evidence(Box::new(w)))
        } else {
            continue;
        };
        match rec {
            Ok(r) => out.push(r),
            Err(e) => {
                damage = Some(format!(
                    "{}: message {} on {}: {e}",
                    path.display(),
                    item.index,
                    item.topic
                ));
                break;
            }
        }
    }
    let bridge = reader.bridge().cloned().unwrap_or_else(|| fallback.clone());
    (out, damage, bridge)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::signal::AlertKind;

    const T0: u64 = 1_767_225_600_000_000_000; // 2026-01-01T00:00:00Z

    fn bridge() -> BridgeInfo {
        crate::signal::test_bridge(None)
    }

    fn ev(id: u64, t_s: u64) -> Record {
        let e = crate::signal::test_event(id, T0 + t_s * 1_000_000_000);
        Record::Event(Box::new(e))
    }

    fn evidence(id: u64, t_s: u64) -> Record {
        let series = |rate: f64, n: usize| crate::signal::evidence::EvidenceSeries {
            t0_ns: T0 + t_s * 1_000_000_000,
            period_ns: (1e9 / rate) as u64,
            rate_hz: rate,
            samples: (0..n).map(|i| i as f64 * 0.5).collect(),
        };
        Record::Evidence(Box::new(Evidence {
            bridge: bridge().id,
            event_id: id,
            peak_time_ns: T0 + t_s * 1_000_000_000 + 500_000_000,
            baseline_ue: 1.5,
            strain: series(100.0, 300),
            accel: series(200.0, 600),
        }))
    }

    fn alert(t_s: u64) -> Record {
        Record::Alert(Box::new(Alert {
            bridge: bridge().id,
            time_ns: T0 + t_s * 1_000_000_000,
            kind: AlertKind::Fault,
            event_id: None,
            daf: None,
            threshold_daf: None,
            message: format!("alert at {t_s} s"),
        }))
    }

    /// The closed `.mcap` files (sorted) and whether any `.part`/`.tmp` is left.
    fn files(dir: &Path) -> (Vec<PathBuf>, Vec<PathBuf>) {
        let mut closed = Vec::new();
        let mut other = Vec::new();
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "mcap") {
                closed.push(p);
            } else {
                other.push(p);
            }
        }
        closed.sort();
        (closed, other)
    }

    /// Every record of `file`, read with the strict reader to its end (summary and footer
    /// included: an error anywhere fails the test).
    fn read_all(file: &Path) -> Vec<Record> {
        let b = bridge();
        let mut r = RecordingReader::open(file).unwrap();
        let mut out = Vec::new();
        for item in r.by_ref() {
            let item = item.unwrap_or_else(|e| panic!("{}: {e}", file.display()));
            if let Payload::Json(v) = item.payload {
                if item.topic == keys::topic(&keys::events(&b.id)) {
                    out.push(Record::Event(Box::new(serde_json::from_value(v).unwrap())));
                } else if item.topic == keys::topic(&keys::evidence(&b.id)) {
                    out.push(Record::Evidence(Box::new(
                        serde_json::from_value(v).unwrap(),
                    )));
                } else {
                    out.push(Record::Alert(Box::new(serde_json::from_value(v).unwrap())));
                }
            }
        }
        assert_eq!(r.bridge(), Some(&b), "{}", file.display());
        out
    }

    fn all_records(dir: &Path) -> Vec<Record> {
        files(dir).0.iter().flat_map(|f| read_all(f)).collect()
    }

    #[test]
    fn files_rotate_by_size_and_every_closed_file_is_complete() {
        let tmp = tempfile::tempdir().unwrap();
        let cfg = ResultsConfig {
            max_bytes: Some(4000),
            ..ResultsConfig::default()
        };
        let (mut r, rec) = ResultsDir::open(tmp.path(), &cfg, &bridge()).unwrap();
        assert_eq!(rec, Recovered::default());
        let mut want = Vec::new();
        for k in 0..40 {
            let x = if k % 5 == 4 { alert(k) } else { ev(k, k) };
            r.write(x.clone()).unwrap();
            want.push(x);
        }
        r.finish().unwrap();
        let (closed, other) = files(tmp.path());
        assert!(other.is_empty(), "{other:?}");
        // The size of a file of one record: what a file may exceed the limit by, at most
        // (its last record and the summary).
        let one = tempfile::tempdir().unwrap();
        let (mut r1, _) = ResultsDir::open(one.path(), &cfg, &bridge()).unwrap();
        r1.write(ev(0, 0)).unwrap();
        r1.finish().unwrap();
        let single = std::fs::metadata(&files(one.path()).0[0]).unwrap().len();
        assert!(closed.len() >= 3, "{closed:?}");
        for (k, f) in closed.iter().enumerate() {
            let n = std::fs::metadata(f).unwrap().len();
            assert!(n <= 4000 + single, "{}: {n} bytes", f.display());
            if k + 1 < closed.len() {
                assert!(n >= 4000, "{}: closed at {n} bytes", f.display());
            }
        }
        assert_eq!(all_records(tmp.path()), want, "every record once, in order");
        let name = closed[0]
            .file_name()
            .unwrap()
            .to_string_lossy()
            .into_owned();
        assert_eq!(
            name,
            format!("{}_20260101T000000Z_000000.mcap", bridge().id)
        );
    }

    #[test]
    fn files_rotate_by_record_time_and_the_sequence_goes_on_after_a_restart() {
        let tmp = tempfile::tempdir().unwrap();
        let cfg = ResultsConfig {
            max_age_s: Some(60.0),
            ..ResultsConfig::default()
        };
        let (mut r, _) = ResultsDir::open(tmp.path(), &cfg, &bridge()).unwrap();
        // 0, 30, 59 s in one file; 60 and 100 in the next; 200 in a third.
        for (id, t) in [(0, 0), (1, 30), (2, 59), (3, 60), (4, 100), (5, 200)] {
            r.write(ev(id, t)).unwrap();
        }
        r.finish().unwrap();
        let counts: Vec<usize> = files(tmp.path())
            .0
            .iter()
            .map(|f| read_all(f).len())
            .collect();
        assert_eq!(counts, vec![3, 2, 1]);
        let (mut r, _) = ResultsDir::open(tmp.path(), &cfg, &bridge()).unwrap();
        r.write(ev(6, 300)).unwrap();
        r.finish().unwrap();
        let (closed, _) = files(tmp.path());
        assert_eq!(closed.len(), 4);
        assert!(
            closed[3].to_string_lossy().ends_with("_000003.mcap"),
            "{closed:?}"
        );
    }

    #[test]
    fn a_file_left_open_by_a_crash_is_recovered_on_start() {
        let tmp = tempfile::tempdir().unwrap();
        let cfg = ResultsConfig::default();
        let (mut r, _) = ResultsDir::open(tmp.path(), &cfg, &bridge()).unwrap();
        // Events, each followed by its evidence window.
        let want: Vec<Record> = (0..5).flat_map(|k| [ev(k, k), evidence(k, k)]).collect();
        for x in &want {
            r.write(x.clone()).unwrap();
        }
        // kill -9: no finish, no Drop.
        std::mem::forget(r);
        let (closed, other) = files(tmp.path());
        assert!(closed.is_empty());
        assert_eq!(other.len(), 1);
        assert!(other[0].to_string_lossy().ends_with(".mcap.part"));
        // Half a record more at the end, as a power cut mid-write leaves it.
        let mut bytes = std::fs::read(&other[0]).unwrap();
        bytes.extend_from_slice(&[0x06, 0x40, 0, 0]);
        std::fs::write(&other[0], &bytes).unwrap();

        let (r, rec) = ResultsDir::open(tmp.path(), &cfg, &bridge()).unwrap();
        assert_eq!((rec.files, rec.records), (1, 10));
        assert_eq!(rec.damaged.len(), 1, "{rec:?}");
        r.finish().unwrap();
        let (closed, other) = files(tmp.path());
        assert!(other.is_empty(), "{other:?}");
        assert_eq!(closed.len(), 1);
        assert_eq!(read_all(&closed[0]), want);
    }

    #[test]
    fn a_quiet_file_is_closed_on_the_tick_after_max_age() {
        let tmp = tempfile::tempdir().unwrap();
        let cfg = ResultsConfig {
            max_age_s: Some(0.05),
            ..ResultsConfig::default()
        };
        let (mut r, _) = ResultsDir::open(tmp.path(), &cfg, &bridge()).unwrap();
        r.write(ev(0, 0)).unwrap();
        r.tick().unwrap();
        assert!(files(tmp.path()).0.is_empty(), "closed too early");
        std::thread::sleep(std::time::Duration::from_millis(80));
        r.tick().unwrap();
        let (closed, other) = files(tmp.path());
        assert_eq!((closed.len(), other.len()), (1, 0));
        assert_eq!(r.status().files_closed, 1);
        assert_eq!(r.status().open_file, None);
    }

    #[test]
    fn only_this_bridges_files_count() {
        assert_eq!(seq_of("b1_20260101T000000Z_000007.mcap", "b1"), Some(7));
        assert_eq!(
            seq_of("b1_20260101T000000Z_000012.mcap.part", "b1"),
            Some(12)
        );
        assert_eq!(seq_of("b1_20260101T000000Z_000003.mcap.tmp", "b1"), Some(3));
        for other in [
            "b1_x_20260101T000000Z_000009.mcap",
            "b1_20260101T000000Z_000009.mcap.bak",
            "b1_2026010T000000Z_000009.mcap",
            "b1_20260101T000000Z_.mcap",
            "b10_20260101T000000Z_000009.mcap",
            "notes.txt",
        ] {
            assert_eq!(seq_of(other, "b1"), None, "{other}");
        }
        assert_eq!(compact_utc(T0 + 3_723_456_000_000), "20260101T010203Z");
    }

    #[test]
    fn bad_limits_are_named() {
        let cfg = ResultsConfig {
            max_bytes: Some(10),
            max_age_s: Some(f64::NAN),
            max_held: Some(0),
            ..ResultsConfig::default()
        };
        let errs: Vec<String> = cfg.validate().iter().map(|e| e.to_string()).collect();
        assert_eq!(errs.len(), 3, "{errs:?}");
        assert!(errs[0].contains("results.max_bytes"), "{errs:?}");
        assert!(errs[1].contains("results.max_age_s"), "{errs:?}");
        assert!(errs[2].contains("results.max_held"), "{errs:?}");
    }
}
