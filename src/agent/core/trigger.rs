//! A detection trigger that follows the bridge and the noise (issue 14 item 3), instead of
//! a fixed 10 µε.
//!
//! The smallest vehicle to be caught (3.5 t by default) makes at most the strain of its
//! whole weight at midspan, `ε_ref = W·g·L/4·c/EI` (Eq. 8.6 with the midspan moment of a
//! point load). A two-axle vehicle makes less: with 40/60 axle loads 3.5 m apart on a
//! 10 m span, 72 % of it; the shorter the span, the less. The trigger is a fraction of
//! `ε_ref` (0.3 by default, so such a vehicle still exceeds it for ≥ 0.1 s, the detector's
//! minimum event duration, up to 120 km/h), but never below a multiple of the measured
//! strain noise (8σ: a false trigger on white noise about once in 10¹⁵ samples) and never
//! above the configured cap (today's fixed 10 µε, so no vehicle caught today is lost).
//! Measured recall and precision: docs/estimator-research.md.
//!
//! The noise σ comes from [`noise_sd_ue`]: the median absolute second difference of a
//! quiet window, which ignores the slow drift and the bridge's own vibration.
//!
//! The detector applies it when `[detector] threshold_ue = "auto"`
//! ([`super::detect::Threshold::Auto`]), with these constants under `[detector.trigger]`.
//!
//! Plain synchronous code over numbers and slices, no crate-internal imports.

use serde::{Deserialize, Serialize};

/// Default length of the quiet windows the noise σ is measured over, s.
pub const DEFAULT_NOISE_WINDOW_S: f64 = 2.0;

/// Standard gravity, m/s².
const G_MPS2: f64 = 9.81;

/// Why no threshold could be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TriggerError {
    /// A value is outside its physical range.
    #[error("{key} must be finite and > 0, got {value}")]
    Positive {
        /// Which input (`span_m`, `ei_nm2`, `gauge_c_m`, `reference_mass_kg`, ...).
        key: &'static str,
        /// What was given.
        value: f64,
    },
    /// The minimum is above the cap.
    #[error("min_ue {min_ue} is above max_ue {max_ue}")]
    Range {
        /// Floor, µε.
        min_ue: f64,
        /// Cap, µε.
        max_ue: f64,
    },
}

/// The rule's constants (`[detector.trigger]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TriggerRule {
    /// Lightest vehicle to detect, kg.
    pub reference_mass_kg: f64,
    /// Threshold as a fraction of that vehicle's midspan point-load strain, (0, 1].
    pub fraction_of_reference: f64,
    /// Threshold at least this many noise standard deviations.
    pub noise_multiple: f64,
    /// Absolute floor, µε (quantisation and drift of a real gauge).
    pub min_ue: f64,
    /// Cap, µε.
    pub max_ue: f64,
    /// The detector measures σ over windows of this many seconds of quiet strain (no
    /// event open) and uses the median of the last few windows, s (> 0).
    pub noise_window_s: f64,
}

impl Default for TriggerRule {
    fn default() -> Self {
        Self {
            reference_mass_kg: 3500.0,
            fraction_of_reference: 0.3,
            noise_multiple: 8.0,
            min_ue: 0.2,
            max_ue: 10.0,
            noise_window_s: DEFAULT_NOISE_WINDOW_S,
        }
    }
}

/// What limited the threshold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Limit {
    /// The fraction of the reference vehicle's strain.
    Reference,
    /// The noise multiple.
    Noise,
    /// The absolute floor.
    Floor,
    /// The cap.
    Cap,
}

/// The trigger for one bridge.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trigger {
    /// Threshold above the baseline, µε.
    pub threshold_ue: f64,
    /// Strain of the reference vehicle's weight at midspan, µε.
    pub reference_strain_ue: f64,
    /// `noise_multiple · σ`, µε (0 when σ is not known yet).
    pub noise_floor_ue: f64,
    /// Which term set the threshold.
    pub limited_by: Limit,
}

fn positive(key: &'static str, value: f64) -> Result<f64, TriggerError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(TriggerError::Positive { key, value })
    }
}

/// Soffit strain of a point load of `mass_kg` at midspan, µε: `m·g·L/4·c/EI·1e6`.
pub fn point_load_strain_ue(
    span_m: f64,
    ei_nm2: f64,
    gauge_c_m: f64,
    mass_kg: f64,
) -> Result<f64, TriggerError> {
    let l = positive("span_m", span_m)?;
    let ei = positive("ei_nm2", ei_nm2)?;
    let c = positive("gauge_c_m", gauge_c_m)?;
    let m = positive("reference_mass_kg", mass_kg)?;
    Ok(m * G_MPS2 * l / 4.0 * c / ei * 1e6)
}

/// The threshold for a bridge and a measured strain noise `noise_sd_ue` (per sample, µε;
/// `None` before any quiet window was seen).
pub fn threshold(
    span_m: f64,
    ei_nm2: f64,
    gauge_c_m: f64,
    noise_sd_ue: Option<f64>,
    rule: &TriggerRule,
) -> Result<Trigger, TriggerError> {
    let frac = positive("fraction_of_reference", rule.fraction_of_reference)?;
    let k = positive("noise_multiple", rule.noise_multiple)?;
    let lo = positive("min_ue", rule.min_ue)?;
    let hi = positive("max_ue", rule.max_ue)?;
    if lo > hi {
        return Err(TriggerError::Range {
            min_ue: lo,
            max_ue: hi,
        });
    }
    let reference = point_load_strain_ue(span_m, ei_nm2, gauge_c_m, rule.reference_mass_kg)?;
    let noise = match noise_sd_ue {
        Some(s) if s.is_finite() && s >= 0.0 => k * s,
        Some(s) => {
            return Err(TriggerError::Positive {
                key: "noise_sd_ue",
                value: s,
            })
        }
        None => 0.0,
    };
    let by_ref = frac * reference;
    let (mut t, mut limited_by) = if noise > by_ref {
        (noise, Limit::Noise)
    } else {
        (by_ref, Limit::Reference)
    };
    if t < lo {
        t = lo;
        limited_by = Limit::Floor;
    }
    if t > hi {
        t = hi;
        limited_by = Limit::Cap;
    }
    Ok(Trigger {
        threshold_ue: t,
        reference_strain_ue: reference,
        noise_floor_ue: noise,
        limited_by,
    })
}

/// White-noise standard deviation of a quiet strain window, µε: `1.4826·MAD(Δ²x)/√6`
/// (the second difference of white noise has variance 6σ²; a drift or a vibration far
/// below the sample rate adds almost nothing to it). `None` for fewer than 8 samples.
pub fn noise_sd_ue(samples: &[f64]) -> Option<f64> {
    if samples.len() < 8 {
        return None;
    }
    let mut d: Vec<f64> = samples
        .windows(3)
        .map(|w| (w[2] - 2.0 * w[1] + w[0]).abs())
        .filter(|v| v.is_finite())
        .collect();
    if d.len() < 6 {
        return None;
    }
    let mid = d.len() / 2;
    let (_, m, _) = d.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
    Some(1.4826 * *m / 6f64.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn point_load_strain_by_hand() {
        // 3.5 t on the 30 m stock bridge (EI 7.9e10, c = 0.6·(30/18 + 0.2) = 1.12 m):
        // 3500·9.81·30/4 = 257 512.5 N·m; ·1.12/7.9e10·1e6 = 3.650 810 µε.
        let e = point_load_strain_ue(30.0, 7.9e10, 1.12, 3500.0).unwrap();
        assert!((e - 3.650_810).abs() < 1e-6, "{e}");
    }

    #[test]
    fn threshold_follows_the_bridge_then_the_noise_then_the_limits() {
        let r = TriggerRule::default();
        // 13 m stock (EI 1.2e10, c = 0.6·(13/18 + 0.2) = 0.55333 m): ε_ref = 3500·9.81·13/4
        // ·0.55333/1.2e10·1e6 = 5.1455 µε; 0.3 of it = 1.5437 µε; MEMS noise 0.1 µε → 0.8.
        let t = threshold(13.0, 1.2e10, 0.553_333, Some(0.1), &r).unwrap();
        assert_eq!(t.limited_by, Limit::Reference);
        assert!((t.threshold_ue - 1.543_65).abs() < 1e-4, "{t:?}");
        // A noisier gauge: 0.5 µε → 4 µε.
        let t = threshold(13.0, 1.2e10, 0.553_333, Some(0.5), &r).unwrap();
        assert_eq!((t.limited_by, t.threshold_ue), (Limit::Noise, 4.0));
        // A very flexible span is capped at 10 µε; a noise-free stiff one floored at 0.2.
        let t = threshold(10.0, 5.6e8, 0.453, None, &r).unwrap();
        assert_eq!((t.limited_by, t.threshold_ue), (Limit::Cap, 10.0));
        let t = threshold(40.0, 1.7e13, 1.453, Some(0.0), &r).unwrap();
        assert_eq!((t.limited_by, t.threshold_ue), (Limit::Floor, 0.2));
    }

    #[test]
    fn bad_inputs_are_named() {
        let r = TriggerRule::default();
        assert_eq!(
            threshold(0.0, 1e10, 1.0, None, &r),
            Err(TriggerError::Positive {
                key: "span_m",
                value: 0.0
            })
        );
        assert!(matches!(
            threshold(10.0, 1e10, 1.0, Some(f64::NAN), &r),
            Err(TriggerError::Positive {
                key: "noise_sd_ue",
                ..
            })
        ));
        let bad = TriggerRule { min_ue: 20.0, ..r };
        assert!(matches!(
            threshold(10.0, 1e10, 1.0, None, &bad),
            Err(TriggerError::Range { .. })
        ));
    }

    #[test]
    fn noise_estimate_ignores_drift_and_vibration() {
        // Gaussian noise σ = 0.1 µε (Box–Muller on a fixed LCG) on a 2 µε drift and a 3 µε
        // 3.4 Hz vibration, 1 kHz, 4 s.
        let mut state = 12345u64;
        let mut uni = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let x: Vec<f64> = (0..4000)
            .map(|i| {
                let t = i as f64 * 1e-3;
                let g = (-2.0 * uni().ln()).sqrt() * (2.0 * std::f64::consts::PI * uni()).cos();
                5.0 + 2.0 * t / 4.0 + 3.0 * (2.0 * std::f64::consts::PI * 3.4 * t).sin() + 0.1 * g
            })
            .collect();
        let s = noise_sd_ue(&x).unwrap();
        // Standard error of a MAD-based σ over 4000 samples ≈ 1.7 %; the vibration adds
        // 3·(2π·3.4e-3)²/√6·… ≈ 5e-4 µε of second difference: negligible.
        assert!((s - 0.1).abs() < 0.006, "{s}");
        assert_eq!(noise_sd_ue(&x[..5]), None);
    }
}
