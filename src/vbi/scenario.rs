//! Scenario descriptions (serde/TOML) and the runner of one crossing: bridge, vehicle
//! preset with any parameter overridden, speed, road, seed, time step, mesh and approach.
//! Also the deterministic Monte Carlo fan-out across cores (rayon): every item draws from
//! its own seed, derived from the base seed and its index, so results do not depend on the
//! number of threads.

use super::beam::{Beam, BeamSpec, Damage, Support};
use super::road::{RoadProfile, RoadSpec};
use super::solver::{simulate, CrossingResult, Method, Peak, SolverOptions, VehicleOnRoad};
use super::stock;
use super::vehicle::{AxleMechanics, Vehicle, VehicleClass, VehicleSpec};
use super::VbiError;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Which bridge: a stock span of Table 5.11, or a custom beam.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BridgeSection {
    /// Identifier used in key expressions (default `stock-{span}m` or `custom`).
    pub id: Option<String>,
    /// A stock span of Table 5.11 (10–40 m); other keys then override its values.
    pub stock_span_m: Option<f64>,
    /// Span, m (custom bridge).
    pub span_m: Option<f64>,
    /// Flexural rigidity, N·m² (or give `fn_hz`).
    pub ei_nm2: Option<f64>,
    /// First natural frequency, Hz: EI from Eq. 8.5 when `ei_nm2` is absent.
    pub fn_hz: Option<f64>,
    /// Mass per metre, kg/m.
    pub mass_per_m_kg: Option<f64>,
    /// Damping ratio (default 0.03).
    pub damping_ratio: Option<f64>,
    /// FE elements (even, default 20).
    pub n_elements: Option<usize>,
    /// Supports (default: simply supported).
    #[serde(default)]
    pub supports: Vec<Support>,
    /// Zones of stiffness loss.
    #[serde(default)]
    pub damage: Vec<Damage>,
    /// Neutral axis to soffit gauge, m (default [`default_gauge_c_m`]).
    pub gauge_c_m: Option<f64>,
}

/// Gauge distance assumed when none is given, m: overall depth `h = max(0.6, L/18 + 0.2)`
/// (beam-and-slab span/depth ≈ 18) with the neutral axis at 0.6·h above the soffit. The
/// thesis gives no depths for its stock; a real deployment configures it.
pub fn default_gauge_c_m(span_m: f64) -> f64 {
    0.6 * (span_m / 18.0 + 0.2).max(0.6)
}

/// A resolved bridge.
#[derive(Debug, Clone, PartialEq)]
pub struct BridgeModel {
    /// Identifier.
    pub id: String,
    /// Beam specification.
    pub spec: BeamSpec,
    /// Gauge distance below the neutral axis, m.
    pub gauge_c_m: f64,
}

impl BridgeSection {
    /// The stock bridge of a span.
    pub fn stock(span_m: f64) -> BridgeSection {
        BridgeSection {
            stock_span_m: Some(span_m),
            ..BridgeSection::default()
        }
    }

    /// Resolve to a beam; errors name the key.
    pub fn resolve(&self) -> Result<BridgeModel, VbiError> {
        let bad = |key: &str, why: String| VbiError::Parameter {
            key: format!("bridge.{key}"),
            why,
        };
        let mut spec = match self.stock_span_m {
            Some(s) => stock::by_span(s)
                .ok_or_else(|| {
                    bad(
                        "stock_span_m",
                        format!("no stock bridge of {s} m (10–40 m in whole metres)"),
                    )
                })?
                .beam_spec(),
            None => {
                let span = self.span_m.ok_or_else(|| {
                    bad(
                        "span_m",
                        "needed for a custom bridge (or give stock_span_m)".into(),
                    )
                })?;
                let mass = self
                    .mass_per_m_kg
                    .ok_or_else(|| bad("mass_per_m_kg", "needed for a custom bridge".into()))?;
                let zeta = self.damping_ratio.unwrap_or(stock::DAMPING);
                match (self.ei_nm2, self.fn_hz) {
                    (Some(ei), _) => BeamSpec::simply_supported(span, ei, mass, zeta),
                    (None, Some(f)) => BeamSpec::from_frequency(span, mass, f, zeta),
                    (None, None) => {
                        return Err(bad(
                            "ei_nm2",
                            "give ei_nm2 or fn_hz for a custom bridge".into(),
                        ))
                    }
                }
            }
        };
        if self.stock_span_m.is_some() {
            if let Some(m) = self.mass_per_m_kg {
                spec.mass_per_m_kg = m;
            }
            if let Some(ei) = self.ei_nm2 {
                spec.ei_nm2 = ei;
            }
        }
        if let Some(z) = self.damping_ratio {
            spec.damping_ratio = z;
        }
        if let Some(n) = self.n_elements {
            spec.n_elements = n;
        }
        spec.supports = self.supports.clone();
        spec.damage = self.damage.clone();
        spec.validate().map_err(VbiError::Invalid)?;
        let gauge = self
            .gauge_c_m
            .unwrap_or_else(|| default_gauge_c_m(spec.length_m));
        if !(gauge.is_finite() && gauge > 0.0) {
            return Err(bad("gauge_c_m", format!("must be > 0, got {gauge}")));
        }
        let id = self.id.clone().unwrap_or_else(|| match self.stock_span_m {
            Some(s) => format!("stock-{s}m"),
            None => "custom".into(),
        });
        Ok(BridgeModel {
            id,
            spec,
            gauge_c_m: gauge,
        })
    }
}

/// A vehicle preset with optional overrides of any parameter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleSection {
    /// Preset: `moving-force`, `sprung-mass`, `quarter-car`, `two-axle`, `sa5`, `sa6`, `bd7`.
    pub preset: VehicleClass,
    /// Static axle loads, kg.
    pub axle_loads_kg: Option<Vec<f64>>,
    /// Axle spacings, m.
    pub axle_spacings_m: Option<Vec<f64>>,
    /// Mechanics per axle.
    pub axles: Option<Vec<AxleMechanics>>,
    /// Tractor mass without axles, kg.
    pub tractor_mass_kg: Option<f64>,
    /// Fifth wheel ahead of the drive-group centroid, m.
    pub fifth_wheel_lead_m: Option<f64>,
    /// B-coupling ahead of trailer 1's group centroid, m.
    pub b_coupling_lead_m: Option<f64>,
    /// Trailer CG fraction kingpin → axle group.
    pub trailer_cg_fraction: Option<f64>,
    /// Body overhang for pitch inertia, m.
    pub body_overhang_m: Option<f64>,
}

impl VehicleSection {
    /// The preset's mean vehicle.
    pub fn preset(class: VehicleClass) -> VehicleSection {
        VehicleSection {
            preset: class,
            axle_loads_kg: None,
            axle_spacings_m: None,
            axles: None,
            tractor_mass_kg: None,
            fifth_wheel_lead_m: None,
            b_coupling_lead_m: None,
            trailer_cg_fraction: None,
            body_overhang_m: None,
        }
    }

    /// Apply the overrides to the preset's mean vehicle.
    pub fn resolve(&self) -> Result<VehicleSpec, VbiError> {
        let mut v = VehicleSpec::mean(self.preset);
        if let Some(l) = &self.axle_loads_kg {
            v.axle_loads_kg = l.clone();
            if self.preset == VehicleClass::SprungMass {
                if let Some(a) = v.axles.first_mut() {
                    a.mass_kg = l.first().copied().unwrap_or(a.mass_kg);
                }
            }
        }
        if let Some(s) = &self.axle_spacings_m {
            v.axle_spacings_m = s.clone();
        }
        if let Some(a) = &self.axles {
            v.axles = a.clone();
        }
        if self.tractor_mass_kg.is_some() {
            v.tractor_mass_kg = self.tractor_mass_kg;
        }
        if let Some(x) = self.fifth_wheel_lead_m {
            v.fifth_wheel_lead_m = x;
        }
        if let Some(x) = self.b_coupling_lead_m {
            v.b_coupling_lead_m = x;
        }
        if let Some(x) = self.trailer_cg_fraction {
            v.trailer_cg_fraction = x;
        }
        if let Some(x) = self.body_overhang_m {
            v.body_overhang_m = x;
        }
        if self.preset == VehicleClass::MovingForce
            && v.axle_spacings_m.len() + 1 != v.axle_loads_kg.len()
        {
            v.axle_spacings_m = vec![0.0; v.axle_loads_kg.len().saturating_sub(1)];
        }
        v.validate().map_err(VbiError::Invalid)?;
        Ok(v)
    }
}

/// One crossing: bridge, vehicle, speed, road, seed and numerics.
#[derive(Debug, Clone, PartialEq)]
pub struct CrossingSpec {
    /// Beam.
    pub beam: BeamSpec,
    /// Vehicle.
    pub vehicle: VehicleSpec,
    /// Speed, m/s.
    pub speed_mps: f64,
    /// Road.
    pub road: RoadSpec,
    /// Road seed.
    pub seed: u64,
    /// Approach length before the bridge, m (Section 2.4.2: 100 m).
    pub approach_m: f64,
    /// Solver options.
    pub solver: SolverOptions,
}

/// Default approach length, m.
pub const APPROACH_M: f64 = 100.0;

impl CrossingSpec {
    /// The mean vehicle of a class on a stock bridge, Class A road.
    pub fn stock(
        span_m: f64,
        class: VehicleClass,
        speed_kmh: f64,
        seed: u64,
    ) -> Result<Self, VbiError> {
        Ok(CrossingSpec {
            beam: BridgeSection::stock(span_m).resolve()?.spec,
            vehicle: VehicleSpec::mean(class),
            speed_mps: speed_kmh / 3.6,
            road: RoadSpec::iso(super::road::RoadClass::A),
            seed,
            approach_m: APPROACH_M,
            solver: SolverOptions {
                dt_s: super::solver::auto_dt_s(span_m, speed_kmh / 3.6),
                ..SolverOptions::default()
            },
        })
    }
}

/// What a crossing gives: the histories and the Eq. 1.1 peak.
#[derive(Debug, Clone)]
pub struct CrossingOutcome {
    /// Histories.
    pub result: CrossingResult,
    /// Instant of maximum total moment.
    pub peak: Peak,
}

/// Run one crossing.
pub fn run_crossing(spec: &CrossingSpec) -> Result<CrossingOutcome, VbiError> {
    run_crossing_on(&Beam::new(&spec.beam)?, spec)
}

/// [`run_crossing`] on `beam`, already assembled from `spec.beam` (a study's bridges are
/// assembled once).
pub fn run_crossing_on(beam: &Beam, spec: &CrossingSpec) -> Result<CrossingOutcome, VbiError> {
    debug_assert_eq!(beam.spec, spec.beam);
    let vehicle = Vehicle::new(&spec.vehicle)?;
    let length = spec.vehicle.length_m();
    if !(spec.approach_m.is_finite() && spec.approach_m >= 0.0) {
        return Err(VbiError::Parameter {
            key: "approach_m".into(),
            why: format!("must be >= 0, got {}", spec.approach_m),
        });
    }
    let x0 = -spec.approach_m;
    let road = RoadProfile::generate(
        &spec.road,
        x0 - length - 1.0,
        spec.beam.length_m + 1.0,
        spec.seed,
    )?;
    let on = VehicleOnRoad {
        vehicle,
        x_front_0_m: x0,
        speed_mps: spec.speed_mps,
        accel_mps2: 0.0,
    };
    let result = simulate(beam, &[on], &road, &spec.solver, None)?;
    let peak = result.peak().ok_or(VbiError::Parameter {
        key: "solver".into(),
        why: "no output samples".into(),
    })?;
    Ok(CrossingOutcome { result, peak })
}

/// Seed of item `index` of a run with base seed `seed` (SplitMix64 of both).
pub fn item_seed(seed: u64, index: u64) -> u64 {
    let mut z = seed ^ index.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Map `f(index, item_seed)` over `0..n` on all cores, results in index order.
pub fn monte_carlo<T, F>(n: usize, seed: u64, f: F) -> Vec<T>
where
    T: Send,
    F: Fn(usize, u64) -> T + Sync,
{
    (0..n)
        .into_par_iter()
        .map(|i| f(i, item_seed(seed, i as u64)))
        .collect()
}

/// The solver's reference path for a spec (tests and benchmarks).
pub fn with_method(mut spec: CrossingSpec, method: Method) -> CrossingSpec {
    spec.solver.method = method;
    spec
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monte_carlo_is_deterministic_whatever_the_threads() {
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| {
                    monte_carlo(6, 42, |i, s| {
                        let spec =
                            CrossingSpec::stock(20.0, VehicleClass::TwoAxle, 60.0 + i as f64, s)
                                .unwrap();
                        run_crossing(&spec).unwrap().peak.daf
                    })
                })
        };
        assert_eq!(run(1), run(2));
    }

    /// The energy bound that ends the tail early: the peak is the same to the bit, the cut
    /// is real, and no sample of the full tail beyond the cut reaches the peak (so a wrong
    /// bound that cut too early would fail here, on a lively light-vehicle case too).
    #[test]
    fn tail_cut_by_the_energy_bound_keeps_the_peak_to_the_bit() {
        let cases = [
            (10.0, VehicleClass::Bd7, 95.0, 1),
            (20.0, VehicleClass::TwoAxle, 110.0, 2),
            (30.0, VehicleClass::Sa6, 70.0, 3),
            (40.0, VehicleClass::Bd7, 60.0, 4),
        ];
        for (span, class, kmh, seed) in cases {
            let mut spec = CrossingSpec::stock(span, class, kmh, seed).unwrap();
            spec.solver.tail_s = 3.0;
            let full = run_crossing(&spec).unwrap();
            spec.solver.stop_when_peak_settled = true;
            let cut = run_crossing(&spec).unwrap();
            assert_eq!(cut.peak, full.peak, "{span} m {kmh} km/h");
            let n = cut.result.len();
            assert!(n < full.result.len(), "{span} m: the tail was not cut");
            assert_eq!(cut.result.moment_nm[..], full.result.moment_nm[..n]);
            let later = full.result.moment_nm[n..]
                .iter()
                .fold(f64::NEG_INFINITY, |a, &b| a.max(b.abs()));
            assert!(later < full.peak.total_moment_nm, "{span} m");
        }
    }

    /// The free bridge stepped in modal coordinates against the physical Newmark step (a
    /// probe keeps a crossing on the physical path): a crossing that starts from a vibrating
    /// bridge (another's final state), runs its approach, crosses and rings for 3 s agrees
    /// in every history to 1e-9 of its largest value, and the final state too.
    #[test]
    fn free_bridge_in_modal_coordinates_equals_the_physical_step() {
        for (span, class, kmh, seed) in [
            (15.0, VehicleClass::Bd7, 90.0, 5),
            (35.0, VehicleClass::Sa6, 65.0, 6),
        ] {
            let first = CrossingSpec::stock(span, class, kmh, seed).unwrap();
            let start = run_crossing(&first).unwrap().result.final_state;
            let mut spec = CrossingSpec::stock(span, class, kmh, seed + 10).unwrap();
            spec.solver.tail_s = 3.0;
            let beam = Beam::new(&spec.beam).unwrap();
            let vehicle = Vehicle::new(&spec.vehicle).unwrap();
            let road =
                RoadProfile::generate(&spec.road, -spec.approach_m - 30.0, span + 1.0, spec.seed)
                    .unwrap();
            let on = VehicleOnRoad {
                vehicle,
                x_front_0_m: -spec.approach_m,
                speed_mps: spec.speed_mps,
                accel_mps2: 0.0,
            };
            let modal = simulate(
                &beam,
                std::slice::from_ref(&on),
                &road,
                &spec.solver,
                Some(&start),
            )
            .unwrap();
            let mut phys_opts = spec.solver.clone();
            phys_opts.probes_m = vec![span / 2.0];
            let phys = simulate(&beam, &[on], &road, &phys_opts, Some(&start)).unwrap();
            let peak = |b: &[f64]| b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            let close = |a: &[f64], b: &[f64], what: &str, scale: f64| {
                assert_eq!(a.len(), b.len(), "{what}");
                let tol = 1e-9;
                let worst = a
                    .iter()
                    .zip(b)
                    .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
                assert!(worst <= tol * scale, "{span} m {what}: {worst} of {scale}");
            };
            let (m, w, wd) = (
                peak(&phys.moment_nm),
                peak(&phys.deflection_m),
                peak(&phys.velocity_mps),
            );
            close(&modal.moment_nm, &phys.moment_nm, "moment", m);
            close(&modal.deflection_m, &phys.deflection_m, "deflection", w);
            close(
                &modal.accel_mps2,
                &phys.accel_mps2,
                "acceleration",
                peak(&phys.accel_mps2),
            );
            // The final state has decayed for 3 s: against the largest midspan deflection
            // and velocity of the crossing (its own scale is 1e-4 of them).
            close(&modal.final_state.u, &phys.final_state.u, "final u", w);
            close(&modal.final_state.v, &phys.final_state.v, "final v", wd);
            // The bridge was vibrating before the axle arrived: the modal phase did work.
            assert!(modal.moment_nm[10].abs() > 0.0);
        }
    }

    #[test]
    fn custom_bridge_errors_name_keys() {
        let b = BridgeSection {
            span_m: Some(20.0),
            ..BridgeSection::default()
        };
        assert!(b
            .resolve()
            .unwrap_err()
            .to_string()
            .contains("bridge.mass_per_m_kg"));
        let b = BridgeSection::stock(45.0);
        assert!(b
            .resolve()
            .unwrap_err()
            .to_string()
            .contains("bridge.stock_span_m"));
        let b = BridgeSection {
            span_m: Some(24.8),
            mass_per_m_kg: Some(14000.0),
            fn_hz: Some(5.1),
            ..BridgeSection::default()
        };
        let m = b.resolve().unwrap();
        let f = Beam::new(&m.spec).unwrap().frequencies_hz()[0];
        assert!((f - 5.1).abs() / 5.1 < 0.01, "{f}");
    }
}
