//! Convergence study of the time step: DAF, peak moment and corresponding acceleration at dt
//! vs dt/2 over spans, speeds and seeds. `cargo run --release --example dt_study`
use daf::vbi::scenario::{run_crossing, CrossingSpec};
use daf::vbi::vehicle::VehicleClass;

fn main() {
    for factor in [2.0, 1.0] {
        let mut worst = (0.0f64, String::new());
        let mut worst_m: f64 = 0.0;
        for span in [10.0, 20.0, 30.0, 40.0] {
            for speed in [60.0, 80.0, 100.0, 120.0] {
                for seed in 0..3 {
                    let mut s = CrossingSpec::stock(span, VehicleClass::Bd7, speed, seed).unwrap();
                    let dt = s.solver.dt_s * factor;
                    s.solver.dt_s = dt;
                    let a = run_crossing(&s).unwrap().peak;
                    s.solver.dt_s = dt / 2.0;
                    let b = run_crossing(&s).unwrap().peak;
                    let d = (a.daf - b.daf).abs() / b.daf;
                    worst_m = worst_m
                        .max((a.total_moment_nm - b.total_moment_nm).abs() / b.total_moment_nm);
                    if d > worst.0 {
                        worst = (d, format!("span {span} speed {speed} seed {seed}: DAF {:.4}/{:.4} t {:.4}/{:.4} M {:.0}/{:.0} Ms {:.0}/{:.0}",
                            a.daf, b.daf, a.t_s, b.t_s, a.total_moment_nm, b.total_moment_nm, a.static_moment_nm, b.static_moment_nm));
                    }
                }
            }
        }
        println!("dt = {factor} x auto_dt: worst DAF change {:.4} % ({}); worst peak-moment change {:.4} %", worst.0 * 100.0, worst.1, worst_m * 100.0);
    }
}
