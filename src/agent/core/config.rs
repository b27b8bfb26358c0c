//! Agent configuration: a TOML file (see `config/agent.toml`) parsed into [`AgentConfig`],
//! then checked by one [`AgentConfig::validate`] pass that reports every error with its key.
//!
//! Each section belongs to the stage that reads it and is defined and checked there
//! (`[detector]` in [`super::detect`], `[estimator]` in [`super::estimate`], `[zenoh]` in
//! [`crate::agent::live::session`], `[journal]` in [`crate::agent::sink::journal`], ...);
//! this module only composes them, checks what spans sections, and resolves the bridge.
//!
//! Every field has a named default, so an empty file is a valid configuration. Unknown keys
//! are an error (`deny_unknown_fields`), so a misspelt key never silently falls back to a
//! default.
//!
//! The bridge description comes from the recording's `bridge` metadata ([`BridgeInfo`]);
//! the `[bridge]` section overrides single values ([`AgentConfig::resolve_bridge`]). The
//! DLS coefficients (thesis Eq. 8.4, `M_dyn = a·(v̈ − b)/fn^k`) come from
//! `[estimator.dls]` if given, else from the recording, else Eq. 8.4. `[estimator] kind =
//! "modal"` replaces the DLS by the first-mode estimator `κ·m·L²·(v̈ − a0)/π²`
//! (`modal_kappa`, `modal_a0_mps2`), which needs the bridge's mass per metre.

use super::alert::AlertRule;
use super::align::AlignConfig;
use super::best_stage::BestConfig;
use super::detect::DetectorConfig;
#[cfg(test)]
use super::detect::Threshold;
use super::estimate::{EstimatorConfig, EstimatorKind};
use super::health::HealthConfig;
use super::modal::ModalConfig;
use super::vehicles::VehiclesConfig;
use crate::agent::live::http::HttpConfig;
use crate::agent::live::session::ZenohConfig;
use crate::agent::sink::journal::JournalConfig;
use crate::agent::sink::results::ResultsConfig;
use crate::check::{Checker, ConfigError};
use crate::signal::BridgeInfo;
use serde::{Deserialize, Serialize};

/// The whole agent configuration (one TOML file).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AgentConfig {
    /// Overrides of the recording's bridge description.
    pub bridge: BridgeOverrides,
    /// Strain event detector.
    pub detector: DetectorConfig,
    /// Moment, DLS and DAF estimation.
    pub estimator: EstimatorConfig,
    /// Alignment of the acceleration channel to the strain channel.
    pub align: AlignConfig,
    /// Rule that decides which DAFs are alerts.
    pub alert: AlertRule,
    /// How `daf_best` is made and which quantity the alert rule reads
    /// ([`super::best_stage`]).
    pub best: BestConfig,
    /// Event numbering and waiting for acceleration.
    pub pipeline: PipelineConfig,
    /// The live edge of `daf run`: Zenoh session, keys and intake queue (unused by replay).
    pub zenoh: ZenohConfig,
    /// Stream-health checks ([`super::health`]).
    pub health: HealthConfig,
    /// The live agent's event journal ([`crate::agent::sink::journal`]; unset: none).
    pub journal: JournalConfig,
    /// The live agent's rotating results directory ([`crate::agent::sink::results`]; unset: none).
    pub results: ResultsConfig,
    /// Signatures per vehicle class, chosen by `bridge/{id}/vehicles` ([`super::vehicles`]).
    pub vehicles: VehiclesConfig,
    /// fn and damping from each vehicle's free-vibration tail, tracked fn, drift alerts.
    pub modal: ModalConfig,
    /// The operator's live view of `daf run` over HTTP ([`crate::agent::live::http`];
    /// absent: no server).
    pub http: Option<HttpConfig>,
}

/// Values that replace the recording's `bridge` metadata when set.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BridgeOverrides {
    /// Span, m.
    pub span_m: Option<f64>,
    /// Flexural rigidity E·I, N·m².
    pub ei_nm2: Option<f64>,
    /// Mass per metre, kg/m.
    pub mass_per_m_kg: Option<f64>,
    /// First natural frequency fn, Hz.
    pub fn_hz: Option<f64>,
    /// Damping ratio (0.03 for 3 %).
    pub damping_ratio: Option<f64>,
    /// Distance from the neutral axis down to the strain gauge `c`, m (Eq. 8.6).
    pub gauge_c_m: Option<f64>,
    /// The strain-to-moment factor `K = M/ε` of Eq. 8.6 (`K = EI/c`), N·m per unit strain,
    /// as `daf calibrate` measures it: when set it replaces `EI/c` (the bridge's `gauge_c_m`
    /// becomes `ei_nm2/K`, so `M_total = K·ε`), and `gauge_c_m` need not be given.
    pub strain_to_moment_factor: Option<f64>,
}

impl BridgeOverrides {
    /// Range errors of the values that are set, each naming its `bridge.*` key.
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checker::section("bridge");
        for (key, v) in [
            ("span_m", self.span_m),
            ("ei_nm2", self.ei_nm2),
            ("mass_per_m_kg", self.mass_per_m_kg),
            ("fn_hz", self.fn_hz),
            ("gauge_c_m", self.gauge_c_m),
            ("strain_to_moment_factor", self.strain_to_moment_factor),
        ] {
            if let Some(v) = v {
                c.positive(key, v);
            }
        }
        if let Some(z) = self.damping_ratio {
            c.check("damping_ratio", z, (0.0..1.0).contains(&z), "in [0, 1)");
        }
        c.into_errors()
    }
}

/// Default first event id.
pub const DEFAULT_FIRST_EVENT_ID: u64 = 1;
/// Default time an event waits (in strain time) for its acceleration, s.
pub const DEFAULT_ACCEL_WAIT_S: f64 = 10.0;

/// Event numbering and waiting.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PipelineConfig {
    /// `event_id` of the first event; later events count up from it.
    pub first_event_id: u64,
    /// An event whose acceleration has not arrived when the strain stream is this far past
    /// the time it needs is emitted with flag `accel_unavailable`, s (> 0, < history).
    pub accel_wait_s: f64,
    /// A channel whose samples keep arriving with (increasing) timestamps behind the last
    /// accepted one for this long concludes its clock stepped back, or that one bogus
    /// far-future timestamp got in, and starts a new timeline, s (> 0). Replays shorter than
    /// this are rejected as duplicates.
    pub clock_resync_s: f64,
}

impl Default for PipelineConfig {
    fn default() -> Self {
        Self {
            first_event_id: DEFAULT_FIRST_EVENT_ID,
            accel_wait_s: DEFAULT_ACCEL_WAIT_S,
            clock_resync_s: crate::agent::DEFAULT_CLOCK_RESYNC_S,
        }
    }
}

impl PipelineConfig {
    /// Range errors, each naming its `pipeline.*` key.
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checker::section("pipeline");
        c.positive("accel_wait_s", self.accel_wait_s);
        c.positive("clock_resync_s", self.clock_resync_s);
        c.into_errors()
    }
}

impl AgentConfig {
    /// Parses TOML text (no validation beyond types and unknown keys).
    pub fn from_toml_str(s: &str) -> Result<Self, ConfigError> {
        toml::from_str(s).map_err(|e| ConfigError::Parse(e.to_string()))
    }

    /// Checks every value; returns all errors at once, each naming its key.
    pub fn validate(&self) -> Result<(), Vec<ConfigError>> {
        let mut c = Checker::new();
        c.extend(self.bridge.validate());
        c.extend(self.detector.validate());
        c.extend(self.estimator.validate());
        c.extend(self.align.validate());
        c.extend(self.alert.validate());
        c.extend(self.best.validate());
        c.extend(self.pipeline.validate());
        // The history must still hold the acceleration an event waits for.
        let (a, p) = (&self.align, &self.pipeline);
        let need = p.accel_wait_s + self.estimator.accel_filter_window_s;
        if p.accel_wait_s.is_finite() && a.accel_history_s.is_finite() {
            c.check(
                "align.accel_history_s",
                a.accel_history_s,
                a.accel_history_s > need,
                &format!("> pipeline.accel_wait_s + estimator.accel_filter_window_s = {need}"),
            );
        }
        c.extend(self.zenoh.validate());
        c.extend(self.health.validate());
        c.extend(self.journal.validate());
        c.extend(self.results.validate());
        c.extend(self.vehicles.validate());
        c.extend(self.modal.validate());
        if let Some(h) = &self.http {
            c.extend(h.validate());
        }
        c.finish()
    }

    /// The bridge of a live run (`daf run`): there is no recording, so the id comes from
    /// `[zenoh].bridge_id` and every value from `[bridge]`; each missing key is an error
    /// naming it. The result is then checked as [`Self::resolve_bridge`] does.
    pub fn live_bridge(&self) -> Result<BridgeInfo, Vec<ConfigError>> {
        let mut c = Checker::new();
        let why = " by `daf run` (a live stream carries no bridge metadata)";
        let o = &self.bridge;
        let mut need = |key: &str, v: Option<f64>| {
            v.unwrap_or_else(|| {
                c.missing(key, why);
                f64::NAN
            })
        };
        let span_m = need("bridge.span_m", o.span_m);
        let ei_nm2 = need("bridge.ei_nm2", o.ei_nm2);
        let mass_per_m_kg = need("bridge.mass_per_m_kg", o.mass_per_m_kg);
        let fn_hz = need("bridge.fn_hz", o.fn_hz);
        let damping_ratio = need("bridge.damping_ratio", o.damping_ratio);
        // A calibrated factor stands in for c (resolve_bridge derives c from it).
        let gauge_c_m = match o.strain_to_moment_factor {
            Some(_) => o.gauge_c_m.unwrap_or(f64::NAN),
            None => need("bridge.gauge_c_m", o.gauge_c_m),
        };
        let id = self.zenoh.bridge_id.clone().unwrap_or_else(|| {
            c.missing("zenoh.bridge_id", why);
            String::new()
        });
        c.finish()?;
        self.resolve_bridge(&BridgeInfo {
            id,
            span_m,
            ei_nm2,
            mass_per_m_kg,
            fn_hz,
            damping_ratio,
            gauge_c_m,
            dls: None,
        })
    }

    /// The recording's bridge with the `[bridge]` overrides and the DLS coefficients in
    /// force (config, else recording, else Eq. 8.4), checked; errors name the key and
    /// whether the value came from the recording.
    pub fn resolve_bridge(&self, rec: &BridgeInfo) -> Result<BridgeInfo, Vec<ConfigError>> {
        let o = &self.bridge;
        let pick = |ov: Option<f64>, r: f64| (ov.unwrap_or(r), ov.is_some());
        let mut out = BridgeInfo {
            id: rec.id.clone(),
            span_m: pick(o.span_m, rec.span_m).0,
            ei_nm2: pick(o.ei_nm2, rec.ei_nm2).0,
            mass_per_m_kg: pick(o.mass_per_m_kg, rec.mass_per_m_kg).0,
            fn_hz: pick(o.fn_hz, rec.fn_hz).0,
            damping_ratio: pick(o.damping_ratio, rec.damping_ratio).0,
            gauge_c_m: pick(o.gauge_c_m, rec.gauge_c_m).0,
            dls: Some(self.estimator.dls.or(rec.dls).unwrap_or_default()),
        };
        // Eq. 8.6 with the calibrated K: M = K·ε = EI·ε/c with c = EI/K.
        let gauge_set = o.gauge_c_m.is_some() || o.strain_to_moment_factor.is_some();
        if let Some(k) = o.strain_to_moment_factor {
            out.gauge_c_m = out.ei_nm2 / k;
        }
        let mut c = Checker::new();
        let src = |set: bool| if set { "" } else { " (from the recording)" };
        for (key, ov, v) in [
            ("bridge.span_m", o.span_m, out.span_m),
            ("bridge.ei_nm2", o.ei_nm2, out.ei_nm2),
            ("bridge.fn_hz", o.fn_hz, out.fn_hz),
            ("bridge.gauge_c_m", gauge_set.then_some(0.0), out.gauge_c_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                c.fail(key, "> 0", format!("{v}{}", src(ov.is_some())));
            }
        }
        if self.estimator.kind == EstimatorKind::Modal {
            let v = out.mass_per_m_kg;
            if !(v.is_finite() && v > 0.0) {
                c.fail(
                    "bridge.mass_per_m_kg",
                    "> 0 (estimator.kind = \"modal\" needs it)",
                    format!("{v}{}", src(o.mass_per_m_kg.is_some())),
                );
            }
        }
        if let Some(d) = out.dls {
            if !(d.a.is_finite() && d.b.is_finite() && d.exponent.is_finite()) {
                c.fail(
                    "estimator.dls",
                    "finite",
                    format!("{d:?}{}", src(self.estimator.dls.is_some())),
                );
            }
        }
        c.finish().map(|()| out)
    }
}

/// An [`AgentConfig`] checked once and compiled with the bridge it is for (the recording's
/// description with the `[bridge]` overrides, or `[bridge]` alone live): what
/// [`super::pipeline::Pipeline::new`] takes, so nothing downstream validates or resolves again.
#[derive(Debug, Clone, PartialEq)]
pub struct CompiledConfig {
    config: AgentConfig,
    bridge: BridgeInfo,
}

impl CompiledConfig {
    /// The configuration (valid).
    pub fn config(&self) -> &AgentConfig {
        &self.config
    }

    /// The resolved bridge (overrides applied, DLS coefficients in force, checked).
    pub fn bridge(&self) -> &BridgeInfo {
        &self.bridge
    }

    /// How much of each stream an evidence window may need, ns
    /// ([`crate::signal::evidence::RecentBatches`]): an event is cut when it comes out of
    /// the pipeline, and its strain began up to pre-trigger + the longest event +
    /// post-trigger before its end; it may wait for the acceleration (and its filter
    /// window) after that.
    pub fn evidence_span_ns(&self) -> u64 {
        let c = &self.config;
        let (d, p) = (&c.detector, &c.pipeline);
        let span_s = d.pre_trigger_s
            + d.max_event_duration_s
            + d.post_trigger_s
            + p.accel_wait_s
            + c.estimator.accel_filter_window_s
            + 1.0;
        (span_s * 1e9) as u64
    }

    /// Event ids go on from `next_event_id` when that is later than `[pipeline]
    /// first_event_id` (a journal's next id after a restart).
    pub fn resume_event_ids(&mut self, next_event_id: u64) {
        let p = &mut self.config.pipeline;
        p.first_event_id = p.first_event_id.max(next_event_id);
    }
}

impl AgentConfig {
    /// Validates and resolves the bridge of a recording `rec` ([`Self::resolve_bridge`]):
    /// every error of both, the configuration's first.
    pub fn compile(self, rec: &BridgeInfo) -> Result<CompiledConfig, Vec<ConfigError>> {
        let mut errs = self.validate().err().unwrap_or_default();
        match self.resolve_bridge(rec) {
            Ok(bridge) if errs.is_empty() => Ok(CompiledConfig {
                config: self,
                bridge,
            }),
            Ok(_) => Err(errs),
            Err(e) => {
                errs.extend(e);
                Err(errs)
            }
        }
    }

    /// Validates and takes the bridge of a live run from `[bridge]` and `[zenoh].bridge_id`
    /// ([`Self::live_bridge`], checked once the rest is valid).
    pub fn compile_live(self) -> Result<CompiledConfig, Vec<ConfigError>> {
        self.validate()?;
        let bridge = self.live_bridge()?;
        Ok(CompiledConfig {
            config: self,
            bridge,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::core::estimate::{AccelFilter, DEFAULT_BANDPASS_LOW_FACTOR};
    use crate::agent::live::session::{UsrPwdConfig, ZenohMode, DEFAULT_ZENOH_LISTEN};
    use crate::signal::DlsCoefficients;

    #[test]
    fn empty_file_is_the_defaults_and_valid() {
        let c = AgentConfig::from_toml_str("").unwrap();
        assert_eq!(c, AgentConfig::default());
        c.validate().unwrap();
    }

    #[test]
    fn shipped_agent_toml_parses_validates_and_equals_defaults() {
        let text = include_str!("../../../config/agent.toml");
        let c = AgentConfig::from_toml_str(text).unwrap();
        c.validate().unwrap();
        assert_eq!(c, AgentConfig::default());
    }

    #[test]
    fn unknown_keys_are_rejected() {
        for bad in [
            "[detector]\nthreshold = 3\n",
            "[nope]\n",
            "[alert]\nrule = \"fixed\"\nlanes = 2\n",
            "[estimator]\naccel_filter = { kind = \"lowpass\", cutoff = 3 }\n",
        ] {
            let e = AgentConfig::from_toml_str(bad).unwrap_err();
            assert!(matches!(e, ConfigError::Parse(_)), "{bad}: {e}");
        }
    }

    #[test]
    fn tagged_enums_parse() {
        let c = AgentConfig::from_toml_str(
            "[alert]\nrule = \"en1991\"\nlanes = 1\n[estimator]\n\
             accel_filter = { kind = \"bandpass\", high_factor = 3.0 }\n",
        )
        .unwrap();
        assert_eq!(c.alert, AlertRule::En1991 { lanes: 1 });
        assert_eq!(
            c.estimator.accel_filter,
            AccelFilter::Bandpass {
                low_factor: DEFAULT_BANDPASS_LOW_FACTOR,
                high_factor: 3.0
            }
        );
        let c = AgentConfig::from_toml_str("[alert]\nrule = \"tmh7\"\n").unwrap();
        assert_eq!(c.alert, AlertRule::Tmh7);
    }

    #[test]
    fn validate_lists_every_error_with_its_key() {
        let mut c = AgentConfig::default();
        c.bridge.fn_hz = Some(-1.0);
        c.detector.threshold_ue = Threshold::Fixed(-3.0);
        c.detector.hysteresis = 1.5;
        c.estimator.strain_only_filter_order = 3;
        c.estimator.accel_filter = AccelFilter::Lowpass { cutoff_hz: 0.0 };
        c.align.accel_history_s = 5.0;
        c.alert = AlertRule::Fixed { daf: f64::NAN };
        let errs = c.validate().unwrap_err();
        let text: Vec<String> = errs.iter().map(|e| e.to_string()).collect();
        let expect = [
            "bridge.fn_hz must be > 0, got -1",
            "detector.threshold_ue must be > 0, got -3",
            "detector.hysteresis must be in (0, 1], got 1.5",
            "estimator.accel_filter.cutoff_hz must be > 0, got 0",
            "estimator.strain_only_filter_order must be an even number from 2 to 8, got 3",
            "alert.daf must be > 1, got NaN",
            "align.accel_history_s must be > pipeline.accel_wait_s + \
             estimator.accel_filter_window_s = 15, got 5",
        ];
        for e in expect {
            assert!(text.iter().any(|t| t == e), "missing {e:?} in {text:#?}");
        }
        assert_eq!(text.len(), expect.len(), "{text:#?}");
    }

    #[test]
    fn threshold_is_a_number_or_auto_with_named_rule_errors() {
        let c = AgentConfig::from_toml_str("[detector]\nthreshold_ue = 3\n").unwrap();
        assert_eq!(c.detector.threshold_ue, Threshold::Fixed(3.0));
        let c = AgentConfig::from_toml_str(
            "[detector]\nthreshold_ue = \"auto\"\n[detector.trigger]\nreference_mass_kg = 5000\n",
        )
        .unwrap();
        assert_eq!(c.detector.threshold_ue, Threshold::Auto);
        assert_eq!(c.detector.trigger.reference_mass_kg, 5000.0);
        c.validate().unwrap();
        let e = AgentConfig::from_toml_str("[detector]\nthreshold_ue = \"high\"\n").unwrap_err();
        assert!(e.to_string().contains("a number of µε or \"auto\""), "{e}");
        assert!(
            AgentConfig::from_toml_str("[detector.trigger]\nsigma = 8\n").is_err(),
            "unknown rule keys"
        );
        let mut c = AgentConfig::default();
        c.detector.threshold_ue = Threshold::Auto;
        c.detector.trigger.fraction_of_reference = 1.5;
        c.detector.trigger.min_ue = 20.0;
        c.detector.trigger.noise_window_s = 0.0;
        c.detector.saturation_limit_ue = 10.0;
        let errs = c.validate().unwrap_err();
        assert_eq!(
            crate::check::join(&errs, "\n").lines().collect::<Vec<_>>(),
            [
                "detector.trigger.fraction_of_reference must be in (0, 1], got 1.5",
                "detector.trigger.max_ue must be >= detector.trigger.min_ue = 20, got 10",
                "detector.trigger.noise_window_s must be > 0, got 0",
                "detector.saturation_limit_ue must be > detector.trigger.max_ue = 10, got 10",
            ]
        );
    }

    #[test]
    fn modal_estimator_keys_parse_and_validate_with_every_error() {
        let c = AgentConfig::from_toml_str(
            "[estimator]\nkind = \"modal\"\nmodal_kappa = 1.2\nmodal_a0_mps2 = -0.01\n",
        )
        .unwrap();
        c.validate().unwrap();
        assert_eq!(c.estimator.kind, EstimatorKind::Modal);
        assert_eq!(
            (c.estimator.modal_kappa, c.estimator.modal_a0_mps2),
            (1.2, -0.01)
        );
        assert!(AgentConfig::from_toml_str("[estimator]\nkind = \"wim\"\n").is_err());
        let mut c = AgentConfig::default();
        c.estimator.kind = EstimatorKind::Modal;
        c.estimator.modal_kappa = 0.0;
        c.estimator.modal_a0_mps2 = f64::INFINITY;
        c.detector.threshold_ue = Threshold::Fixed(0.0);
        let text: Vec<String> = c
            .validate()
            .unwrap_err()
            .iter()
            .map(|e| e.to_string())
            .collect();
        assert_eq!(
            text,
            [
                "detector.threshold_ue must be > 0, got 0",
                "estimator.modal_kappa must be > 0, got 0",
                "estimator.modal_a0_mps2 must be finite, got inf",
            ]
        );
        // The modal estimator needs the bridge's mass per metre.
        let mut rec = crate::signal::test_bridge(None);
        rec.mass_per_m_kg = 0.0;
        let c = AgentConfig::from_toml_str("[estimator]\nkind = \"modal\"\n").unwrap();
        assert_eq!(
            c.resolve_bridge(&rec).unwrap_err()[0].to_string(),
            "bridge.mass_per_m_kg must be > 0 (estimator.kind = \"modal\" needs it), \
             got 0 (from the recording)"
        );
        assert!(AgentConfig::default().resolve_bridge(&rec).is_ok());
    }

    #[test]
    fn resolve_bridge_applies_overrides_and_names_recording_values() {
        let rec = BridgeInfo {
            id: "b1".into(),
            span_m: 30.0,
            ei_nm2: 7.9e10,
            mass_per_m_kg: 21068.0,
            fn_hz: 0.0,
            damping_ratio: 0.03,
            gauge_c_m: 1.1,
            dls: None,
        };
        let mut c = AgentConfig::default();
        let errs = c.resolve_bridge(&rec).unwrap_err();
        assert_eq!(
            errs[0].to_string(),
            "bridge.fn_hz must be > 0, got 0 (from the recording)"
        );
        c.bridge.fn_hz = Some(3.39);
        let b = c.resolve_bridge(&rec).unwrap();
        assert_eq!(b.fn_hz, 3.39);
        assert_eq!(b.dls, Some(DlsCoefficients::EQ_8_4));
    }

    #[test]
    fn zenoh_section_parses_and_validates_with_keys() {
        let c = AgentConfig::from_toml_str(
            "[zenoh]\nbridge_id = \"b1\"\nmode = \"client\"\n\
             connect = [\"tcp/127.0.0.1:7447\"]\nmulticast_scouting = false\n",
        )
        .unwrap();
        c.validate().unwrap();
        assert_eq!(c.zenoh.mode, Some(ZenohMode::Client));
        assert_eq!(c.zenoh.listen_or_default(), vec![DEFAULT_ZENOH_LISTEN]);
        assert!(AgentConfig::from_toml_str("[zenoh]\nmode = \"router\"\n").is_err());
        assert!(AgentConfig::from_toml_str("[zenoh]\nlisten_on = []\n").is_err());

        let mut c = AgentConfig::default();
        c.zenoh.bridge_id = Some("a/b".into());
        c.zenoh.listen = Some(vec!["tcp/127.0.0.1:7447".into(), "nonsense".into()]);
        c.zenoh.mode = Some(ZenohMode::Client);
        c.zenoh.queue_capacity = Some(0);
        c.zenoh.usrpwd = Some(UsrPwdConfig {
            user: Some("agent:b1".into()),
            ..UsrPwdConfig::default()
        });
        let text: Vec<String> = c
            .validate()
            .unwrap_err()
            .iter()
            .map(|e| e.to_string())
            .collect();
        for key in [
            "zenoh.bridge_id",
            "zenoh.listen[1]",
            "zenoh.connect",
            "zenoh.queue_capacity",
            "zenoh.usrpwd must be `user` and `password_file` both or neither",
            "zenoh.usrpwd.user must be a non-empty name without ':'",
        ] {
            assert!(
                text.iter().any(|t| t.starts_with(key)),
                "{key} in {text:#?}"
            );
        }
        assert_eq!(text.len(), 6, "{text:#?}");
    }

    #[test]
    fn tls_section_parses_and_a_tls_endpoint_needs_it() {
        let c = AgentConfig::from_toml_str(
            "[zenoh]\nlisten = [\"tls/127.0.0.1:7447\"]\n[zenoh.tls]\ncertificate = \"a.pem\"\n\
             private_key = \"k.pem\"\nroot_ca_certificate = \"ca.pem\"\nmutual = true\n",
        )
        .unwrap();
        let t = c.zenoh.tls.as_ref().unwrap();
        assert!(t.mutual && t.verify_name_on_connect);
        assert_eq!(t.private_key, std::path::Path::new("k.pem"));
        assert_eq!(c.validate().is_ok(), cfg!(feature = "tls"));
        assert!(AgentConfig::from_toml_str("[zenoh.tls]\ncertificate = \"a.pem\"\n").is_err());
        let mut c = c;
        c.zenoh.tls = None;
        let errs = c.validate().unwrap_err();
        assert!(
            errs[0]
                .to_string()
                .starts_with("zenoh.tls is required by a tls/ endpoint"),
            "{errs:?}"
        );
    }

    #[test]
    fn a_calibrated_factor_replaces_ei_over_c() {
        // `daf calibrate --patch-form factor`: K = M/ε replaces EI/c (Eq. 8.6), so the
        // bridge's c is EI/K and a live config needs no gauge_c_m.
        let mut c = AgentConfig::default();
        c.zenoh.bridge_id = Some("b1".into());
        c.bridge = BridgeOverrides {
            span_m: Some(30.0),
            ei_nm2: Some(7.9e10),
            mass_per_m_kg: Some(21068.0),
            fn_hz: Some(3.39),
            damping_ratio: Some(0.03),
            gauge_c_m: None,
            strain_to_moment_factor: Some(9.0e10),
        };
        let b = c.live_bridge().unwrap();
        assert_eq!(b.gauge_c_m, 7.9e10 / 9.0e10);
        assert!((b.ei_nm2 / b.gauge_c_m - 9.0e10).abs() < 1.0);
        // Given both, the factor wins (a calibration patch pasted over the drawings' c).
        c.bridge.gauge_c_m = Some(1.1);
        assert_eq!(c.live_bridge().unwrap().gauge_c_m, 7.9e10 / 9.0e10);
        c.bridge.strain_to_moment_factor = Some(-1.0);
        let errs: Vec<String> = c
            .validate()
            .unwrap_err()
            .iter()
            .map(|e| e.to_string())
            .collect();
        assert!(
            errs.iter()
                .any(|e| e.starts_with("bridge.strain_to_moment_factor")),
            "{errs:?}"
        );
    }

    #[test]
    fn http_section_is_off_when_absent_and_validated_with_its_keys() {
        assert_eq!(AgentConfig::default().http, None);
        let c = AgentConfig::from_toml_str("[http]\n").unwrap();
        assert_eq!(c.http, Some(HttpConfig::default()));
        c.validate().unwrap();
        let c = AgentConfig::from_toml_str(
            "[http]\nlisten = \"0.0.0.0\"\nhistory_events = 0\n[detector]\nthreshold_ue = -1\n",
        )
        .unwrap();
        let text: Vec<String> = c
            .validate()
            .unwrap_err()
            .iter()
            .map(|e| e.to_string())
            .collect();
        assert_eq!(text.len(), 3, "{text:#?}");
        assert_eq!(text[0], "detector.threshold_ue must be > 0, got -1");
        assert!(text[1].starts_with("http.listen must be an IP address and a port"));
        assert_eq!(text[2], "http.history_events must be >= 1, got 0");
        let e = AgentConfig::from_toml_str("[http]\nport = 9464\n").unwrap_err();
        assert!(e.to_string().contains("unknown field `port`"), "{e}");
    }

    #[test]
    fn live_bridge_names_every_missing_key() {
        let mut c = AgentConfig::default();
        c.bridge.span_m = Some(30.0);
        let text: Vec<String> = c
            .live_bridge()
            .unwrap_err()
            .iter()
            .map(|e| e.to_string())
            .collect();
        for key in [
            "bridge.ei_nm2",
            "bridge.mass_per_m_kg",
            "bridge.fn_hz",
            "bridge.damping_ratio",
            "bridge.gauge_c_m",
            "zenoh.bridge_id",
        ] {
            assert!(
                text.iter()
                    .any(|t| t.starts_with(&format!("{key} is required"))),
                "{key} in {text:#?}"
            );
        }
        assert_eq!(text.len(), 6);
        c.bridge = BridgeOverrides {
            span_m: Some(30.0),
            ei_nm2: Some(7.9e10),
            mass_per_m_kg: Some(21068.0),
            fn_hz: Some(3.39),
            damping_ratio: Some(0.03),
            gauge_c_m: Some(1.1),
            strain_to_moment_factor: None,
        };
        c.zenoh.bridge_id = Some("b1".into());
        let b = c.live_bridge().unwrap();
        assert_eq!((b.id.as_str(), b.fn_hz), ("b1", 3.39));
        assert_eq!(b.dls, Some(DlsCoefficients::EQ_8_4));
    }

    #[test]
    fn shipped_live_example_parses_and_gives_a_live_bridge() {
        let text = include_str!("../../../config/agent-live-example.toml");
        let c = AgentConfig::from_toml_str(text).unwrap();
        c.validate().unwrap();
        c.live_bridge().unwrap();
    }
}
