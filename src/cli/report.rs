//! `daf report DIR [--out DIR/report] [--exponent K]`: figures (SVG + PNG) and an
//! `index.html` of a study, with the tables `daf fit` prints (`study::report`).

use super::Failure;
use crate::study::report::{write_report, ReportError};
use crate::study::{fit::FitError, read_study};
use std::path::PathBuf;

/// Arguments of `daf report`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Study directory (with study.csv).
    pub dir: PathBuf,
    /// Output directory (default: DIR/report).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Exponent of fn of the signature drawn (default: the best by CV RMSE, as `daf fit`).
    #[arg(long)]
    pub exponent: Option<u32>,
}

/// Run `daf report`.
pub fn run(args: Args) -> Result<(), Failure> {
    let path = args.dir.join("study.csv");
    let rows = read_study(&path).map_err(Failure::input)?;
    let out = args.out.unwrap_or_else(|| args.dir.join("report"));
    let w = write_report(&rows, &path, &out, args.exponent).map_err(|e| match e {
        ReportError::Fit {
            source: FitError::Exponent(_),
            ..
        } => Failure::config(e),
        ReportError::Fit { .. } | ReportError::Io { .. } => Failure::input(e),
        ReportError::Draw { .. } | ReportError::Font => Failure::internal(e),
    })?;
    for f in &w.figures {
        println!("wrote {}", out.join(format!("{}.svg", f.stem)).display());
        println!("wrote {}", out.join(format!("{}.png", f.stem)).display());
    }
    println!("wrote {}", w.index.display());
    Ok(())
}
