//! What `daf replay` and `daf run` share: the local outputs (table or JSON lines, results
//! MCAP) and loading an agent configuration with every error listed.

use super::Failure;
use crate::agent::core::config::{AgentConfig, CompiledConfig};
use crate::agent::sink::jsonl::JsonlSink;
use crate::agent::sink::mcap::McapSink;
use crate::agent::sink::table::TableSink;
use crate::agent::sink::{Sink, SinkError};
use crate::check::{self, ConfigError};
use anyhow::Context;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Output format on stdout (or `--output`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// A readable table, one row per vehicle.
    Table,
    /// One JSON object per line (`"type": "event" | "alert"`).
    Jsonl,
}

/// Output format of the study commands that print rows (`daf validate`, `daf accuracy`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RowFormat {
    /// A readable table.
    Table,
    /// One JSON object per row (JSON lines).
    Json,
}

/// The local outputs shared by `daf replay` and `daf run`.
#[derive(Debug, clap::Args)]
pub struct OutputArgs {
    /// Output format.
    #[arg(long, value_enum, default_value = "table")]
    pub format: Format,
    /// Write the table/JSON lines to this file instead of stdout.
    #[arg(long)]
    pub output: Option<PathBuf>,
    /// Also write events and alerts to a results MCAP (valid after SIGINT/SIGTERM too).
    #[arg(long)]
    pub results: Option<PathBuf>,
    /// No summary on stderr.
    #[arg(long)]
    pub quiet: bool,
}

impl OutputArgs {
    /// The table or JSON-lines sink, then the results MCAP when asked for (its bridge from
    /// `bridge`, called only then). `line_buffered` flushes every line (live use).
    pub fn sinks(
        &self,
        truth_column: bool,
        line_buffered: bool,
        bridge: impl FnOnce() -> Result<crate::signal::BridgeInfo, Failure>,
    ) -> Result<Vec<Box<dyn Sink>>, Failure> {
        let out: Box<dyn Write> = match &self.output {
            Some(p) => {
                let f = std::fs::File::create(p)
                    .with_context(|| format!("{}: cannot create", p.display()))
                    .map_err(Failure::config)?;
                if line_buffered {
                    Box::new(std::io::LineWriter::new(f))
                } else {
                    Box::new(std::io::BufWriter::new(f))
                }
            }
            None if line_buffered => Box::new(std::io::stdout()),
            None => Box::new(std::io::stdout().lock()),
        };
        let mut sinks: Vec<Box<dyn Sink>> = Vec::new();
        match self.format {
            Format::Table => sinks.push(Box::new(TableSink::new(out, truth_column))),
            Format::Jsonl => sinks.push(Box::new(JsonlSink::new(out))),
        }
        if let Some(p) = &self.results {
            let b = bridge()?;
            sinks.push(Box::new(
                McapSink::create(p, &b)
                    .with_context(|| format!("{}: cannot create results file", p.display()))
                    .map_err(Failure::config)?,
            ));
        }
        Ok(sinks)
    }
}

/// Finish every sink (each is tried); the first error, if any.
pub fn finish_sinks(sinks: Vec<Box<dyn Sink>>) -> Option<SinkError> {
    let mut first = None;
    for s in sinks {
        if let Err(e) = s.finish() {
            first.get_or_insert(e);
        }
    }
    first
}

/// Load and check an agent configuration; every error is listed.
pub fn load_config(path: Option<&Path>) -> Result<AgentConfig, Failure> {
    let Some(p) = path else {
        return Ok(AgentConfig::default());
    };
    let text = std::fs::read_to_string(p)
        .with_context(|| format!("{}: cannot read", p.display()))
        .map_err(Failure::config)?;
    let cfg = AgentConfig::from_toml_str(&text)
        .map_err(|e| Failure::config(anyhow::anyhow!("{}: {e}", p.display())))?;
    if let Err(errs) = cfg.validate() {
        return Err(config_errors(p, &errs));
    }
    let mut errs = crate::agent::live::secrets::check(&cfg.zenoh, p)
        .err()
        .unwrap_or_default();
    if let Some(Err(e)) = cfg.http.as_ref().map(|h| h.check_secrets()) {
        errs.extend(e);
    }
    if !errs.is_empty() {
        let list: Vec<String> = errs.iter().map(|e| format!("  {e}")).collect();
        return Err(Failure::config(anyhow::anyhow!(
            "{}: refused, secrets are exposed:\n{}",
            p.display(),
            list.join("\n")
        )));
    }
    Ok(cfg)
}

/// What `daf run` checks beyond [`load_config`]: the bridge complete without a recording
/// (every `[bridge]` value, `[zenoh].bridge_id`) and a Zenoh configuration Zenoh accepts.
/// `daf validate-config --live` runs the same.
pub fn compile_live(cfg: AgentConfig, path: &Path) -> Result<CompiledConfig, Failure> {
    let compiled = cfg
        .compile_live()
        .map_err(|errs| config_errors(path, &errs))?;
    crate::agent::live::session::zenoh_config(&compiled.config().zenoh)
        .map_err(|e| Failure::config(anyhow::anyhow!("{}: {e}", path.display())))?;
    Ok(compiled)
}

/// Every error of the configuration file `path`, one per line (exit 2).
pub fn config_errors(path: &Path, errs: &[ConfigError]) -> Failure {
    Failure::config(anyhow::anyhow!(
        "{}: {} error(s):\n{}",
        path.display(),
        errs.len(),
        check::list(errs, "  ")
    ))
}
