//! Throughput of BD7 fleet crossings over the 31 stock bridges (Class A, fleet speeds, fresh
//! road per crossing), on all cores. `cargo run --release --example stock_throughput -- 40`
//! (crossings per bridge). Prints crossings/s and the projection for 9.9 M crossings.
use daf::vbi::fleet::FleetGenerator;
use daf::vbi::road::{RoadClass, RoadSpec};
use daf::vbi::scenario::{monte_carlo, run_crossing, CrossingSpec, APPROACH_M};
use daf::vbi::solver::{auto_dt_s, SolverOptions};
use daf::vbi::stock::STOCK;
use daf::vbi::vehicle::VehicleClass;
use rand::SeedableRng;

fn main() {
    let per_bridge: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(40);
    let fleet = FleetGenerator::new(VehicleClass::Bd7).expect("fleet");
    let n = per_bridge * STOCK.len();
    let t = std::time::Instant::now();
    let dafs = monte_carlo(n, 1, |i, seed| {
        let b = &STOCK[i % STOCK.len()];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let v = fleet.draw(&mut rng);
        let speed = v.speed_kmh / 3.6;
        let spec = CrossingSpec {
            beam: b.beam_spec(),
            vehicle: v.spec,
            speed_mps: speed,
            road: RoadSpec::iso(RoadClass::A),
            seed,
            approach_m: APPROACH_M,
            solver: SolverOptions {
                dt_s: auto_dt_s(b.span_m, speed),
                ..SolverOptions::default()
            },
        };
        run_crossing(&spec).map(|o| o.peak.daf).unwrap_or(f64::NAN)
    });
    let el = t.elapsed().as_secs_f64();
    let rate = n as f64 / el;
    let ok: Vec<f64> = dafs.iter().copied().filter(|d| d.is_finite()).collect();
    println!(
        "{n} crossings in {el:.2} s on {} threads: {rate:.0} crossings/s, mean DAF {:.4} ({} failed); 9.9 M crossings would take {:.1} h",
        rayon::current_num_threads(),
        ok.iter().sum::<f64>() / ok.len() as f64,
        n - ok.len(),
        9.9e6 / rate / 3600.0
    );
}
