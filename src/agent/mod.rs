//! The synchronous core of the edge agent: align → detect → estimate, driven by
//! [`pipeline::Pipeline`].
//!
//! Everything here is a plain `&mut self` state machine with no runtime and no I/O, so it
//! can be fed sample by sample in tests; the async sources and sinks live outside.
//!
//! The method is thesis Section 8.6: a midspan soffit strain gauge gives the instant and
//! value of the maximum total moment, `M_total = E·I·ε/c` (Eq. 8.6, DOMAIN.md §1 signs); the
//! midspan acceleration at that instant goes into the Dynamic Load Signature
//! `M_dyn = a·(v̈ − b)/fn^k` (Eq. 8.4); `DAF = M_total/(M_total − M_dyn)` (Eq. 8.7).
//!
//! - [`config`]: the TOML configuration and its validation (all errors at once).
//! - [`align`]: acceleration history, interpolation at a strain instant, clock offset.
//! - [`detect`]: strain event detector (baseline, trigger, hysteresis, pre/post buffers).
//! - [`filter`]: zero-phase Butterworth filtering (forward–backward biquads).
//! - [`estimate`]: Eq. 8.6/8.4/8.7 and the strain-only (B-WIM style) second estimate.
//! - [`pipeline`]: batches in, [`crate::signal::Event`]s out, with counters.

pub mod align;
pub mod config;
pub mod detect;
pub mod estimate;
pub mod filter;
pub mod pipeline;

/// Conditions attached to an event (its `flags`, as snake_case strings).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Flag {
    /// More than one distinct vehicle hump inside one event (see [`detect`]).
    MultiplePresence,
    /// A strain sample inside the event reached the configured saturation limit.
    Saturation,
    /// Strain samples are missing inside the event (spacing > 1.5 periods).
    Gap,
    /// The stream ended (or the event hit its maximum duration) while the event was open.
    Truncated,
    /// `M_total − M_dyn ≤ 0`: Eq. 8.7 is undefined.
    StaticMomentNonpositive,
    /// `0 < M_total − M_dyn <` the configured minimum static moment.
    StaticMomentBelowMin,
    /// fn outside the range the DLS was fitted on (DOMAIN.md §2).
    FnOutsideEnvelope,
    /// |a| above the DLS limit for fn below the limit frequency (DOMAIN.md §2).
    AccelOutsideEnvelope,
    /// No acceleration could be read at the peak (not received, evicted, or in a gap).
    AccelUnavailable,
    /// The DAF is above the configured alert threshold.
    OverAlertThreshold,
}

impl Flag {
    /// The string carried in `Event::flags`.
    pub fn as_str(self) -> &'static str {
        match self {
            Flag::MultiplePresence => "multiple_presence",
            Flag::Saturation => "saturation",
            Flag::Gap => "gap",
            Flag::Truncated => "truncated",
            Flag::StaticMomentNonpositive => "static_moment_nonpositive",
            Flag::StaticMomentBelowMin => "static_moment_below_min",
            Flag::FnOutsideEnvelope => "fn_outside_envelope",
            Flag::AccelOutsideEnvelope => "accel_outside_envelope",
            Flag::AccelUnavailable => "accel_unavailable",
            Flag::OverAlertThreshold => "over_alert_threshold",
        }
    }
}

impl std::fmt::Display for Flag {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Nanoseconds per second.
pub(crate) const NS_PER_S: f64 = 1e9;

/// Seconds to nanoseconds, rounded, saturating at 0 and `u64::MAX`.
pub(crate) fn s_to_ns(s: f64) -> u64 {
    (s * NS_PER_S).round().clamp(0.0, u64::MAX as f64) as u64
}

/// Time of sample `i` of a batch, or `None` if it overflows u64.
pub(crate) fn batch_time_ns(b: &crate::signal::SampleBatch, i: usize) -> Option<u64> {
    b.period_ns
        .checked_mul(i as u64)
        .and_then(|d| b.t0_ns.checked_add(d))
}
