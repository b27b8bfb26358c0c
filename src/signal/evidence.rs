//! The evidence behind one event's DAF: the strain and acceleration the agent saw around the
//! peak, at full rate, and the instant it read them.
//!
//! The detector keeps each event's strain from `pre_trigger_s` before the trigger to
//! `post_trigger_s` after it ends (`agent::detect`); the DAF comes from the total moment at
//! the peak of that strain (thesis Eq. 8.6) and the acceleration at the same instant
//! (Eq. 8.4, 8.7). An [`EvidenceWindow`] is that strain together with the acceleration over
//! the same span, so an operator who doubts a DAF can look at what produced it (the live
//! page's trace, `/api/events/{id}/trace`).
//!
//! Plain data (sensor clock, SI inside, µε for strain like the stream itself, docs/interfaces.md §4).

use super::{Channel, Event, SampleBatch};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// One event's strain and acceleration around its peak.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvidenceWindow {
    /// Bridge identifier.
    pub bridge: String,
    /// The event it belongs to.
    pub event_id: u64,
    /// Instant of the peak strain (the instant the acceleration was read at), ns.
    pub peak_time_ns: u64,
    /// Raw soffit strain on a uniform grid, µε (pre- and post-trigger included).
    pub strain_ue: SampleBatch,
    /// Midspan acceleration over the same span, m/s², up positive, at its own full rate.
    pub accel_mps2: SampleBatch,
    /// The event's strain baseline at the peak instant, µε (strain − baseline is the
    /// excess the total moment comes from).
    pub baseline_ue: f64,
}

impl EvidenceWindow {
    /// A window for `e` from the samples of both streams: every sample of `strain` and
    /// `accel` inside `[e.start_time_ns, e.end_time_ns]`. `None` when no strain sample
    /// falls inside it.
    ///
    /// The batches must be in time order; each kept run of samples is assumed to be on one
    /// uniform grid (the period of the first batch that contributes).
    pub fn cut(e: &Event, strain: &[SampleBatch], accel: &[SampleBatch]) -> Option<Self> {
        let window = |batches: &[SampleBatch]| -> Option<SampleBatch> {
            let mut out: Option<SampleBatch> = None;
            for b in batches {
                for (i, v) in b.values.iter().enumerate() {
                    let t = b.time_ns(i);
                    if t < e.start_time_ns || t > e.end_time_ns {
                        continue;
                    }
                    out.get_or_insert_with(|| SampleBatch {
                        t0_ns: t,
                        period_ns: b.period_ns,
                        values: Vec::new(),
                    })
                    .values
                    .push(*v);
                }
            }
            out
        };
        Some(EvidenceWindow {
            bridge: e.bridge.clone(),
            event_id: e.event_id,
            peak_time_ns: e.peak_time_ns,
            strain_ue: window(strain)?,
            accel_mps2: window(accel).unwrap_or(SampleBatch {
                t0_ns: e.start_time_ns,
                period_ns: 1,
                values: Vec::new(),
            }),
            baseline_ue: e.baseline_ue,
        })
    }

    /// Samples held (strain and acceleration), for memory accounting.
    pub fn samples(&self) -> usize {
        self.strain_ue.values.len() + self.accel_mps2.values.len()
    }
}

/// One stream's samples of an evidence record (`daf.Evidence`): a uniform grid from
/// `t0_ns`, every sample the agent received inside the event's span.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvidenceSeries {
    /// Time of the first sample, ns since the Unix epoch (sensor clock).
    pub t0_ns: u64,
    /// Sample period, ns (0 when there are no samples).
    pub period_ns: u64,
    /// Sample rate, Hz (`1e9 / period_ns`; 0 when there are no samples).
    pub rate_hz: f64,
    /// The samples in the stream's unit (µε for strain, m/s² for acceleration).
    pub samples: Vec<f64>,
}

impl EvidenceSeries {
    fn of(b: &SampleBatch) -> Self {
        let empty = b.values.is_empty() || b.period_ns == 0;
        EvidenceSeries {
            t0_ns: b.t0_ns,
            period_ns: if empty { 0 } else { b.period_ns },
            rate_hz: if empty { 0.0 } else { 1e9 / b.period_ns as f64 },
            samples: b.values.clone(),
        }
    }
}

/// The evidence record of one event (`daf.Evidence`, docs/interfaces.md §4): its
/// [`EvidenceWindow`] as written to the results MCAP on `/bridge/{id}/daf/evidence`
/// (`log_time = peak_time_ns`), right after the event.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evidence {
    /// Bridge identifier.
    pub bridge: String,
    /// The event it belongs to.
    pub event_id: u64,
    /// Instant of the peak strain (the instant the acceleration was read at), ns.
    pub peak_time_ns: u64,
    /// The event's strain baseline at the peak instant, µε.
    pub baseline_ue: f64,
    /// Raw soffit strain, µε, pre- and post-trigger included.
    pub strain: EvidenceSeries,
    /// Midspan acceleration over the same span, m/s², up positive.
    pub accel: EvidenceSeries,
}

impl From<&EvidenceWindow> for Evidence {
    fn from(w: &EvidenceWindow) -> Self {
        Evidence {
            bridge: w.bridge.clone(),
            event_id: w.event_id,
            peak_time_ns: w.peak_time_ns,
            baseline_ue: w.baseline_ue,
            strain: EvidenceSeries::of(&w.strain_ue),
            accel: EvidenceSeries::of(&w.accel_mps2),
        }
    }
}

/// The recent batches of one stream, for cutting evidence windows as events come out of the
/// pipeline: batches whose end is within `span_ns` of the newest one's are kept (time
/// order as received; a batch from behind the newest is dropped here, as the pipeline's own
/// duplicate check does), so memory is bounded by `span_ns` at the stream's rate.
#[derive(Debug, Clone)]
pub struct RecentBatches {
    span_ns: u64,
    batches: VecDeque<SampleBatch>,
}

impl RecentBatches {
    /// Keeps `span_ns` of samples.
    pub fn new(span_ns: u64) -> Self {
        RecentBatches {
            span_ns,
            batches: VecDeque::new(),
        }
    }

    /// Takes `b` (a copy), drops what fell out of the span.
    pub fn push(&mut self, b: &SampleBatch) {
        if b.values.is_empty() {
            return;
        }
        if self.batches.back().is_some_and(|l| b.t0_ns < l.end_ns()) {
            // Overlaps or goes back: a replayed or out-of-order batch; `cut` needs order.
            return;
        }
        let end = b.end_ns();
        self.batches.push_back(b.clone());
        while self
            .batches
            .front()
            .is_some_and(|f| f.end_ns().saturating_add(self.span_ns) < end)
        {
            self.batches.pop_front();
        }
    }

    /// The batches that overlap `[from_ns, to_ns]`, oldest first (a binary search: the cost
    /// is the window's, not the span's).
    pub fn overlapping(&mut self, from_ns: u64, to_ns: u64) -> &[SampleBatch] {
        let all = self.batches.make_contiguous();
        let lo = all.partition_point(|b| b.end_ns() <= from_ns);
        let hi = all.partition_point(|b| b.t0_ns <= to_ns);
        &all[lo..hi.max(lo)]
    }

    /// Samples held.
    pub fn samples(&self) -> usize {
        self.batches.iter().map(|b| b.values.len()).sum()
    }
}

/// The recent batches of both streams, strain and acceleration, that `daf run` and
/// `daf replay` cut each event's evidence window from as it comes out of the pipeline.
#[derive(Debug, Clone)]
pub struct RecentStreams([RecentBatches; 2]);

impl RecentStreams {
    /// Keeps `span_ns` of each stream (`CompiledConfig::evidence_span_ns`).
    pub fn new(span_ns: u64) -> Self {
        RecentStreams([RecentBatches::new(span_ns), RecentBatches::new(span_ns)])
    }

    /// Takes a batch of `ch` (see [`RecentBatches::push`]).
    pub fn push(&mut self, ch: Channel, b: &SampleBatch) {
        self.0[usize::from(ch == Channel::Accel)].push(b);
    }

    /// The evidence window of `e`: every kept sample of both streams inside it.
    pub fn window(&mut self, e: &Event) -> Option<EvidenceWindow> {
        let [s, a] = &mut self.0;
        EvidenceWindow::from_recent(e, s, a)
    }
}

impl EvidenceWindow {
    /// [`Self::cut`] from the recent batches of both streams.
    pub fn from_recent(
        e: &Event,
        strain: &mut RecentBatches,
        accel: &mut RecentBatches,
    ) -> Option<Self> {
        let (a, b) = (e.start_time_ns, e.end_time_ns);
        Self::cut(e, strain.overlapping(a, b), accel.overlapping(a, b))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cut_keeps_exactly_the_samples_inside_the_event() {
        let e = crate::signal::test_event(7, 1_000);
        // Event spans 1000..=1005 ns; strain every 1 ns from 995, accel every 2 ns from 990.
        let strain = vec![
            SampleBatch {
                t0_ns: 995,
                period_ns: 1,
                values: (0..8).map(f64::from).collect(),
            },
            SampleBatch {
                t0_ns: 1003,
                period_ns: 1,
                values: vec![8.0, 9.0, 10.0, 11.0],
            },
        ];
        let accel = vec![SampleBatch {
            t0_ns: 990,
            period_ns: 2,
            values: (0..20).map(f64::from).collect(),
        }];
        let w = EvidenceWindow::cut(&e, &strain, &accel).unwrap();
        assert_eq!((w.event_id, w.peak_time_ns), (7, 1_002));
        assert_eq!(w.strain_ue.t0_ns, 1_000);
        assert_eq!(w.strain_ue.values, vec![5.0, 6.0, 7.0, 8.0, 9.0, 10.0]);
        assert_eq!((w.accel_mps2.t0_ns, w.accel_mps2.period_ns), (1_000, 2));
        assert_eq!(w.accel_mps2.values, vec![5.0, 6.0, 7.0]);
        assert_eq!(w.samples(), 9);
        assert!(EvidenceWindow::cut(&e, &strain[..0], &accel).is_none());
    }

    #[test]
    fn recent_batches_keep_their_span_and_cut_as_the_whole_history_does() {
        let e = crate::signal::test_event(7, 1_000);
        let batch = |t0: u64, n: usize, period: u64| SampleBatch {
            t0_ns: t0,
            period_ns: period,
            values: (0..n).map(|i| (t0 + i as u64) as f64).collect(),
        };
        let strain: Vec<SampleBatch> = (0..40).map(|k| batch(900 + 4 * k, 4, 1)).collect();
        let accel: Vec<SampleBatch> = (0..20).map(|k| batch(880 + 16 * k, 8, 2)).collect();
        let whole = EvidenceWindow::cut(&e, &strain, &accel).unwrap();
        let (mut rs, mut ra) = (RecentBatches::new(200), RecentBatches::new(200));
        for b in &strain {
            rs.push(b);
        }
        for b in &accel {
            ra.push(b);
        }
        // Out of order and empty batches are not taken.
        rs.push(&batch(950, 4, 1));
        rs.push(&batch(2_000, 0, 1));
        assert_eq!(
            EvidenceWindow::from_recent(&e, &mut rs, &mut ra),
            Some(whole)
        );
        // Span: the newest strain batch ends at 1060; what ended before 860 is gone.
        assert_eq!(rs.samples(), 160);
        let mut short = RecentBatches::new(20);
        for b in &strain {
            short.push(b);
        }
        assert_eq!(short.samples(), 24);
        assert!(EvidenceWindow::from_recent(&e, &mut short, &mut ra).is_none());
        assert!(rs.overlapping(5_000, 6_000).is_empty());
    }
}
