//! `daf validate`: thesis Section 8.6.1 — a bridge outside the stock (default Vransko:
//! L 24.8 m, f1 5.1 Hz, E 35 GPa, mass back-estimated), N BD7 from the fleet simulated and
//! then run through the agent's own pipeline; mean DAF by the VBI vs by the DLS method and the
//! static-load prediction error, beside the thesis's 1.0396 / 1.0350 / 1.7 % / 11.5 %, for
//! Eq. 8.4 and for every signature given with `--dls`.

use super::Failure;
use crate::agent::config::AgentConfig;
use crate::agent::replay::{match_truth, replay};
use crate::simulate::{self, Outputs, Overrides, Scenario};
use anyhow::Context;
use std::path::{Path, PathBuf};

/// Arguments of `daf validate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Vehicles to simulate.
    #[arg(long, default_value_t = 2000)]
    pub vehicles: u64,
    /// Base seed.
    #[arg(long, default_value_t = 86)]
    pub seed: u64,
    /// Signature files (`[estimator.dls]` sections, e.g. from `daf fit`) to compare with
    /// Eq. 8.4; default `config/dls/bd7-fitted.toml` when it exists.
    #[arg(long)]
    pub dls: Vec<PathBuf>,
    /// Keep the simulated recording here instead of a temporary file.
    #[arg(long)]
    pub recording: Option<PathBuf>,
}

/// The Vransko scenario (thesis Chapter 4, Section 8.6.1): BD7 fleet, Class A, noise-free.
pub fn vransko_scenario(vehicles: u64, seed: u64) -> String {
    format!(
        "seed = {seed}\nvehicles = {vehicles}\ngap_s = 6.0\n[bridge]\nid = \"vransko\"\nspan_m = 24.8\n\
         mass_per_m_kg = {}\nfn_hz = 5.1\ndamping_ratio = 0.03\n[fleet]\nclass = \"bd7\"\n\
         [road]\nkind = \"iso8608\"\nclass = \"A\"\n[sensors]\npreset = \"none\"\n",
        crate::vbi::stock::VRANSKO_MASS_PER_M_KG
    )
}

/// Run `daf validate`.
pub fn run(args: Args) -> Result<(), Failure> {
    let tmp = std::env::temp_dir().join(format!("daf-validate-{}.mcap", std::process::id()));
    let rec = args.recording.clone().unwrap_or_else(|| tmp.clone());
    let scen = Scenario::from_toml(
        &vransko_scenario(args.vehicles, args.seed),
        Path::new("vransko"),
    )
    .map_err(Failure::internal)?;
    let plan = scen
        .resolve(&Overrides::default(), None)
        .map_err(Failure::config)?;
    let t0 = std::time::Instant::now();
    let sum = simulate::run(
        &plan,
        &Outputs {
            mcap: Some(rec.clone()),
            ..Outputs::default()
        },
    )
    .map_err(Failure::internal)?;
    eprintln!(
        "simulated {} BD7 on Vransko in {:.1} s",
        sum.vehicles,
        t0.elapsed().as_secs_f64()
    );
    let mut sigs: Vec<(String, AgentConfig)> = vec![("Eq. 8.4".into(), AgentConfig::default())];
    let mut files = args.dls.clone();
    if files.is_empty() && Path::new("config/dls/bd7-fitted.toml").exists() {
        files.push("config/dls/bd7-fitted.toml".into());
    }
    for f in files {
        let text = std::fs::read_to_string(&f)
            .with_context(|| format!("{}: cannot read", f.display()))
            .map_err(Failure::config)?;
        let cfg = AgentConfig::from_toml_str(&text)
            .map_err(|e| Failure::config(anyhow::anyhow!("{}: {e}", f.display())))?;
        sigs.push((f.display().to_string(), cfg));
    }
    println!(
        "Section 8.6.1 check: {} BD7 on Vransko (L 24.8 m, f1 5.1 Hz), Class A",
        sum.vehicles
    );
    println!(
        "  {:<32} {:>9} {:>9} {:>12} {:>12} {:>8}",
        "signature", "DAF VBI", "DAF DLS", "static err", "static max", "matched"
    );
    println!(
        "  {:<32} {:>9} {:>9} {:>11}% {:>11}% {:>8}",
        "thesis (Eq. 8.4, its solver)", "1.0396", "1.0350", "1.7", "11.5", "2000"
    );
    for (name, cfg) in sigs {
        let o = replay(std::slice::from_ref(&rec), cfg, &mut []).map_err(Failure::input)?;
        let mut pairs = Vec::new();
        for e in &o.events {
            if let (Some(t), Some(d)) = (match_truth(&o.truth, e, 2_000_000_000), e.daf) {
                pairs.push((
                    t.daf,
                    d,
                    ((e.static_moment_nm - t.static_moment_nm) / t.static_moment_nm).abs(),
                ));
            }
        }
        let n = pairs.len().max(1) as f64;
        let vbi = pairs.iter().map(|p| p.0).sum::<f64>() / n;
        let dls = pairs.iter().map(|p| p.1).sum::<f64>() / n;
        let err = pairs.iter().map(|p| p.2).sum::<f64>() / n * 100.0;
        let max = pairs.iter().map(|p| p.2).fold(0.0, f64::max) * 100.0;
        println!(
            "  {:<32} {vbi:>9.4} {dls:>9.4} {err:>11.2}% {max:>11.2}% {:>8}",
            name,
            pairs.len()
        );
    }
    if args.recording.is_none() {
        let _ = std::fs::remove_file(&tmp);
    }
    Ok(())
}
