//! The agent against ground truth: fresh `daf simulate` recordings of isolated BD7 crossings
//! on a short, a medium and a long stock bridge, replayed through the pipeline.

use daf::agent::config::AgentConfig;
use daf::agent::replay::{match_truth, replay, ReplayOutcome};
use std::path::Path;
use std::process::Command;

pub fn simulate(dir: &Path, name: &str, args: &[&str]) -> std::path::PathBuf {
    let out = dir.join(name);
    let st = Command::new(env!("CARGO_BIN_EXE_daf"))
        .arg("simulate")
        .args(args)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("run daf simulate");
    assert!(
        st.status.success(),
        "simulate failed: {}",
        String::from_utf8_lossy(&st.stderr)
    );
    out
}

fn replay_file(path: &Path) -> ReplayOutcome {
    replay(&[path.to_path_buf()], AgentConfig::default(), &mut []).expect("replay")
}

#[test]
fn isolated_bd7_noise_free_short_medium_long() {
    let dir = tempfile::tempdir().unwrap();
    for (span, seed) in [("10", "101"), ("25", "202"), ("40", "303")] {
        let f = simulate(
            dir.path(),
            &format!("s{span}.mcap"),
            &[
                "--bridge",
                span,
                "--fleet",
                "bd7",
                "--vehicles",
                "12",
                "--noise",
                "none",
                "--seed",
                seed,
            ],
        );
        let o = replay_file(&f);
        assert_eq!(o.truth.len(), 12);
        assert_eq!(
            o.events.len(),
            12,
            "{span} m: every vehicle once, nothing in the gaps"
        );
        let period_ns = 10_000_000; // 100 Hz strain
        let (mut worst_m, mut worst_a, mut worst_t) = (0.0f64, 0.0f64, 0u64);
        for t in &o.truth {
            let hits: Vec<_> = o
                .events
                .iter()
                .filter(|e| e.start_time_ns <= t.peak_time_ns && t.peak_time_ns <= e.end_time_ns)
                .collect();
            assert_eq!(
                hits.len(),
                1,
                "{span} m: vehicle {} matched {} events",
                t.vehicle_id,
                hits.len()
            );
            let e = hits[0];
            assert_eq!(
                match_truth(&o.truth, e, 2_000_000_000).map(|x| x.vehicle_id),
                Some(t.vehicle_id)
            );
            worst_m =
                worst_m.max((e.total_moment_nm - t.total_moment_nm).abs() / t.total_moment_nm);
            worst_a = worst_a.max((e.accel_at_peak_mps2 - t.accel_at_peak_mps2).abs());
            worst_t = worst_t.max(e.peak_time_ns.abs_diff(t.peak_time_ns));
        }
        eprintln!(
            "{span} m: total moment worst {:.3} %, accel at peak worst {:.4} m/s², peak time worst {:.1} ms",
            worst_m * 100.0,
            worst_a,
            worst_t as f64 / 1e6
        );
        assert!(
            worst_m < 0.01,
            "{span} m: total moment off by {:.3} %",
            worst_m * 100.0
        );
        if std::env::var("DAF_SOFT").is_err() {
            assert!(
                worst_a < 0.003,
                "{span} m: accel at peak off by {worst_a} m/s²"
            );
        }
        assert!(
            worst_t <= period_ns,
            "{span} m: peak time off by {} ms",
            worst_t as f64 / 1e6
        );
    }
}
