//! Standard scenarios (in the manner of `russell_ode::samples`): the verification cases and
//! benchmark crossings that tests, benchmarks, examples and recordings all draw on.

use super::beam::BeamSpec;
use super::road::{RoadClass, RoadSpec};
use super::scenario::{CrossingSpec, APPROACH_M};
use super::solver::SolverOptions;
use super::stock;
use super::vehicle::{VehicleClass, VehicleSpec};

/// A constant moving force of 100 kN on the 25 m stock bridge at speed parameter
/// `alpha = c/(2·f1·L)` (Frýba), smooth road, no approach, damping `zeta`.
pub fn moving_force_25m(alpha: f64, zeta: f64) -> CrossingSpec {
    let b = stock::by_span(25.0)
        .map(|b| b.beam_spec())
        .unwrap_or_else(|| BeamSpec::simply_supported(25.0, 4.9e10, 18358.0, stock::DAMPING));
    let beam = BeamSpec {
        damping_ratio: zeta,
        ..b
    };
    let f1 = super::beam::fn_simply_supported(25.0, beam.ei_nm2, beam.mass_per_m_kg);
    let c = 2.0 * alpha * f1 * 25.0;
    CrossingSpec {
        beam,
        vehicle: VehicleSpec::moving_force(100e3),
        speed_mps: c,
        road: RoadSpec::Smooth,
        seed: 0,
        approach_m: 0.0,
        solver: SolverOptions {
            dt_s: (25.0 / c) / 2000.0,
            tail_s: 0.5,
            ..SolverOptions::default()
        },
    }
}

/// VBI-2D's sprung-mass verification case: L 25 m, E 35 GPa, I 1.3901 m⁴, 18 358 kg/m,
/// undamped; 5 750 kg on 1 595 kN/m at 25 m/s on a smooth road (stored analytical peak
/// midspan deflection 0.418545 mm at 0.436 s).
pub fn sprung_mass_vbi2d() -> CrossingSpec {
    CrossingSpec {
        beam: BeamSpec::simply_supported(25.0, 35e9 * 1.3901, 18358.0, 0.0),
        vehicle: VehicleSpec::mean(VehicleClass::SprungMass),
        speed_mps: 25.0,
        road: RoadSpec::Smooth,
        seed: 0,
        approach_m: 0.0,
        solver: SolverOptions {
            dt_s: 1e-4,
            tail_s: 0.0,
            ..SolverOptions::default()
        },
    }
}

/// The solver benchmark: BD7 mean vehicle (Tables 5.3, 5.6) on the 30 m stock bridge,
/// 100 m approach, ISO 8608 Class A (seed 1), 80 km/h, default dt and mesh.
pub fn bd7_benchmark() -> CrossingSpec {
    bd7_stock(30.0, 80.0, 1)
}

/// The BD7 mean vehicle on a stock span, Class A road.
pub fn bd7_stock(span_m: f64, speed_kmh: f64, seed: u64) -> CrossingSpec {
    CrossingSpec::stock(span_m, VehicleClass::Bd7, speed_kmh, seed)
        .expect("stock spans 10–40 m are valid")
}

/// Section 6.4.1: the SA6 mean vehicle on the 28 m stock bridge, 80 km/h, smooth road, with
/// axle-group spacings `d1`/`d2` (centre to centre): case A 4/9.4, B 4/7.1, C 5.7/7.1 m.
pub fn sa6_section_6_4_1(d1_m: f64, d2_m: f64) -> CrossingSpec {
    let mut spec =
        CrossingSpec::stock(28.0, VehicleClass::Sa6, 80.0, 0).expect("28 m is a stock span");
    // Groups {1}, {2,3}, {4,5,6} with the Table 5.7 in-group spacings of 1.35 m.
    let (s23, s45, s56) = (1.35, 1.35, 1.35);
    let g2 = s23 / 2.0; // tandem centroid behind axle 2
    let g3 = (2.0 * s45 + s56) / 3.0; // tridem centroid behind axle 4
    spec.vehicle.axle_spacings_m = vec![d1_m - g2, s23, d2_m - (s23 - g2) - g3, s45, s56];
    spec.road = RoadSpec::Smooth;
    spec.approach_m = APPROACH_M;
    spec
}

/// An ISO 8608 Class A road with the default band.
pub fn class_a() -> RoadSpec {
    RoadSpec::iso(RoadClass::A)
}
