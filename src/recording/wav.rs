//! `--wav DIR`: each sensor channel as a 32-bit float mono WAV, `DIR/strain.wav` and
//! `DIR/accel.wav`, each with a JSON sidecar `DIR/strain.json` / `DIR/accel.json`:
//! `{"start_time_ns", "sample_rate_hz", "unit", "channel": "strain"|"accel", "bridge": {..}}`.
//!
//! Samples are stored as `f32` in the channel's unit (µε, m/s²): about 7 significant digits.
//!
//! # Gaps
//! A WAV file is one uninterrupted, uniformly sampled stream, and filling is not allowed, so
//! [`WavWriter::write_batch`] rejects a batch that does not start exactly where the previous
//! one ended (or has another period) with [`RecordingError::Gap`], writing nothing of it. The
//! writer stays usable: the caller may drop that batch and carry on, or finish this file and
//! start a new writer in another directory.
//!
//! # Sample rate
//! WAV headers carry an integer rate in Hz, the batches a period in ns. The rate is
//! `1e9 / period_ns`; it must round to an integer Hz within 1 ppm (1000 Hz, 2000 Hz, 3 Hz
//! with a 333 333 333 ns period, ...), else the writer refuses the batch. The sidecar keeps
//! the exact rate, and the reader checks both agree within 1 ppm.
//!
//! Both writer and reader check what they can and report it with the file's name; hound's
//! `Drop` finalizes a WAV but swallows errors, so call [`WavWriter::finish`].

use super::{channel_name, unit, RecordingError};
use crate::signal::{BridgeInfo, Channel, SampleBatch};
use serde::{Deserialize, Serialize};
use std::fs::File;
use std::io::{BufReader, BufWriter};
use std::path::{Path, PathBuf};

/// The JSON sidecar of a WAV file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WavSidecar {
    /// Time of the first sample, ns since the Unix epoch.
    pub start_time_ns: u64,
    /// Exact sample rate, Hz (`1e9 / period_ns`).
    pub sample_rate_hz: f64,
    /// Unit of the samples (`microstrain`, `m/s^2`).
    pub unit: String,
    /// Which sensor channel.
    pub channel: Channel,
    /// The instrumented bridge.
    pub bridge: BridgeInfo,
}

/// `DIR/strain.wav` or `DIR/accel.wav`.
pub fn wav_path(dir: &Path, channel: Channel) -> PathBuf {
    dir.join(format!("{}.wav", channel_name(channel)))
}

/// The sidecar of a WAV file: the same path with extension `json`.
pub fn sidecar_path(wav: &Path) -> PathBuf {
    wav.with_extension("json")
}

/// Samples a WAV file can hold (its data chunk size is a `u32` of bytes).
pub const MAX_SAMPLES: u64 = (u32::MAX as u64 - 64) / 4;

/// Relative tolerance between a rate and its integer-Hz WAV header value.
const RATE_TOLERANCE: f64 = 1e-6;

fn rate_matches(header_hz: u32, rate_hz: f64) -> bool {
    (header_hz as f64 - rate_hz).abs() <= RATE_TOLERANCE * rate_hz
}

fn spec(rate: u32) -> hound::WavSpec {
    hound::WavSpec {
        channels: 1,
        sample_rate: rate,
        bits_per_sample: 32,
        sample_format: hound::SampleFormat::Float,
    }
}

struct Open {
    writer: hound::WavWriter<BufWriter<File>>,
    start_time_ns: u64,
    period_ns: u64,
    samples: u64,
}

/// Writes one sensor channel as `DIR/{strain,accel}.wav` + sidecar. The files are created at
/// the first batch, which fixes the start time and the rate.
pub struct WavWriter {
    wav: PathBuf,
    channel: Channel,
    bridge: BridgeInfo,
    open: Option<Open>,
}

impl std::fmt::Debug for WavWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WavWriter")
            .field("wav", &self.wav)
            .field("channel", &self.channel)
            .field("samples", &self.samples())
            .finish_non_exhaustive()
    }
}

impl WavWriter {
    /// A writer of `channel` into `dir` (created if missing).
    pub fn create(
        dir: impl AsRef<Path>,
        channel: Channel,
        bridge: &BridgeInfo,
    ) -> Result<Self, RecordingError> {
        let dir = dir.as_ref();
        std::fs::create_dir_all(dir).map_err(|source| RecordingError::Io {
            file: dir.to_path_buf(),
            action: "create the WAV directory",
            source,
        })?;
        Ok(WavWriter {
            wav: wav_path(dir, channel),
            channel,
            bridge: bridge.clone(),
            open: None,
        })
    }

    /// The WAV file written.
    pub fn path(&self) -> &Path {
        &self.wav
    }

    /// Samples written so far.
    pub fn samples(&self) -> u64 {
        self.open.as_ref().map_or(0, |o| o.samples)
    }

    /// Appends a batch; it must continue the previous one exactly (module docs). Empty
    /// batches are ignored.
    pub fn write_batch(&mut self, batch: &SampleBatch) -> Result<(), RecordingError> {
        if batch.values.is_empty() {
            return Ok(());
        }
        let bad_sample = |i: usize| RecordingError::NonFiniteSample {
            file: self.wav.clone(),
            sample: self.samples() + i as u64,
            value: batch.values[i] as f32,
        };
        if let Some(i) = batch
            .values
            .iter()
            .position(|v| !v.is_finite() || v.abs() > f32::MAX as f64)
        {
            return Err(bad_sample(i));
        }
        let open = match &mut self.open {
            Some(open) => {
                let expected = open
                    .samples
                    .checked_mul(open.period_ns)
                    .and_then(|d| d.checked_add(open.start_time_ns));
                if expected != Some(batch.t0_ns) || batch.period_ns != open.period_ns {
                    return Err(RecordingError::Gap {
                        file: self.wav.clone(),
                        expected_t0_ns: expected.unwrap_or(u64::MAX),
                        expected_period_ns: open.period_ns,
                        got_t0_ns: batch.t0_ns,
                        got_period_ns: batch.period_ns,
                        samples: open.samples,
                    });
                }
                open
            }
            None => self.open.insert(self.start(batch)?),
        };
        if open.samples + batch.values.len() as u64 > MAX_SAMPLES {
            return Err(RecordingError::InvalidArgument {
                file: self.wav.clone(),
                what: "batch",
                reason: format!(
                    "the WAV file would exceed {MAX_SAMPLES} samples (4 GiB): start a new one"
                ),
            });
        }
        for &v in &batch.values {
            open.writer
                .write_sample(v as f32)
                .map_err(|source| RecordingError::Wav {
                    file: self.wav.clone(),
                    action: "writing samples",
                    source,
                })?;
        }
        open.samples += batch.values.len() as u64;
        Ok(())
    }

    /// Creates the WAV and its sidecar for a stream starting with `batch`.
    fn start(&self, batch: &SampleBatch) -> Result<Open, RecordingError> {
        let invalid = |reason: String| RecordingError::InvalidArgument {
            file: self.wav.clone(),
            what: "sample period",
            reason,
        };
        if batch.period_ns == 0 {
            return Err(invalid("period_ns is 0".into()));
        }
        let rate_hz = 1e9 / batch.period_ns as f64;
        let header = rate_hz.round();
        if !(1.0..=u32::MAX as f64).contains(&header) || !rate_matches(header as u32, rate_hz) {
            return Err(invalid(format!(
                "{} ns is {rate_hz} Hz, which a WAV header (integer Hz) cannot carry",
                batch.period_ns
            )));
        }
        let sidecar = WavSidecar {
            start_time_ns: batch.t0_ns,
            sample_rate_hz: rate_hz,
            unit: unit(self.channel).to_string(),
            channel: self.channel,
            bridge: self.bridge.clone(),
        };
        let sidecar_file = sidecar_path(&self.wav);
        let json =
            serde_json::to_vec_pretty(&sidecar).map_err(|source| RecordingError::Sidecar {
                file: sidecar_file.clone(),
                source,
            })?;
        std::fs::write(&sidecar_file, json).map_err(|source| RecordingError::Io {
            file: sidecar_file,
            action: "write the WAV sidecar",
            source,
        })?;
        let writer =
            hound::WavWriter::create(&self.wav, spec(header as u32)).map_err(|source| {
                RecordingError::Wav {
                    file: self.wav.clone(),
                    action: "creating the file",
                    source,
                }
            })?;
        Ok(Open {
            writer,
            start_time_ns: batch.t0_ns,
            period_ns: batch.period_ns,
            samples: 0,
        })
    }

    /// Finalizes the WAV header; returns the samples written. A writer that got no samples
    /// creates no files.
    pub fn finish(self) -> Result<u64, RecordingError> {
        let Some(open) = self.open else {
            return Ok(0);
        };
        open.writer
            .finalize()
            .map_err(|source| RecordingError::Wav {
                file: self.wav.clone(),
                action: "finalizing the header",
                source,
            })?;
        Ok(open.samples)
    }
}

/// Both sensor channels of a `--wav DIR` export.
#[derive(Debug)]
pub struct WavExport {
    strain: WavWriter,
    accel: WavWriter,
}

impl WavExport {
    /// Writers of `DIR/strain.wav` and `DIR/accel.wav` (`dir` is created if missing).
    pub fn create(dir: impl AsRef<Path>, bridge: &BridgeInfo) -> Result<Self, RecordingError> {
        Ok(WavExport {
            strain: WavWriter::create(dir.as_ref(), Channel::Strain, bridge)?,
            accel: WavWriter::create(dir.as_ref(), Channel::Accel, bridge)?,
        })
    }

    /// Appends a batch of `channel` (see [`WavWriter::write_batch`]).
    pub fn write_batch(
        &mut self,
        channel: Channel,
        batch: &SampleBatch,
    ) -> Result<(), RecordingError> {
        match channel {
            Channel::Strain => self.strain.write_batch(batch),
            Channel::Accel => self.accel.write_batch(batch),
        }
    }

    /// Finishes both files; returns the samples written (strain, accel).
    pub fn finish(self) -> Result<(u64, u64), RecordingError> {
        let strain = self.strain.finish()?;
        let accel = self.accel.finish()?;
        Ok((strain, accel))
    }
}

/// Reads a WAV + sidecar back as [`SampleBatch`]es of at most `batch_len` samples (the last
/// may be shorter); an iterator of `Result<SampleBatch, RecordingError>` that stops after the
/// first error. Samples are yielded as stored, NaN and infinities included (a foreign file may
/// hold them; [`WavWriter`] never writes them): they are single bad samples, not a reason to
/// lose the rest of the file.
pub struct WavReader {
    wav: PathBuf,
    sidecar: WavSidecar,
    samples: hound::WavIntoSamples<BufReader<File>, f32>,
    period_ns: u64,
    batch_len: usize,
    next: u64,
    total: u64,
    done: bool,
    /// An error met after some samples of a batch: yielded after that batch.
    failed: Option<RecordingError>,
}

impl std::fmt::Debug for WavReader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WavReader")
            .field("wav", &self.wav)
            .field("sidecar", &self.sidecar)
            .field("next", &self.next)
            .field("total", &self.total)
            .finish_non_exhaustive()
    }
}

impl WavReader {
    /// Opens `DIR/{strain,accel}.wav`.
    pub fn open_channel(
        dir: impl AsRef<Path>,
        channel: Channel,
        batch_len: usize,
    ) -> Result<Self, RecordingError> {
        Self::open(wav_path(dir.as_ref(), channel), batch_len)
    }

    /// Opens a WAV file and its sidecar (`.json` beside it). Errors: missing or invalid
    /// sidecar, a format other than 32-bit float mono, a rate mismatch between the header and
    /// the sidecar, `batch_len` 0.
    pub fn open(wav: impl AsRef<Path>, batch_len: usize) -> Result<Self, RecordingError> {
        let wav = wav.as_ref().to_path_buf();
        if batch_len == 0 {
            return Err(RecordingError::InvalidArgument {
                file: wav,
                what: "batch length",
                reason: "must be at least 1 sample".into(),
            });
        }
        let sidecar_file = sidecar_path(&wav);
        let text = match std::fs::read(&sidecar_file) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(RecordingError::MissingSidecar {
                    wav,
                    sidecar: sidecar_file,
                })
            }
            Err(source) => {
                return Err(RecordingError::Io {
                    file: sidecar_file,
                    action: "read the WAV sidecar",
                    source,
                })
            }
        };
        let sidecar: WavSidecar =
            serde_json::from_slice(&text).map_err(|source| RecordingError::Sidecar {
                file: sidecar_file,
                source,
            })?;
        let reader = hound::WavReader::open(&wav).map_err(|source| RecordingError::Wav {
            file: wav.clone(),
            action: "opening the file",
            source,
        })?;
        let spec = reader.spec();
        if spec.sample_format != hound::SampleFormat::Float
            || spec.bits_per_sample != 32
            || spec.channels != 1
        {
            return Err(RecordingError::WavFormat {
                file: wav,
                expected: "32-bit float, 1 channel",
                found: format!(
                    "{}-bit {}, {} channel(s)",
                    spec.bits_per_sample,
                    match spec.sample_format {
                        hound::SampleFormat::Float => "float",
                        hound::SampleFormat::Int => "integer",
                    },
                    spec.channels
                ),
            });
        }
        if !rate_matches(spec.sample_rate, sidecar.sample_rate_hz) {
            return Err(RecordingError::RateMismatch {
                file: wav,
                header_hz: spec.sample_rate,
                sidecar_hz: sidecar.sample_rate_hz,
            });
        }
        // The rate is within 1 ppm of an integer >= 1, so the period is at least 1 ns.
        let period_ns = (1e9 / sidecar.sample_rate_hz).round() as u64;
        let total = u64::from(reader.duration());
        Ok(WavReader {
            wav,
            sidecar,
            samples: reader.into_samples(),
            period_ns,
            batch_len,
            next: 0,
            total,
            done: false,
            failed: None,
        })
    }

    /// The sidecar.
    pub fn sidecar(&self) -> &WavSidecar {
        &self.sidecar
    }

    /// Samples in the file (from its header).
    pub fn len(&self) -> u64 {
        self.total
    }

    /// Whether the file holds no samples.
    pub fn is_empty(&self) -> bool {
        self.total == 0
    }

    /// Sample period, ns.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    fn batch(&mut self) -> Result<Option<SampleBatch>, RecordingError> {
        let first = self.next;
        let t0_ns = first
            .checked_mul(self.period_ns)
            .and_then(|d| d.checked_add(self.sidecar.start_time_ns))
            .ok_or_else(|| RecordingError::InvalidArgument {
                file: self.wav.clone(),
                what: "sidecar start_time_ns",
                reason: format!("the time of sample {first} overflows u64 nanoseconds"),
            })?;
        let mut values = Vec::with_capacity(
            self.batch_len
                .min(self.total.saturating_sub(first) as usize),
        );
        for s in self.samples.by_ref().take(self.batch_len) {
            let v = match s {
                Ok(v) => v,
                Err(source) => {
                    let e = RecordingError::WavRead {
                        file: self.wav.clone(),
                        sample: self.next,
                        total: self.total,
                        source,
                    };
                    if values.is_empty() {
                        return Err(e);
                    }
                    // The samples read before the damage are yielded first.
                    self.failed = Some(e);
                    break;
                }
            };
            // Non-finite samples are passed on: the consumer rejects and counts them one by
            // one (the agent's pipeline does), and the rest of the file is still read.
            values.push(f64::from(v));
            self.next += 1;
        }
        if values.is_empty() {
            return Ok(None);
        }
        Ok(Some(SampleBatch {
            t0_ns,
            period_ns: self.period_ns,
            values,
        }))
    }
}

impl Iterator for WavReader {
    type Item = Result<SampleBatch, RecordingError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        if let Some(e) = self.failed.take() {
            self.done = true;
            return Some(Err(e));
        }
        match self.batch() {
            Ok(Some(b)) => Some(Ok(b)),
            Ok(None) => {
                self.done = true;
                None
            }
            Err(e) => {
                self.done = true;
                Some(Err(e))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recording::test_util::bridge;

    fn batch(k: u64, n: usize) -> SampleBatch {
        SampleBatch {
            t0_ns: 1_000_000_000 + k * n as u64 * 1_000_000,
            period_ns: 1_000_000,
            values: (0..n)
                .map(|i| ((k as usize * n + i) as f64 * 0.25) - 3.0)
                .collect(),
        }
    }

    #[test]
    fn round_trip_both_channels_with_other_batch_size() {
        let dir = tempfile::tempdir().unwrap();
        let b = bridge();
        let mut ex = WavExport::create(dir.path(), &b).unwrap();
        for k in 0..10 {
            ex.write_batch(Channel::Strain, &batch(k, 7)).unwrap();
            ex.write_batch(Channel::Accel, &batch(k, 7)).unwrap();
        }
        assert_eq!(ex.finish().unwrap(), (70, 70));
        for channel in [Channel::Strain, Channel::Accel] {
            let r = WavReader::open_channel(dir.path(), channel, 16).unwrap();
            assert_eq!(r.len(), 70);
            assert_eq!(r.period_ns(), 1_000_000);
            let s = r.sidecar().clone();
            assert_eq!(s.channel, channel);
            assert_eq!(s.bridge, b);
            assert_eq!(s.start_time_ns, 1_000_000_000);
            assert_eq!(s.sample_rate_hz, 1000.0);
            assert_eq!(s.unit, unit(channel));
            let batches: Vec<SampleBatch> = r.map(|b| b.unwrap()).collect();
            assert_eq!(
                batches.iter().map(|b| b.values.len()).collect::<Vec<_>>(),
                vec![16, 16, 16, 16, 6]
            );
            let values: Vec<f64> = batches.iter().flat_map(|b| b.values.clone()).collect();
            let expected: Vec<f64> = (0..10).flat_map(|k| batch(k, 7).values).collect();
            assert_eq!(values, expected, "quarter steps are exact in f32");
            for (j, b) in batches.iter().enumerate() {
                assert_eq!(b.t0_ns, 1_000_000_000 + j as u64 * 16 * 1_000_000);
            }
        }
        // The sidecar has the documented keys.
        let v: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.path().join("strain.json")).unwrap())
                .unwrap();
        for k in [
            "start_time_ns",
            "sample_rate_hz",
            "unit",
            "channel",
            "bridge",
        ] {
            assert!(v.get(k).is_some(), "{k}");
        }
        assert_eq!(v["channel"], "strain");
        assert_eq!(v["bridge"]["id"], "b1");
    }

    #[test]
    fn gaps_and_bad_values_are_errors_and_writer_goes_on() {
        let dir = tempfile::tempdir().unwrap();
        let mut w = WavWriter::create(dir.path(), Channel::Strain, &bridge()).unwrap();
        w.write_batch(&batch(0, 5)).unwrap();
        let e = w.write_batch(&batch(2, 5)).unwrap_err();
        assert!(
            matches!(
                e,
                RecordingError::Gap {
                    expected_t0_ns: 1_005_000_000,
                    got_t0_ns: 1_010_000_000,
                    samples: 5,
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("strain.wav"), "{e}");
        let mut other_period = batch(1, 5);
        other_period.period_ns = 2_000_000;
        assert!(matches!(
            w.write_batch(&other_period),
            Err(RecordingError::Gap { .. })
        ));
        let mut nan = batch(1, 5);
        nan.values[3] = f64::NAN;
        assert!(matches!(
            w.write_batch(&nan),
            Err(RecordingError::NonFiniteSample { sample: 8, .. })
        ));
        w.write_batch(&batch(1, 5)).unwrap();
        assert_eq!(w.finish().unwrap(), 10);
        assert_eq!(
            WavReader::open(dir.path().join("strain.wav"), 3)
                .unwrap()
                .count(),
            4
        );
    }

    #[test]
    fn non_finite_samples_are_read_as_they_are_and_the_rest_too() {
        let dir = tempfile::tempdir().unwrap();
        let mut w = WavWriter::create(dir.path(), Channel::Strain, &bridge()).unwrap();
        w.write_batch(&batch(0, 10)).unwrap();
        w.finish().unwrap();
        // A foreign writer put NaN and -inf in: patch samples 3 and 4 of the data chunk.
        let wav = dir.path().join("strain.wav");
        let mut bytes = std::fs::read(&wav).unwrap();
        let data = bytes.windows(4).position(|w| w == b"data").unwrap() + 8;
        bytes[data + 12..data + 16].copy_from_slice(&f32::NAN.to_le_bytes());
        bytes[data + 16..data + 20].copy_from_slice(&f32::NEG_INFINITY.to_le_bytes());
        std::fs::write(&wav, bytes).unwrap();
        let got: Vec<SampleBatch> = WavReader::open(&wav, 4)
            .unwrap()
            .map(|b| b.unwrap())
            .collect();
        let values: Vec<f64> = got.iter().flat_map(|b| b.values.clone()).collect();
        assert_eq!(values.len(), 10);
        assert!(values[3].is_nan() && values[4] == f64::NEG_INFINITY);
        let want = batch(0, 10).values;
        for i in (0..10).filter(|i| ![3, 4].contains(i)) {
            assert_eq!(values[i], want[i]);
        }
    }

    #[test]
    fn truncated_wav_yields_every_sample_before_the_cut_then_names_the_sample() {
        let dir = tempfile::tempdir().unwrap();
        let mut w = WavWriter::create(dir.path(), Channel::Strain, &bridge()).unwrap();
        w.write_batch(&batch(0, 10)).unwrap();
        w.finish().unwrap();
        let wav = dir.path().join("strain.wav");
        let bytes = std::fs::read(&wav).unwrap();
        // Cut in the middle of sample 7.
        std::fs::write(&wav, &bytes[..bytes.len() - 4 * 3 - 2]).unwrap();
        let got: Vec<_> = WavReader::open(&wav, 4).unwrap().collect();
        assert_eq!(got.len(), 3, "{got:?}");
        let values: Vec<f64> = got[..2]
            .iter()
            .flat_map(|b| b.as_ref().unwrap().values.clone())
            .collect();
        assert_eq!(values, batch(0, 10).values[..6]);
        let e = got[2].as_ref().unwrap_err();
        assert!(
            matches!(
                e,
                RecordingError::WavRead {
                    sample: 6,
                    total: 10,
                    ..
                }
            ),
            "{e}"
        );
        assert!(
            e.to_string().contains("strain.wav: cannot read sample 6"),
            "{e}"
        );
    }

    #[test]
    fn rates_a_header_cannot_carry_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let mut w = WavWriter::create(dir.path(), Channel::Accel, &bridge()).unwrap();
        let mut b = batch(0, 3);
        b.period_ns = 3_000_000; // 333.33 Hz
        assert!(matches!(
            w.write_batch(&b),
            Err(RecordingError::InvalidArgument { .. })
        ));
        b.period_ns = 0;
        assert!(matches!(
            w.write_batch(&b),
            Err(RecordingError::InvalidArgument { .. })
        ));
        b.period_ns = 333_333_333; // 3.000000003 Hz: within 1 ppm of 3 Hz
        w.write_batch(&b).unwrap();
        assert_eq!(w.finish().unwrap(), 3);
        let r = WavReader::open_channel(dir.path(), Channel::Accel, 10).unwrap();
        assert_eq!(r.period_ns(), 333_333_333);
        // No batches, no files.
        let empty = tempfile::tempdir().unwrap();
        let w = WavWriter::create(empty.path(), Channel::Strain, &bridge()).unwrap();
        assert_eq!(w.finish().unwrap(), 0);
        assert!(!empty.path().join("strain.wav").exists());
    }

    #[test]
    fn reader_errors_missing_sidecar_rate_mismatch_int_format() {
        let dir = tempfile::tempdir().unwrap();
        let mut w = WavWriter::create(dir.path(), Channel::Strain, &bridge()).unwrap();
        w.write_batch(&batch(0, 4)).unwrap();
        w.finish().unwrap();
        let wav = dir.path().join("strain.wav");
        let side = dir.path().join("strain.json");
        assert!(matches!(
            WavReader::open(&wav, 0),
            Err(RecordingError::InvalidArgument { .. })
        ));

        // Rate mismatch.
        let good = std::fs::read(&side).unwrap();
        let mut s: WavSidecar = serde_json::from_slice(&good).unwrap();
        s.sample_rate_hz = 500.0;
        std::fs::write(&side, serde_json::to_vec(&s).unwrap()).unwrap();
        let e = WavReader::open(&wav, 4).unwrap_err();
        assert!(
            matches!(
                e,
                RecordingError::RateMismatch {
                    header_hz: 1000,
                    sidecar_hz: 500.0,
                    ..
                }
            ),
            "{e}"
        );

        // Not a sidecar.
        std::fs::write(&side, b"{\"start_time_ns\": 1}").unwrap();
        let e = WavReader::open(&wav, 4).unwrap_err();
        assert!(matches!(e, RecordingError::Sidecar { .. }), "{e}");
        assert!(e.to_string().contains("strain.json"), "{e}");

        // Missing sidecar.
        std::fs::remove_file(&side).unwrap();
        let e = WavReader::open(&wav, 4).unwrap_err();
        assert!(matches!(e, RecordingError::MissingSidecar { .. }), "{e}");
        assert!(e.to_string().contains("strain.json"), "{e}");

        // 16-bit integer WAV with a valid sidecar.
        std::fs::write(&side, &good).unwrap();
        let mut iw = hound::WavWriter::create(
            &wav,
            hound::WavSpec {
                channels: 1,
                sample_rate: 1000,
                bits_per_sample: 16,
                sample_format: hound::SampleFormat::Int,
            },
        )
        .unwrap();
        iw.write_sample(3i16).unwrap();
        iw.finalize().unwrap();
        let e = WavReader::open(&wav, 4).unwrap_err();
        assert!(matches!(e, RecordingError::WavFormat { .. }), "{e}");

        // Not a WAV at all, and a truncated one.
        std::fs::write(&wav, b"not a wav file").unwrap();
        assert!(matches!(
            WavReader::open(&wav, 4),
            Err(RecordingError::Wav { .. })
        ));
    }

    #[test]
    fn truncated_wav_data_is_an_error_after_the_complete_samples() {
        let dir = tempfile::tempdir().unwrap();
        let mut w = WavWriter::create(dir.path(), Channel::Strain, &bridge()).unwrap();
        w.write_batch(&batch(0, 100)).unwrap();
        w.finish().unwrap();
        let wav = dir.path().join("strain.wav");
        let bytes = std::fs::read(&wav).unwrap();
        std::fs::write(&wav, &bytes[..bytes.len() - 42]).unwrap();
        let results: Vec<_> = WavReader::open(&wav, 30).unwrap().collect();
        assert!(results[0].is_ok() && results[1].is_ok());
        // 42 bytes short: the last 10 samples and half of sample 89; 0..89 are all yielded.
        let n: usize = results
            .iter()
            .filter_map(|r| r.as_ref().ok())
            .map(|b| b.values.len())
            .sum();
        assert_eq!(n, 89);
        assert!(
            matches!(
                results.last(),
                Some(Err(RecordingError::WavRead { sample: 89, .. }))
            ),
            "{results:?}"
        );
    }
}

#[cfg(test)]
mod sweep {
    use super::*;
    use crate::recording::test_util::bridge;

    #[test]
    fn damaged_wav_files_give_errors_not_panics() {
        let dir = tempfile::tempdir_in("/dev/shm")
            .or_else(|_| tempfile::tempdir())
            .unwrap();
        let mut w = WavWriter::create(dir.path(), Channel::Strain, &bridge()).unwrap();
        w.write_batch(&SampleBatch {
            t0_ns: 0,
            period_ns: 1_000_000,
            values: (0..20).map(f64::from).collect(),
        })
        .unwrap();
        w.finish().unwrap();
        let wav = dir.path().join("strain.wav");
        let bytes = std::fs::read(&wav).unwrap();
        let read = |b: &[u8]| {
            std::fs::write(&wav, b).unwrap();
            match WavReader::open(&wav, 7) {
                Err(_) => 0,
                Ok(r) => r.take(100).count(),
            }
        };
        for cut in 0..bytes.len() {
            read(&bytes[..cut]);
        }
        for at in 0..bytes.len() {
            for x in [0x01u8, 0x80, 0xff] {
                let mut d = bytes.clone();
                d[at] ^= x;
                read(&d);
            }
        }
    }
}
