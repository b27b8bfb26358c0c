//! Modal tracking: the bridge's first natural frequency and damping ratio from the free
//! vibration each vehicle leaves behind, a robust running fn that the DLS can use instead of
//! the configured one, and stiffness-drift alerts.
//!
//! # Why
//! The Dynamic Load Signature divides by fn^k (Eq. 8.4, k = 2), so a 5 % error in fn is a
//! 10 % error in the dynamic moment; and a lasting drop of fn is the classic sign of lost
//! stiffness (Eq. 8.5: `fn = π/(2L²)·√(EI/μ)`, so fn ∝ √EI and a 5 % loss of EI lowers fn
//! by 2.5 %).
//!
//! # The tail
//! After a vehicle's event ends (strain below `hysteresis × threshold` for `hold_s`: the
//! last axle has left), the midspan acceleration is a free decay, mostly of mode 1. The tail
//! starts at that instant (`end_ns − post_trigger_s + tail_delay_s`) and ends after
//! `max_tail_s`, or `guard_s` before the next vehicle triggers the detector, whichever comes
//! first. Events flagged `truncated` leave no tail.
//!
//! # The fit ([`super::decay::fit_free_decay`])
//! One damped sinusoid per tail (module [`super::decay`]).
//!
//! Faster than [`FIT_RATE_HZ`], the tail is first averaged in blocks of `⌊fs/200 Hz⌋`
//! samples: a moving mean is linear and time-invariant, so a damped sinusoid stays one with
//! the same fn and ζ (only its amplitude and phase change, by < 0.5 % below 10 Hz), while
//! white sensor noise falls by the square root of the block. Without it a 1 kHz MEMS
//! accelerometer would have a residual √5 times that of 200 Hz and fail the SNR test more
//! often with more data (issue 13).
//!
//! Quality: the tail length in cycles, the SNR (initial amplitude `√(A² + B²)` over the
//! residual RMS, dB), the fit's relative fn standard error, and ζ in (0, `max_damping_ratio`).
//! A tail failing any limit is rejected with its reason ([`Rejection`]).
//!
//! # The tracked fn ([`ModalTracker`])
//! The median of the last `window` accepted tails, with the standard error of a median
//! `1.2533·1.4826·MAD/√n`. It replaces the configured fn in Eq. 8.4 (and in the strain-only
//! low-pass) once `min_tails` are in, when `use_tracked_fn` is on; every event says which
//! fn it used (`fn_source`: `configured` or `tracked`).
//!
//! # Temperature
//! With a `bridge/{id}/temperature` stream (°C), each tail carries the latest temperature at
//! its start. At the end of the baseline tails the fractional fn change per °C, `k`, is
//! `fn_per_degc` if set, else the least-squares slope of fn on T over those tails divided by
//! their mean fn (when they span at least `min_temperature_span_c`), with the reference
//! `T_ref` their mean temperature. From then on every tail is brought to `T_ref`,
//! `fn/(1 + k·(T − T_ref))`: the drift test compares the median of those with the baseline,
//! and the DLS gets that median brought back to the latest temperature. Without a stream (or
//! without enough temperature span) nothing is compensated.
//!
//! # Drift alerts
//! The baseline is `baseline_fn_hz` if set, else the median of the first `baseline_tails`
//! accepted tails (learned at commissioning, so a wrongly configured fn is not a "drift").
//! When the tracked fn is outside `baseline·(1 ± drift_band_fraction)` for `drift_debounce`
//! consecutive accepted tails, one [`AlertKind::FnDrift`] alert is raised; the next one only
//! after the tracked fn has been back inside the band for `drift_debounce` tails. So one
//! lasting change gives exactly one alert.

use super::align::AccelHistory;
use super::decay::{fit_free_decay, TailFit};
use super::detect::DetectedEvent;
use crate::agent::{s_to_ns, Flag, NS_PER_S};
use crate::check::{Checker, ConfigError};
use crate::signal::{Alert, AlertKind};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Why a tail's estimate was not used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Rejection {
    /// The tail is shorter than `min_cycles` (the next vehicle came too soon).
    TooShort,
    /// The acceleration over the tail could not be read (not received, evicted, gap).
    NoAccel,
    /// No spectral peak inside the search band.
    NoPeak,
    /// SNR below `min_snr_db`.
    LowSnr,
    /// fn standard error above `max_fn_rel_std`.
    Uncertain,
    /// ζ outside (0, `max_damping_ratio`).
    Damping,
}

/// What happened to one event's tail.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TailRecord {
    /// The event whose tail it is.
    pub event_id: u64,
    /// Tail start (strain clock), ns.
    pub start_ns: u64,
    /// Tail end, ns.
    pub end_ns: u64,
    /// The fit, when there was one.
    pub fit: Option<TailFit>,
    /// Why it was not used, if it was not.
    pub rejected: Option<Rejection>,
}

/// Default search band around the reference fn, as a fraction of it.
pub const DEFAULT_SEARCH_BAND_FRACTION: f64 = 0.3;
/// Default delay of the tail start after the detector's end of the event, s. The end (strain
/// below the end level for `hold_s`) comes 0.1–0.6 s *before* a BD7's last axle leaves a 30 m
/// span at 40–110 km/h (its light last axles barely strain the deck near the support), and a
/// tail that starts with an axle on has a forced part that moved fn by up to 1.5 % and ζ by
/// up to 0.02; 1 s later the tail is free (and mode 3, ζ ≈ 6 %, has decayed).
pub const DEFAULT_TAIL_DELAY_S: f64 = 1.0;
/// Default longest tail analysed, s.
pub const DEFAULT_MAX_TAIL_S: f64 = 10.0;
/// Default margin between the tail's end and the next vehicle's trigger, s.
pub const DEFAULT_GUARD_S: f64 = 3.0;
/// Default minimum tail length, cycles of fn.
pub const DEFAULT_MIN_CYCLES: f64 = 6.0;
/// Tails sampled faster than this are block-averaged down to at most it before the fit, Hz.
pub const FIT_RATE_HZ: f64 = 200.0;

/// The mean of each whole block of `q` samples (the tail's last partial block dropped).
fn block_mean(values: &[f64], q: usize) -> Vec<f64> {
    values
        .chunks_exact(q)
        .map(|c| c.iter().sum::<f64>() / q as f64)
        .collect()
}

/// Default minimum SNR, dB.
pub const DEFAULT_MIN_SNR_DB: f64 = 12.0;
/// Default largest relative fn standard error of one tail.
pub const DEFAULT_MAX_FN_REL_STD: f64 = 0.005;
/// Default largest damping ratio accepted.
pub const DEFAULT_MAX_DAMPING_RATIO: f64 = 0.2;
/// Default number of recent accepted tails the tracked fn is the median of.
pub const DEFAULT_WINDOW: usize = 15;
/// Default accepted tails before the tracked fn replaces the configured one.
pub const DEFAULT_MIN_TAILS: usize = 5;
/// Default accepted tails whose median is the learned baseline.
pub const DEFAULT_BASELINE_TAILS: usize = 15;
/// Default half-width of the drift band around the baseline, fraction (5 % EI → 2.5 % fn).
pub const DEFAULT_DRIFT_BAND_FRACTION: f64 = 0.015;
/// Default consecutive accepted tails outside (or back inside) the band to change state.
pub const DEFAULT_DRIFT_DEBOUNCE: usize = 3;
/// Default smallest temperature span of the baseline tails for fitting fn's temperature
/// coefficient, °C.
pub const DEFAULT_MIN_TEMPERATURE_SPAN_C: f64 = 2.0;
/// Temperature samples kept (one hour at 1 Hz).
const TEMPERATURES_KEPT: usize = 3600;
/// Tail records kept for reports.
pub const RECORDS_KEPT: usize = 4096;

/// `[modal]`: fn and damping from each vehicle's free-vibration tail (module doc).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModalConfig {
    /// Estimate fn and damping from every tail, track fn, raise drift alerts.
    pub enabled: bool,
    /// Use the tracked fn in Eq. 8.4 (and the strain-only low-pass) instead of the
    /// configured fn, once `min_tails` tails are in (needs `enabled`).
    pub use_tracked_fn: bool,
    /// fn is searched within `fn_ref·(1 ± fraction)`, fn_ref the configured fn (0 < f < 1).
    pub search_band_fraction: f64,
    /// The tail starts this long after the strain is back at baseline, s (≥ 0).
    pub tail_delay_s: f64,
    /// Longest tail analysed, s (> 0).
    pub max_tail_s: f64,
    /// The tail ends this long before the next vehicle triggers the detector, s (≥ 0).
    pub guard_s: f64,
    /// Shorter tails (in cycles of fn) are rejected (> 0).
    pub min_cycles: f64,
    /// Tails with an SNR (initial amplitude / residual RMS) below this are rejected, dB.
    pub min_snr_db: f64,
    /// Tails whose fn standard error exceeds this fraction of fn are rejected (> 0).
    pub max_fn_rel_std: f64,
    /// Tails with a damping ratio outside (0, this) are rejected (0 < v < 1).
    pub max_damping_ratio: f64,
    /// The tracked fn is the median of this many recent accepted tails (≥ 1).
    pub window: usize,
    /// Accepted tails before the tracked fn is used (1 ≤ n ≤ window).
    pub min_tails: usize,
    /// Baseline fn for drift alerts, Hz (> 0). Unset: the median of the first
    /// `baseline_tails` accepted tails.
    pub baseline_fn_hz: Option<f64>,
    /// Accepted tails that make the learned baseline (≥ 1).
    pub baseline_tails: usize,
    /// Drift alert when the tracked fn leaves `baseline·(1 ± this)` (0 < v < 1).
    pub drift_band_fraction: f64,
    /// Consecutive accepted tails outside the band before the alert, and back inside
    /// before it can fire again (≥ 1).
    pub drift_debounce: usize,
    /// Fractional fn change per °C of deck temperature (`bridge/{id}/temperature`), for the
    /// temperature-compensated baseline. Unset: fitted by least squares over the baseline
    /// tails, if they span at least `min_temperature_span_c`; else no compensation.
    pub fn_per_degc: Option<f64>,
    /// Smallest temperature span of the baseline tails to fit `fn_per_degc` from, °C (> 0).
    pub min_temperature_span_c: f64,
}

impl Default for ModalConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            use_tracked_fn: true,
            search_band_fraction: DEFAULT_SEARCH_BAND_FRACTION,
            tail_delay_s: DEFAULT_TAIL_DELAY_S,
            max_tail_s: DEFAULT_MAX_TAIL_S,
            guard_s: DEFAULT_GUARD_S,
            min_cycles: DEFAULT_MIN_CYCLES,
            min_snr_db: DEFAULT_MIN_SNR_DB,
            max_fn_rel_std: DEFAULT_MAX_FN_REL_STD,
            max_damping_ratio: DEFAULT_MAX_DAMPING_RATIO,
            window: DEFAULT_WINDOW,
            min_tails: DEFAULT_MIN_TAILS,
            baseline_fn_hz: None,
            baseline_tails: DEFAULT_BASELINE_TAILS,
            drift_band_fraction: DEFAULT_DRIFT_BAND_FRACTION,
            drift_debounce: DEFAULT_DRIFT_DEBOUNCE,
            fn_per_degc: None,
            min_temperature_span_c: DEFAULT_MIN_TEMPERATURE_SPAN_C,
        }
    }
}

impl ModalConfig {
    /// Every out-of-range value, each with its `modal.` key.
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checker::section("modal");
        let mut check = |key: &str, v: f64, ok: bool, allowed: &str| c.check(key, v, ok, allowed);
        let frac = |v: f64| v > 0.0 && v < 1.0;
        check(
            "search_band_fraction",
            self.search_band_fraction,
            frac(self.search_band_fraction),
            "in (0, 1)",
        );
        check(
            "tail_delay_s",
            self.tail_delay_s,
            self.tail_delay_s >= 0.0,
            ">= 0",
        );
        check("max_tail_s", self.max_tail_s, self.max_tail_s > 0.0, "> 0");
        check("guard_s", self.guard_s, self.guard_s >= 0.0, ">= 0");
        check("min_cycles", self.min_cycles, self.min_cycles > 0.0, "> 0");
        check("min_snr_db", self.min_snr_db, true, "finite");
        check(
            "max_fn_rel_std",
            self.max_fn_rel_std,
            self.max_fn_rel_std > 0.0,
            "> 0",
        );
        check(
            "max_damping_ratio",
            self.max_damping_ratio,
            frac(self.max_damping_ratio),
            "in (0, 1)",
        );
        check("window", self.window as f64, self.window >= 1, ">= 1");
        check(
            "min_tails",
            self.min_tails as f64,
            self.min_tails >= 1 && self.min_tails <= self.window,
            &format!("in 1..=modal.window = {}", self.window),
        );
        if let Some(f) = self.baseline_fn_hz {
            check("baseline_fn_hz", f, f > 0.0, "> 0");
        }
        check(
            "baseline_tails",
            self.baseline_tails as f64,
            self.baseline_tails >= 1,
            ">= 1",
        );
        check(
            "drift_band_fraction",
            self.drift_band_fraction,
            frac(self.drift_band_fraction),
            "in (0, 1)",
        );
        if let Some(k) = self.fn_per_degc {
            check("fn_per_degc", k, k.abs() < 0.1, "in (-0.1, 0.1)");
        }
        check(
            "min_temperature_span_c",
            self.min_temperature_span_c,
            self.min_temperature_span_c > 0.0,
            "> 0",
        );
        check(
            "drift_debounce",
            self.drift_debounce as f64,
            self.drift_debounce >= 1,
            ">= 1",
        );
        c.into_errors()
    }
}

/// Which fn an event's DLS used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FnSource {
    /// The configured (or recorded) bridge fn.
    Configured,
    /// The tracked fn of [`ModalTracker`].
    Tracked,
}

impl FnSource {
    /// The string carried in `Event::fn_source`.
    pub fn as_str(self) -> &'static str {
        match self {
            FnSource::Configured => "configured",
            FnSource::Tracked => "tracked",
        }
    }
}

/// Where the drift detector stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DriftState {
    /// Learning the baseline (or modal tracking off).
    Learning,
    /// Tracked fn inside the band.
    Normal,
    /// Tracked fn outside the band; the alert has been raised.
    Drifted,
}

/// The modal part of the status reply.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModalStatus {
    /// Tails analysed.
    pub tails: u64,
    /// Tails accepted.
    pub tails_accepted: u64,
    /// Tails rejected, by reason.
    pub tails_rejected: std::collections::BTreeMap<Rejection, u64>,
    /// Tracked fn (median of the window), Hz.
    pub tracked_fn_hz: Option<f64>,
    /// Its standard error, Hz.
    pub tracked_fn_std_hz: Option<f64>,
    /// Median damping ratio over the window.
    pub tracked_damping_ratio: Option<f64>,
    /// Baseline fn for drift, Hz (configured or learned).
    pub baseline_fn_hz: Option<f64>,
    /// Drift state.
    pub drift_state: DriftState,
    /// Drift alerts raised.
    pub drift_alerts: u64,
    /// Temperature compensation in force: fractional fn change per °C and the reference
    /// temperature (°C) of the baseline; `None` without a temperature stream.
    pub temperature_compensation: Option<(f64, f64)>,
    /// Latest deck temperature, °C.
    pub temperature_c: Option<f64>,
    /// The latest accepted fit.
    pub last_fit: Option<TailFit>,
}

#[derive(Debug, Clone)]
struct PendingTail {
    event_id: u64,
    start_ns: u64,
    /// First trigger of the detector after the event, ns.
    next_trigger_ns: Option<u64>,
}

/// Tails → fits → tracked fn → drift alerts, for one bridge.
#[derive(Debug, Clone)]
pub struct ModalTracker {
    cfg: ModalConfig,
    bridge_id: String,
    configured_fn_hz: f64,
    post_trigger_ns: u64,
    pending: VecDeque<PendingTail>,
    was_open: bool,
    last_trigger_ns: Option<u64>,
    /// (fn, ζ, temperature at the tail) of the window.
    accepted: VecDeque<(f64, f64, Option<f64>)>,
    /// (fn, temperature) of the baseline tails.
    learning: Vec<(f64, Option<f64>)>,
    temperatures: VecDeque<(u64, f64)>,
    /// (fn per °C, reference °C).
    compensation: Option<(f64, f64)>,
    /// Median of the window at the reference temperature.
    reference_median: Option<f64>,
    baseline_fn_hz: Option<f64>,
    drift: DriftState,
    streak: usize,
    records: VecDeque<TailRecord>,
    alerts: Vec<Alert>,
    status: ModalStatus,
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

impl ModalTracker {
    /// For a bridge whose configured fn is `configured_fn_hz`; the detector keeps
    /// `post_trigger_s` after an event's end (the tail starts before that).
    pub fn new(
        cfg: &ModalConfig,
        bridge_id: &str,
        configured_fn_hz: f64,
        post_trigger_s: f64,
    ) -> Self {
        Self {
            cfg: cfg.clone(),
            bridge_id: bridge_id.to_string(),
            configured_fn_hz,
            post_trigger_ns: s_to_ns(post_trigger_s),
            pending: VecDeque::new(),
            was_open: false,
            last_trigger_ns: None,
            accepted: VecDeque::new(),
            learning: Vec::new(),
            temperatures: VecDeque::new(),
            compensation: None,
            reference_median: None,
            baseline_fn_hz: cfg.baseline_fn_hz,
            drift: if cfg.baseline_fn_hz.is_some() {
                DriftState::Normal
            } else {
                DriftState::Learning
            },
            streak: 0,
            records: VecDeque::new(),
            alerts: Vec::new(),
            status: ModalStatus {
                tails: 0,
                tails_accepted: 0,
                tails_rejected: Default::default(),
                tracked_fn_hz: None,
                tracked_fn_std_hz: None,
                tracked_damping_ratio: None,
                baseline_fn_hz: cfg.baseline_fn_hz,
                drift_state: DriftState::Learning,
                drift_alerts: 0,
                temperature_compensation: None,
                temperature_c: None,
                last_fit: None,
            },
        }
    }

    /// A deck temperature batch, °C. Non-finite values are ignored.
    pub fn on_temperature(&mut self, b: &crate::signal::SampleBatch) {
        if !self.cfg.enabled {
            return;
        }
        for (i, &v) in b.values.iter().enumerate() {
            let Some(t) = crate::agent::batch_time_ns(b, i) else {
                continue;
            };
            if !v.is_finite() || self.temperatures.back().is_some_and(|&(t0, _)| t <= t0) {
                continue;
            }
            if self.temperatures.len() == TEMPERATURES_KEPT {
                self.temperatures.pop_front();
            }
            self.temperatures.push_back((t, v));
            self.status.temperature_c = Some(v);
        }
    }

    /// The latest temperature at or before `t_ns` (the newest one if all are later).
    fn temperature_at(&self, t_ns: u64) -> Option<f64> {
        let i = self.temperatures.partition_point(|&(t, _)| t <= t_ns);
        match i {
            0 => self.temperatures.front().map(|p| p.1),
            _ => Some(self.temperatures[i - 1].1),
        }
    }

    /// fn factor at temperature `t_c` relative to the baseline's reference temperature.
    fn temperature_factor(&self, t_c: Option<f64>) -> f64 {
        match (self.compensation, t_c) {
            (Some((k, t_ref)), Some(t)) => 1.0 + k * (t - t_ref),
            _ => 1.0,
        }
    }

    /// End of the baseline tails: the temperature coefficient (configured, or fitted when
    /// the tails span enough temperature), its reference, and the learned baseline.
    fn learn_baseline(&mut self) {
        let temps: Vec<f64> = self.learning.iter().filter_map(|p| p.1).collect();
        if temps.len() == self.learning.len() && !temps.is_empty() {
            let n = temps.len() as f64;
            let t_mean = temps.iter().sum::<f64>() / n;
            let f_mean = self.learning.iter().map(|p| p.0).sum::<f64>() / n;
            let span = temps.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
                - temps.iter().cloned().fold(f64::INFINITY, f64::min);
            let k = match self.cfg.fn_per_degc {
                Some(k) => Some(k),
                None if span >= self.cfg.min_temperature_span_c => {
                    let (mut sxy, mut sxx) = (0.0, 0.0);
                    for &(f, t) in &self.learning {
                        let dt = t.unwrap_or(t_mean) - t_mean;
                        sxy += (f - f_mean) * dt;
                        sxx += dt * dt;
                    }
                    Some(sxy / sxx / f_mean)
                }
                None => None,
            };
            if let Some(k) = k {
                self.compensation = Some((k, t_mean));
                tracing::info!(
                    fn_per_degc = k,
                    reference_c = t_mean,
                    "modal temperature compensation"
                );
            }
        }
        if self.baseline_fn_hz.is_none() {
            let mut v: Vec<f64> = self
                .learning
                .iter()
                .map(|p| p.0 / self.temperature_factor(p.1))
                .collect();
            let b = median(&mut v);
            self.baseline_fn_hz = Some(b);
            self.drift = DriftState::Normal;
            tracing::info!(baseline_fn_hz = b, "modal baseline learned");
        }
    }

    /// Whether tails are analysed at all.
    pub fn enabled(&self) -> bool {
        self.cfg.enabled
    }

    /// The fn for the next event's DLS, and where it comes from. With temperature
    /// compensation it is the median of the compensated tails brought to the latest
    /// temperature.
    pub fn fn_for_event(&self) -> (f64, FnSource) {
        match self.status.tracked_fn_hz {
            Some(f)
                if self.cfg.enabled
                    && self.cfg.use_tracked_fn
                    && self.accepted.len() >= self.cfg.min_tails =>
            {
                let now = self
                    .temperatures
                    .back()
                    .map(|p| p.1)
                    .or_else(|| self.accepted.back().and_then(|a| a.2));
                let f = match self.reference_median {
                    Some(m) if self.compensation.is_some() => m * self.temperature_factor(now),
                    _ => f,
                };
                (f, FnSource::Tracked)
            }
            _ => (self.configured_fn_hz, FnSource::Configured),
        }
    }

    /// Status snapshot.
    pub fn status(&self) -> ModalStatus {
        let mut s = self.status.clone();
        s.baseline_fn_hz = self.baseline_fn_hz;
        s.drift_state = self.drift;
        s
    }

    /// What happened to the recent tails (at most [`RECORDS_KEPT`]), oldest first.
    pub fn records(&self) -> impl Iterator<Item = &TailRecord> {
        self.records.iter()
    }

    /// Drift alerts raised since the last call.
    pub fn take_alerts(&mut self) -> Vec<Alert> {
        std::mem::take(&mut self.alerts)
    }

    /// After each strain batch: whether the detector has an event open, and the newest
    /// strain time. A new opening cuts every pending tail.
    pub fn on_strain(&mut self, detector_open: bool, last_strain_ns: Option<u64>) {
        if !self.cfg.enabled {
            return;
        }
        if detector_open && !self.was_open {
            if let Some(t) = last_strain_ns {
                self.last_trigger_ns = Some(t);
                for p in self.pending.iter_mut() {
                    if p.next_trigger_ns.is_none()
                        && t > p.start_ns.saturating_sub(self.post_trigger_ns)
                    {
                        p.next_trigger_ns = Some(t);
                    }
                }
            }
        }
        self.was_open = detector_open;
    }

    /// A vehicle's event was emitted as `event_id`: its tail is queued (not for
    /// `truncated` events). `detector_open`: whether the next event is already open.
    pub fn on_event(&mut self, ev: &DetectedEvent, event_id: u64, detector_open: bool) {
        if !self.cfg.enabled || ev.flags.contains(&Flag::Truncated) {
            return;
        }
        let start_ns = ev
            .end_ns
            .saturating_sub(self.post_trigger_ns)
            .saturating_add(s_to_ns(self.cfg.tail_delay_s));
        let next_trigger_ns = if detector_open {
            self.last_trigger_ns.filter(|&t| t > ev.peak_time_ns)
        } else {
            None
        };
        self.pending.push_back(PendingTail {
            event_id,
            start_ns,
            next_trigger_ns,
        });
    }

    /// Analyses every pending tail whose acceleration is in (or that waited long enough,
    /// or all at the end of the stream).
    pub fn poll(
        &mut self,
        accel: &AccelHistory,
        last_strain_ns: Option<u64>,
        wait_ns: u64,
        end_of_stream: bool,
    ) {
        while let Some(p) = self.pending.front().cloned() {
            let mut end = p.start_ns.saturating_add(s_to_ns(self.cfg.max_tail_s));
            if let Some(t) = p.next_trigger_ns {
                end = end.min(t.saturating_sub(s_to_ns(self.cfg.guard_s)));
            }
            let waited = last_strain_ns.is_some_and(|t| t >= end.saturating_add(wait_ns));
            // Without a next trigger yet, wait until the strain is `guard_s` past the end, so
            // that a vehicle arriving just after it still cuts the tail.
            let guard_seen = p.next_trigger_ns.is_some()
                || last_strain_ns
                    .is_some_and(|t| t >= end.saturating_add(s_to_ns(self.cfg.guard_s)));
            if !(end_of_stream || waited || accel.covers(end) && guard_seen) {
                break;
            }
            self.pending.pop_front();
            self.analyse(p.event_id, p.start_ns, end, accel);
        }
    }

    fn analyse(&mut self, event_id: u64, start_ns: u64, end_ns: u64, accel: &AccelHistory) {
        let c = &self.cfg;
        let fn_ref = self.configured_fn_hz;
        let mut record = TailRecord {
            event_id,
            start_ns,
            end_ns,
            fit: None,
            rejected: None,
        };
        let min_len_ns = s_to_ns(c.min_cycles / fn_ref);
        let result = if end_ns <= start_ns || end_ns - start_ns < min_len_ns {
            Err(Rejection::TooShort)
        } else {
            match accel.window(start_ns, end_ns, start_ns) {
                Err(_) => Err(Rejection::NoAccel),
                Ok(w) if w.values.len() < 16 || w.period_ns == 0 => Err(Rejection::NoAccel),
                Ok(w) => {
                    let fs_raw = NS_PER_S / w.period_ns as f64;
                    let q = ((fs_raw / FIT_RATE_HZ).floor() as usize).max(1);
                    let fs = fs_raw / q as f64;
                    let averaged;
                    let values: &[f64] = if q > 1 {
                        averaged = block_mean(&w.values, q);
                        &averaged
                    } else {
                        &w.values
                    };
                    let band = (
                        fn_ref * (1.0 - c.search_band_fraction),
                        (fn_ref * (1.0 + c.search_band_fraction)).min(0.45 * fs),
                    );
                    match fit_free_decay(values, fs, band) {
                        Err(_) => Err(Rejection::NoAccel),
                        Ok(None) => Err(Rejection::NoPeak),
                        Ok(Some(f)) => {
                            record.fit = Some(f);
                            if f.cycles < c.min_cycles {
                                Err(Rejection::TooShort)
                            } else if f.snr_db.is_nan() || f.snr_db < c.min_snr_db {
                                Err(Rejection::LowSnr)
                            } else if !f.fn_std_hz.is_finite()
                                || f.fn_std_hz > c.max_fn_rel_std * f.fn_hz
                            {
                                Err(Rejection::Uncertain)
                            } else if !(f.damping_ratio > 0.0
                                && f.damping_ratio < c.max_damping_ratio)
                            {
                                Err(Rejection::Damping)
                            } else if !(band.0..=band.1).contains(&f.fn_hz) {
                                Err(Rejection::NoPeak)
                            } else {
                                Ok(f)
                            }
                        }
                    }
                }
            }
        };
        self.status.tails += 1;
        match result {
            Ok(f) => {
                self.status.tails_accepted += 1;
                self.status.last_fit = Some(f);
                let t_c = self.temperature_at(start_ns);
                self.accept(f, t_c, event_id, end_ns);
            }
            Err(r) => {
                record.rejected = Some(r);
                *self.status.tails_rejected.entry(r).or_default() += 1;
                tracing::debug!(event_id, reason = ?r, "modal tail rejected");
            }
        }
        if self.records.len() == RECORDS_KEPT {
            self.records.pop_front();
        }
        self.records.push_back(record);
    }

    fn accept(&mut self, f: TailFit, temp_c: Option<f64>, event_id: u64, time_ns: u64) {
        let c = self.cfg.clone();
        if self.accepted.len() == c.window {
            self.accepted.pop_front();
        }
        self.accepted.push_back((f.fn_hz, f.damping_ratio, temp_c));
        if self.learning.len() < c.baseline_tails {
            self.learning.push((f.fn_hz, temp_c));
            if self.learning.len() == c.baseline_tails {
                self.learn_baseline();
            }
        }
        // fn brought to the baseline's reference temperature (no-op without compensation).
        let mut fns: Vec<f64> = self
            .accepted
            .iter()
            .map(|a| a.0 / self.temperature_factor(a.2))
            .collect();
        let mut zs: Vec<f64> = self.accepted.iter().map(|a| a.1).collect();
        let med = median(&mut fns);
        let mut dev: Vec<f64> = fns.iter().map(|v| (v - med).abs()).collect();
        let mad = median(&mut dev);
        let n = fns.len() as f64;
        let now = self.temperature_factor(temp_c);
        self.reference_median = Some(med);
        self.status.tracked_fn_hz = Some(med * now);
        self.status.tracked_fn_std_hz = Some(1.2533 * 1.4826 * mad / n.sqrt() * now);
        self.status.tracked_damping_ratio = Some(median(&mut zs));
        self.status.temperature_compensation = self.compensation;
        tracing::debug!(
            event_id,
            fn_hz = f.fn_hz,
            damping = f.damping_ratio,
            tracked_fn_hz = med * now,
            "modal tail accepted"
        );
        let Some(base) = self.baseline_fn_hz else {
            return;
        };
        if self.accepted.len() < c.min_tails {
            return;
        }
        let rel = med / base - 1.0;
        let outside = rel.abs() > c.drift_band_fraction;
        match (self.drift, outside) {
            (DriftState::Normal, true) | (DriftState::Drifted, false) => self.streak += 1,
            _ => self.streak = 0,
        }
        if self.streak >= c.drift_debounce {
            self.streak = 0;
            if self.drift == DriftState::Normal {
                self.drift = DriftState::Drifted;
                self.status.drift_alerts += 1;
                let sd = self.status.tracked_fn_std_hz.unwrap_or(f64::NAN);
                let alert = Alert {
                    bridge: self.bridge_id.clone(),
                    time_ns,
                    kind: AlertKind::FnDrift,
                    event_id: Some(event_id),
                    daf: None,
                    threshold_daf: None,
                    message: format!(
                        "tracked fn {med:.4} Hz (± {sd:.4}) is {:+.2} % from the baseline {base:.4} Hz, outside the ±{:.2} % band for {} tails: possible stiffness change (EI ∝ fn², {:+.1} %)",
                        100.0 * rel,
                        100.0 * c.drift_band_fraction,
                        c.drift_debounce,
                        100.0 * ((med / base).powi(2) - 1.0)
                    ),
                };
                tracing::warn!(tracked_fn_hz = med, baseline_fn_hz = base, "fn drift alert");
                self.alerts.push(alert);
            } else {
                self.drift = DriftState::Normal;
                tracing::info!(
                    tracked_fn_hz = med,
                    baseline_fn_hz = base,
                    "fn back inside the drift band"
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn config_validation_names_every_key() {
        assert!(ModalConfig::default().validate().is_empty());
        let bad = ModalConfig {
            search_band_fraction: 1.5,
            max_tail_s: 0.0,
            window: 3,
            min_tails: 4,
            baseline_fn_hz: Some(-1.0),
            drift_debounce: 0,
            ..Default::default()
        };
        let keys: Vec<String> = bad
            .validate()
            .into_iter()
            .map(|e| match e {
                ConfigError::OutOfRange { key, .. } => key,
                other => panic!("{other}"),
            })
            .collect();
        assert_eq!(
            keys,
            [
                "modal.search_band_fraction",
                "modal.max_tail_s",
                "modal.min_tails",
                "modal.baseline_fn_hz",
                "modal.drift_debounce"
            ]
        );
    }

    #[test]
    fn block_averaging_keeps_fn_and_damping_and_lowers_white_noise() {
        // A 1 kHz free decay at 4.1 Hz, ζ = 0.03, plus a deterministic ±5 mm/s² alternation
        // (white-like, at Nyquist): block means of 5 keep fn and ζ to 1e-4 (the moving mean
        // is linear and time-invariant) and remove the alternation but for the odd block.
        let (fs, f, z): (f64, f64, f64) = (1000.0, 4.1, 0.03);
        let w = 2.0 * PI * f;
        let wd = w * (1.0 - z * z).sqrt();
        let x: Vec<f64> = (0..4000)
            .map(|i| {
                let t = i as f64 / fs;
                0.05 * (-z * w * t).exp() * (wd * t).cos()
            })
            .collect();
        let q = (fs / FIT_RATE_HZ).floor() as usize;
        assert_eq!(q, 5);
        let y = block_mean(&x, q);
        assert_eq!(y.len(), 800);
        let fit = fit_free_decay(&y, fs / q as f64, (3.0, 5.0))
            .unwrap()
            .unwrap();
        assert!((fit.fn_hz - f).abs() < 1e-4 * f, "{}", fit.fn_hz);
        assert!(
            (fit.damping_ratio - z).abs() < 1e-4,
            "{}",
            fit.damping_ratio
        );
        let noise: Vec<f64> = (0..4000)
            .map(|i| if i % 2 == 0 { 5e-3 } else { -5e-3 })
            .collect();
        let m = block_mean(&noise, q);
        assert!(m.iter().all(|v| (v.abs() - 1e-3).abs() < 1e-12), "{m:?}");
    }

    fn tracker(cfg: ModalConfig) -> ModalTracker {
        ModalTracker::new(&cfg, "b1", 3.39, 2.0)
    }

    fn fit(fn_hz: f64) -> TailFit {
        TailFit {
            fn_hz,
            fn_std_hz: 0.001,
            damping_ratio: 0.03,
            damping_std: 0.001,
            amplitude_mps2: 0.02,
            residual_rms_mps2: 0.001,
            snr_db: 26.0,
            duration_s: 5.0,
            cycles: 17.0,
            coarse_fn_hz: fn_hz,
        }
    }

    #[test]
    fn median_tracks_and_one_lasting_step_gives_one_alert() {
        let cfg = ModalConfig {
            enabled: true,
            ..Default::default()
        };
        let mut t = tracker(cfg.clone());
        // Before min_tails: the configured fn.
        assert_eq!(t.fn_for_event(), (3.39, FnSource::Configured));
        let mut alerts_at = Vec::new();
        // 40 tails at 3.30 ± 0.3 % (alternating), one outlier, then 40 at 2.5 % lower.
        for k in 0..80u64 {
            let base = if k < 40 { 3.30 } else { 3.30 * 0.975 };
            let jitter = if k % 2 == 0 { 1.003 } else { 0.997 };
            let v = if k == 20 { 4.0 } else { base * jitter };
            t.accept(fit(v), None, k, k);
            if !t.take_alerts().is_empty() {
                alerts_at.push(k);
            }
            if k == 4 {
                let (f, s) = t.fn_for_event();
                assert_eq!(s, FnSource::Tracked);
                assert!((f / 3.30 - 1.0).abs() < 0.004, "{f}");
            }
        }
        // Baseline learned from the first 15 (outlier-free) tails; the median flips after
        // 8 post-step tails, plus 3 to debounce.
        let st = t.status();
        assert!((st.baseline_fn_hz.unwrap() / 3.30 - 1.0).abs() < 0.004);
        assert_eq!(alerts_at.len(), 1, "{alerts_at:?}");
        assert!((40..=40 + 8 + 3).contains(&alerts_at[0]), "{alerts_at:?}");
        assert_eq!(st.drift_state, DriftState::Drifted);
        assert!((st.tracked_fn_hz.unwrap() / (3.30 * 0.975) - 1.0).abs() < 0.004);
        // Without a step, no alert at all.
        let mut t = tracker(cfg.clone());
        for k in 0..80u64 {
            t.accept(
                fit(3.30 * if k % 2 == 0 { 1.004 } else { 0.996 }),
                None,
                k,
                k,
            );
        }
        assert!(t.take_alerts().is_empty());
        assert_eq!(t.status().drift_state, DriftState::Normal);
        // Tracking off: always the configured fn.
        let mut t = tracker(ModalConfig {
            use_tracked_fn: false,
            ..cfg
        });
        for k in 0..10 {
            t.accept(fit(3.30), None, k, k);
        }
        assert_eq!(t.fn_for_event(), (3.39, FnSource::Configured));
    }

    #[test]
    fn temperature_compensation_is_learned_and_keeps_the_drift_quiet() {
        // fn −0.3 %/°C around 15 °C, the deck cycling 15 ± 8 °C over 40 tails: ±2.4 %.
        let temp = |k: u64| 15.0 + 8.0 * (2.0 * PI * k as f64 / 40.0).sin();
        let fn_at = |k: u64| 3.30 * (1.0 - 0.003 * (temp(k) - 15.0));
        let run = |cfg: ModalConfig| {
            let mut t = tracker(cfg);
            let mut alerts = 0;
            for k in 0..120u64 {
                t.accept(fit(fn_at(k)), Some(temp(k)), k, k);
                alerts += t.take_alerts().len();
            }
            (t, alerts)
        };
        let on = ModalConfig {
            enabled: true,
            ..Default::default()
        };
        // Not compensated (the baseline tails must span 100 °C to fit the coefficient).
        let (_, alerts) = run(ModalConfig {
            min_temperature_span_c: 100.0,
            ..on.clone()
        });
        assert!(alerts >= 1, "the temperature swing alone crosses the band");
        let (t, alerts) = run(on.clone());
        assert_eq!(alerts, 0);
        let (k, t_ref) = t.status().temperature_compensation.unwrap();
        assert!((k + 0.003).abs() < 2e-4, "{k}");
        // The baseline is fn at the reference temperature (the baseline tails' mean).
        let want = 3.30 * (1.0 - 0.003 * (t_ref - 15.0));
        assert!((t.status().baseline_fn_hz.unwrap() / want - 1.0).abs() < 1e-3);
        // The DLS fn follows the temperature: at the last tail's temperature.
        let (f, _) = t.fn_for_event();
        assert!(
            (f / fn_at(119) - 1.0).abs() < 0.002,
            "{f} vs {}",
            fn_at(119)
        );
        assert!(t_ref > 5.0 && t_ref < 25.0);
        // A configured coefficient is used as given.
        let (t, _) = run(ModalConfig {
            fn_per_degc: Some(-0.002),
            ..on
        });
        assert_eq!(t.status().temperature_compensation.unwrap().0, -0.002);
    }

    #[test]
    fn modal_section_is_checked_and_old_events_read_as_configured() {
        let cfg: ModalConfig =
            toml::from_str("enabled = true\nwindow = 0\nmin_tails = 0\n").unwrap();
        let errs: Vec<String> = cfg.validate().iter().map(|e| e.to_string()).collect();
        assert_eq!(
            errs,
            [
                "modal.window must be >= 1, got 0",
                "modal.min_tails must be in 1..=modal.window = 0, got 0"
            ]
        );
        assert!(toml::from_str::<ModalConfig>("enabeld = true\n").is_err());
        let old = r#"{"bridge":"b1","event_id":1,"start_time_ns":0,"end_time_ns":0,
            "peak_time_ns":0,"strain_peak_ue":1.0,"baseline_ue":0.0,"accel_at_peak_mps2":null,
            "total_moment_nm":1.0,"dynamic_moment_nm":null,"static_moment_nm":null,"daf":null,
            "daf_strain_only":null,"fn_hz":3.0,"estimator":"dls","flags":[]}"#;
        let e: crate::signal::Event = serde_json::from_str(old).unwrap();
        assert_eq!(e.fn_source, FnSource::Configured.as_str());
    }
}
