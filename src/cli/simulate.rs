//! `daf simulate`: synthetic sensor recordings with ground truth (filled in by the simulate
//! work).

use super::Failure;

/// Arguments of `daf simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Scenario file (TOML).
    #[arg(long)]
    pub scenario: Option<std::path::PathBuf>,
}

/// Run `daf simulate`.
pub fn run(_args: Args) -> Result<(), Failure> {
    Err(Failure::internal(anyhow::anyhow!(
        "simulate is not implemented yet"
    )))
}
