//! Profile helper: runs the benchmark crossing N times (default 200).
//! `cargo run --release --example profile_crossing -- 200`
use daf::vbi::scenario::{run_crossing, CrossingSpec};
use daf::vbi::vehicle::VehicleClass;

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(200);
    let spec = CrossingSpec::stock(30.0, VehicleClass::Bd7, 80.0, 1).expect("spec");
    let t = std::time::Instant::now();
    let mut s = 0.0;
    for _ in 0..n {
        s += run_crossing(&spec).expect("run").peak.daf;
    }
    let dt = t.elapsed().as_secs_f64() / n as f64;
    println!(
        "{:.3} ms per crossing (mean DAF {:.5})",
        dt * 1e3,
        s / n as f64
    );
}
