//! Per-class Dynamic Load Signatures: the signature `M_dyn = a·(v̈ − b)/fn^k` (thesis
//! Eq. 8.4 form; the thesis fits it for BD7 only and warns it does not carry over to other
//! classes, Section 8.6) is chosen per event by the vehicle's class, which comes from the
//! optional vehicle-information stream `bridge/{id}/vehicles` ([`VehicleRecord`], e.g. from a
//! WIM station or a camera).
//!
//! Matching: a record matches an event when its `time_ns` lies in the event window widened by
//! `vehicles.match_margin_s` on both sides, `[start − margin, end + margin]`. Of several
//! matching records the one nearest to the peak instant is used and the event is flagged
//! `multiple_vehicle_records`; the record used is consumed (it matches no later event), the
//! others stay for the next event. A record must arrive before the event is emitted (events wait
//! for the acceleration after the peak, see `pipeline`); one arriving later is not used.
//!
//! With `[vehicles.signatures]` configured, an event with no matching record, or whose class
//! has no signature, uses the default signature (`[estimator.dls]`, else the recording's,
//! else Eq. 8.4) and is flagged `class_unknown_default_signature`. `Event::class` names the
//! class whose signature was used (`None`: the default). Without `[vehicles.signatures]`
//! nothing changes: every event uses the default signature, unflagged.

use super::detect::DetectedEvent;
use super::estimate::EstimatorConfig;
use super::estimate::{Estimate, Estimator};
use crate::agent::Flag;
use crate::check::{Checker, ConfigError};
use crate::signal::{BridgeInfo, DlsCoefficients, VehicleRecord};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, VecDeque};

/// Default of [`VehiclesConfig::match_margin_s`], s.
pub const DEFAULT_MATCH_MARGIN_S: f64 = 1.0;
/// Records kept waiting for their event; the oldest are dropped beyond this.
pub const MAX_RECORDS: usize = 4096;

/// `[vehicles]`: signatures per vehicle class and how records are matched to events.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehiclesConfig {
    /// Signature per class (`[vehicles.signatures.bd7] a = … b = … exponent = …`), keys
    /// matched case-insensitively to the records' `class`. Empty: the default signature for
    /// every event (no class is looked up).
    pub signatures: BTreeMap<String, DlsCoefficients>,
    /// A record matches an event when its time is within the event window widened by this on
    /// both sides, s (≥ 0).
    pub match_margin_s: f64,
}

impl Default for VehiclesConfig {
    fn default() -> Self {
        Self {
            signatures: BTreeMap::new(),
            match_margin_s: DEFAULT_MATCH_MARGIN_S,
        }
    }
}

impl VehiclesConfig {
    /// Every invalid value, each named by its key.
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checker::section("vehicles");
        c.non_negative("match_margin_s", self.match_margin_s);
        let mut seen = BTreeMap::new();
        for (class, d) in &self.signatures {
            if class.trim().is_empty() {
                c.fail("signatures", "a non-empty class name", format!("{class:?}"));
            }
            if let Some(other) = seen.insert(class.to_ascii_lowercase(), class) {
                c.fail(
                    &format!("signatures.{class}"),
                    "a class named once (names are case-insensitive)",
                    format!("also {other:?}"),
                );
            }
            for (k, v) in [("a", d.a), ("b", d.b), ("exponent", d.exponent)] {
                c.finite(&format!("signatures.{class}.{k}"), v);
            }
        }
        c.into_errors()
    }
}

/// Decodes one vehicle-information record (`{"time_ns", "class", "vehicle_id"?}`).
pub fn decode_record(payload: &[u8]) -> Result<VehicleRecord, String> {
    let r: VehicleRecord = serde_json::from_slice(payload)
        .map_err(|e| format!("not a JSON vehicle record {{time_ns, class, vehicle_id}}: {e}"))?;
    if r.class.trim().is_empty() {
        return Err("not a vehicle record: `class` is empty".into());
    }
    if let Some(v) = r.speed_kmh {
        if !(v.is_finite() && v > 0.0) {
            return Err(format!(
                "vehicle record: `speed_kmh` must be finite and > 0, got {v}"
            ));
        }
    }
    if let Some(sp) = &r.axle_spacings_m {
        if let Some((i, v)) = sp
            .iter()
            .enumerate()
            .find(|(_, v)| !(v.is_finite() && **v > 0.0))
        {
            return Err(format!(
                "vehicle record: `axle_spacings_m[{i}]` must be finite and > 0, got {v}"
            ));
        }
    }
    Ok(r)
}

/// The per-class estimators and the vehicle records waiting for their events.
#[derive(Debug, Clone)]
pub struct ClassSignatures {
    by_class: BTreeMap<String, Estimator>,
    margin_ns: u64,
    records: VecDeque<VehicleRecord>,
    records_in: u64,
    records_dropped: u64,
}

impl ClassSignatures {
    /// One estimator per configured class: the resolved bridge with that class's signature.
    pub fn new(bridge: &BridgeInfo, cfg: &VehiclesConfig, estimator: &EstimatorConfig) -> Self {
        let by_class = cfg
            .signatures
            .iter()
            .map(|(class, d)| {
                let b = BridgeInfo {
                    dls: Some(*d),
                    ..bridge.clone()
                };
                (class.to_ascii_lowercase(), Estimator::new(&b, estimator))
            })
            .collect();
        Self {
            by_class,
            margin_ns: (cfg.match_margin_s.max(0.0) * 1e9) as u64,
            records: VecDeque::new(),
            records_in: 0,
            records_dropped: 0,
        }
    }

    /// Whether any per-class signature is configured.
    pub fn enabled(&self) -> bool {
        !self.by_class.is_empty()
    }

    /// Records received.
    pub fn records_in(&self) -> u64 {
        self.records_in
    }

    /// Records dropped unused (more than [`MAX_RECORDS`] waiting).
    pub fn records_dropped(&self) -> u64 {
        self.records_dropped
    }

    /// Takes one vehicle record.
    pub fn push(&mut self, rec: VehicleRecord) {
        self.records_in += 1;
        if self.records.len() == MAX_RECORDS {
            self.records.pop_front();
            self.records_dropped += 1;
        }
        self.records.push_back(rec);
    }

    /// Eq. 8.6/8.4/8.7 for an event with the signature of its vehicle's class (module doc),
    /// the class used, and the vehicle record matched to the event (whether or not any
    /// signature is configured: `daf_best` uses its speed and axles). `default` is the
    /// estimator with the default signature.
    pub fn estimate(
        &mut self,
        default: &Estimator,
        ev: &DetectedEvent,
        accel_mps2: Option<f64>,
    ) -> (Estimate, Option<String>, Option<VehicleRecord>) {
        let lo = ev.start_ns.saturating_sub(self.margin_ns);
        let hi = ev.end_ns.saturating_add(self.margin_ns);
        let matching: Vec<usize> = (0..self.records.len())
            .filter(|&i| (lo..=hi).contains(&self.records[i].time_ns))
            .collect();
        let several = matching.len() > 1;
        // The record used is consumed, so it cannot also match the next event.
        let record = matching
            .into_iter()
            .min_by_key(|&i| self.records[i].time_ns.abs_diff(ev.peak_time_ns))
            .and_then(|i| self.records.remove(i));
        // Events come out in time order: records before this window serve no later event.
        self.records.retain(|r| r.time_ns >= lo);
        if !self.enabled() {
            return (default.estimate(ev, accel_mps2), None, record);
        }
        let nearest = record.as_ref().map(|r| r.class.to_ascii_lowercase());
        let (mut est, class) = match nearest
            .as_ref()
            .and_then(|c| self.by_class.get(c).map(|e| (c, e)))
        {
            Some((c, e)) => (e.estimate(ev, accel_mps2), Some(c.clone())),
            None => {
                let mut est = default.estimate(ev, accel_mps2);
                est.flags.push(Flag::ClassUnknownDefaultSignature);
                (est, None)
            }
        };
        if several {
            est.flags.push(Flag::MultipleVehicleRecords);
        }
        (est, class, record)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bridge() -> BridgeInfo {
        crate::signal::test_bridge(None)
    }

    fn event(start_s: f64, peak_s: f64, end_s: f64) -> DetectedEvent {
        let ns = |s: f64| (s * 1e9) as u64;
        let n = ((end_s - start_s) * 100.0) as usize;
        DetectedEvent {
            start_ns: ns(start_s),
            end_ns: ns(end_s),
            peak_time_ns: ns(peak_s),
            peak_ue: 40.0,
            baseline_ue: 0.0,
            baseline_slope_ue_per_s: 0.0,
            samples: (0..n)
                .map(|i| 40.0 * (std::f64::consts::PI * i as f64 / n as f64).sin())
                .collect(),
            t0_ns: ns(start_s),
            period_ns: 10_000_000,
            flags: Vec::new(),
        }
    }

    fn rec(t_s: f64, class: &str) -> VehicleRecord {
        VehicleRecord {
            time_ns: (t_s * 1e9) as u64,
            class: class.into(),
            vehicle_id: None,
            speed_kmh: None,
            axle_spacings_m: None,
        }
    }

    /// A `[vehicles]` section.
    fn section(toml: &str) -> VehiclesConfig {
        toml::from_str(toml).unwrap()
    }

    fn cfg() -> VehiclesConfig {
        section(
            "[signatures.SA6]\na = 2.0e7\nb = -0.03\nexponent = 2.0\n\
             [signatures.bd7]\na = 1.7e7\nb = -0.02\nexponent = 2.0\n",
        )
    }

    #[test]
    fn the_nearest_record_in_the_window_chooses_the_signature() {
        let b = bridge();
        let cfg = cfg();
        assert!(cfg.validate().is_empty());
        let est = EstimatorConfig::default();
        let default = Estimator::new(&b, &est);
        let mut cs = ClassSignatures::new(&b, &cfg, &est);
        let a = 0.05;
        let sa6 = DlsCoefficients {
            a: 2.0e7,
            b: -0.03,
            exponent: 2.0,
        };
        // One SA6 record inside the window.
        cs.push(rec(10.5, "sa6"));
        let (est, class, _) = cs.estimate(&default, &event(10.0, 11.0, 12.0), Some(a));
        assert_eq!(class.as_deref(), Some("sa6"));
        assert_eq!(est.dynamic_moment_nm, sa6.dynamic_moment_nm(a, b.fn_hz));
        assert!(est.flags.is_empty(), "{:?}", est.flags);
        // Two records: the one nearest the peak (bd7 at 21.2 s) wins, flagged.
        cs.push(rec(19.5, "sa6"));
        cs.push(rec(21.2, "BD7"));
        let (est, class, _) = cs.estimate(&default, &event(20.0, 21.0, 22.0), Some(a));
        assert_eq!(class.as_deref(), Some("bd7"));
        assert_eq!(est.flags, vec![Flag::MultipleVehicleRecords]);
        // None in the window (the margin is 1 s): default, flagged.
        cs.push(rec(28.5, "sa6"));
        let (est, class, _) = cs.estimate(&default, &event(30.0, 31.0, 32.0), Some(a));
        assert_eq!(class, None);
        assert_eq!(
            est.dynamic_moment_nm,
            DlsCoefficients::EQ_8_4.dynamic_moment_nm(a, b.fn_hz)
        );
        assert_eq!(est.flags, vec![Flag::ClassUnknownDefaultSignature]);
        // A class without a signature: default, flagged.
        cs.push(rec(40.5, "sa5"));
        let (est, class, _) = cs.estimate(&default, &event(40.0, 41.0, 42.0), Some(a));
        assert_eq!(class, None);
        assert_eq!(est.flags, vec![Flag::ClassUnknownDefaultSignature]);
        // Used and outdated records were dropped.
        assert!(cs.records.is_empty(), "{:?}", cs.records);
    }

    #[test]
    fn records_decode_or_say_why_not() {
        let r = decode_record(br#"{"time_ns": 5, "class": "sa6", "vehicle_id": "x"}"#).unwrap();
        assert_eq!((r.time_ns, r.class.as_str()), (5, "sa6"));
        assert!(decode_record(br#"{"time_ns": 5, "class": "sa6"}"#).is_ok());
        let r = decode_record(
            br#"{"time_ns": 5, "class": "sa6", "speed_kmh": 81.5, "axle_spacings_m": [3.4, 1.3]}"#,
        )
        .unwrap();
        assert_eq!(
            (r.speed_kmh, r.axle_spacings_m),
            (Some(81.5), Some(vec![3.4, 1.3]))
        );
        for bad in [
            &br#"{"time_ns": -1, "class": "sa6"}"#[..],
            br#"{"class": "sa6"}"#,
            br#"{"time_ns": 1, "class": " "}"#,
            br#"{"time_ns": 1, "class": "bd7", "speed": 3}"#,
            br#"{"time_ns": 1, "class": "bd7", "speed_kmh": 0}"#,
            br#"{"time_ns": 1, "class": "bd7", "speed_kmh": 80, "axle_spacings_m": [3.0, -1.0]}"#,
            b"not json",
        ] {
            assert!(
                decode_record(bad).is_err(),
                "{}",
                String::from_utf8_lossy(bad)
            );
        }
    }

    #[test]
    fn without_signatures_nothing_changes() {
        let b = bridge();
        let est = EstimatorConfig::default();
        let default = Estimator::new(&b, &est);
        let mut cs = ClassSignatures::new(&b, &VehiclesConfig::default(), &est);
        cs.push(rec(10.5, "sa6"));
        let ev = event(10.0, 11.0, 12.0);
        let (est, class, record) = cs.estimate(&default, &ev, Some(0.05));
        assert_eq!((est, class), (default.estimate(&ev, Some(0.05)), None));
        // The record is still matched (daf_best uses its speed and axles) and consumed.
        assert_eq!(record.map(|r| r.class), Some("sa6".to_string()));
        assert!(cs.records.is_empty());
    }

    #[test]
    fn bad_signatures_are_named() {
        let cfg = section(
            "match_margin_s = -1.0\n[signatures.bd7]\na = nan\nb = 0.0\nexponent = 2.0\n\
             [signatures.BD7]\na = 1.0\nb = 0.0\nexponent = 2.0\n",
        );
        let msg: Vec<String> = cfg.validate().iter().map(|e| e.to_string()).collect();
        let all = msg.join("\n");
        for k in [
            "vehicles.match_margin_s",
            "vehicles.signatures.bd7.a",
            "named once",
        ] {
            assert!(all.contains(k), "{k} not in {all}");
        }
    }
}
