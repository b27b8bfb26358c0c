//! Population studies (thesis Chapter 7) and the fit of the Dynamic Load Signature
//! (Chapter 8.4–8.5): Monte Carlo crossings of a fleet over a set of bridges, one row per
//! crossing, deterministic by index whatever the sharding or thread count, resumable; the
//! least-squares fit of `F_k = a·(v̈ − b)/fn^k` for k = 1, 2, 3 with 5-fold cross-validation
//! (Table 8.2), AIC (Eq. 8.3, Table 8.3) and 95 % confidence intervals of a and b ([`fit`]);
//! the Section 8.6.1 validation of the DLS method on bridges outside the stock
//! ([`validate`]); the Chapter 4 speed sweep on Vransko ([`speed_sweep`]); and the
//! accuracy matrix of the agent's per-vehicle DAF estimators ([`accuracy`], issue 14).

pub mod accuracy;
pub mod fit;
pub mod report;
pub mod speed_sweep;
pub mod validate;

use crate::check::{Checker, ConfigError};
use crate::vbi::beam::Beam;
use crate::vbi::fleet::FleetGenerator;
use crate::vbi::road::{RoadClass, RoadSpec};
use crate::vbi::scenario::{item_seed, run_crossing, run_crossing_on, CrossingSpec, APPROACH_M};
use crate::vbi::solver::{auto_dt_s, SolverOptions};
use crate::vbi::stock;
use crate::vbi::vehicle::VehicleClass;
use crate::vbi::VbiError;
use rand::SeedableRng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};

/// The 95th percentile of `v` (the smallest value with at least 95 % of `v` at or below it);
/// NaN when `v` is empty.
pub fn p95(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() as f64 * 0.95).ceil() as usize).clamp(1, v.len()) - 1]
}

/// Errors of a study.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// The study file is invalid.
    #[error("{file}: {why}")]
    Config { file: String, why: String },
    /// A results file is damaged.
    #[error("{file}: line {line}: {why}")]
    Corrupt {
        file: String,
        line: usize,
        why: String,
    },
    /// File system.
    #[error("{file}: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    /// A crossing failed.
    #[error("crossing {index}: {source}")]
    Solver {
        index: u64,
        #[source]
        source: VbiError,
    },
    /// The shard files do not cover the study.
    #[error("{0}")]
    Incomplete(String),
}

fn io(file: &Path) -> impl FnOnce(std::io::Error) -> StudyError + '_ {
    move |source| StudyError::Io {
        file: file.display().to_string(),
        source,
    }
}

/// A study description (TOML, `config/studies/*.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyConfig {
    /// Vehicle class of the fleet: `bd7`, `sa6` or `sa5`.
    pub class: VehicleClass,
    /// Crossings per bridge.
    pub crossings_per_bridge: u64,
    /// Stock spans to use, m (default: all 31 of Table 5.11).
    #[serde(default)]
    pub spans_m: Vec<f64>,
    /// ISO 8608 class of every (fresh) road, default A (exclusive with `[road]`).
    #[serde(default)]
    pub road_class: Option<RoadClass>,
    /// The road of every crossing instead of `road_class`: a scenario `[road]` table
    /// (docs/simulate.md), e.g. `kind = "iso8608"`, `class = "A"`, `gd_n0_m3 = 4e-6`,
    /// `convention = "thesis"`; a fresh profile per crossing.
    #[serde(default)]
    pub road: Option<RoadSpec>,
    /// Damping ratio of every bridge instead of the stock's 3 % (Section 7.4).
    #[serde(default)]
    pub damping_ratio: Option<f64>,
    /// Speeds normal with the Table 5.1 mean and this σ (truncated to its range), km/h,
    /// instead of the PERT fit to Table 5.1's min/mean/max (σ ≈ 19 km/h).
    #[serde(default)]
    pub speed_sd_kmh: Option<f64>,
    /// Base seed.
    #[serde(default)]
    pub seed: u64,
    /// Approach length, m.
    #[serde(default = "default_approach")]
    pub approach_m: f64,
    /// Draw suspension and tyre stiffnesses (Table 5.9).
    #[serde(default = "default_true")]
    pub vary_mechanics: bool,
}

fn default_approach() -> f64 {
    APPROACH_M
}
fn default_true() -> bool {
    true
}

impl StudyConfig {
    /// Read and check a study file.
    pub fn from_file(path: &Path) -> Result<StudyConfig, StudyError> {
        let text = std::fs::read_to_string(path).map_err(io(path))?;
        let cfg: StudyConfig = toml::from_str(&text).map_err(|e| StudyError::Config {
            file: path.display().to_string(),
            why: e.to_string(),
        })?;
        cfg.validate().map_err(|errs| StudyError::Config {
            file: path.display().to_string(),
            why: crate::check::join(&errs, "; "),
        })?;
        Ok(cfg)
    }

    /// Every invalid value, each with its key.
    pub fn validate(&self) -> Result<(), Vec<ConfigError>> {
        let mut c = Checker::new();
        if FleetGenerator::new(self.class).is_err() {
            c.invalid(
                "class",
                format!(
                    "no fleet statistics for {} (bd7, sa6, sa5)",
                    self.class.name()
                ),
            );
        }
        if self.crossings_per_bridge == 0 {
            c.fail("crossings_per_bridge", "> 0", 0);
        }
        for (i, s) in self.spans_m.iter().enumerate() {
            if stock::by_span(*s).is_none() {
                c.fail(&format!("spans_m[{i}]"), "a stock span (10–40 m)", s);
            }
        }
        c.non_negative("approach_m", self.approach_m);
        if let Some(r) = &self.road {
            if self.road_class.is_some() {
                c.invalid("road", "give road_class or [road], not both");
            }
            if let Err(e) = crate::vbi::road::RoadProfile::generate(r, -10.0, 10.0, 0) {
                c.invalid("road", e);
            }
        }
        if let Some(z) = self.damping_ratio {
            c.check(
                "damping_ratio",
                z,
                z.is_finite() && (0.0..0.5).contains(&z),
                "in [0, 0.5)",
            );
        }
        if let Some(sd) = self.speed_sd_kmh {
            c.check(
                "speed_sd_kmh",
                sd,
                sd.is_finite() && sd > 0.0 && sd <= 50.0,
                "in (0, 50] km/h",
            );
        }
        c.finish()
    }

    /// The bridges, in order.
    pub fn bridges(&self) -> Vec<stock::StockBridge> {
        if self.spans_m.is_empty() {
            stock::STOCK.to_vec()
        } else {
            self.spans_m
                .iter()
                .filter_map(|s| stock::by_span(*s).copied())
                .collect()
        }
    }

    /// The road of every crossing.
    pub fn road_spec(&self) -> RoadSpec {
        self.road
            .clone()
            .unwrap_or_else(|| RoadSpec::iso(self.road_class.unwrap_or(RoadClass::A)))
    }

    /// The beam of a stock bridge with this study's damping.
    pub fn beam_spec(&self, b: &stock::StockBridge) -> crate::vbi::beam::BeamSpec {
        let mut spec = b.beam_spec();
        if let Some(z) = self.damping_ratio {
            spec.damping_ratio = z;
        }
        spec
    }

    /// Total number of crossings.
    pub fn total(&self) -> u64 {
        self.crossings_per_bridge * self.bridges().len() as u64
    }
}

/// One crossing of the study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// Crossing index (0-based, fixes everything random about it).
    pub index: u64,
    /// Span, m.
    pub span_m: f64,
    /// FE first natural frequency, Hz.
    pub fn_hz: f64,
    /// Mass per metre of the bridge, kg/m (files without the column: the Table 5.11 stock
    /// bridge of the span).
    pub mass_per_m_kg: f64,
    /// Vehicle class.
    pub class: String,
    /// Gross vehicle mass, t.
    pub gvm_t: f64,
    /// Speed, km/h.
    pub speed_kmh: f64,
    /// Eq. 1.1.
    pub daf: f64,
    /// Maximum total midspan moment, N·m.
    pub total_moment_nm: f64,
    /// Static moment at that instant, N·m.
    pub static_moment_nm: f64,
    /// Total − static, N·m.
    pub dynamic_moment_nm: f64,
    /// Corresponding acceleration, m/s².
    pub accel_mps2: f64,
    /// Seed of this crossing.
    pub seed: u64,
}

/// CSV header of the rows.
pub const HEADER: &str = "index,span_m,fn_hz,mass_per_m_kg,class,gvm_t,speed_kmh,daf,total_moment_nm,static_moment_nm,dynamic_moment_nm,accel_mps2,seed";

/// CSV header of files written before the `mass_per_m_kg` column (read with the stock
/// mass of the span, [`stock::by_span`]).
pub const HEADER_WITHOUT_MASS: &str = "index,span_m,fn_hz,class,gvm_t,speed_kmh,daf,total_moment_nm,static_moment_nm,dynamic_moment_nm,accel_mps2,seed";

/// Which columns a results file has, from its header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Columns {
    /// [`HEADER`].
    Current,
    /// [`HEADER_WITHOUT_MASS`].
    WithoutMass,
}

impl Columns {
    fn of(header: &str) -> Option<Columns> {
        match header.trim_end() {
            HEADER => Some(Columns::Current),
            HEADER_WITHOUT_MASS => Some(Columns::WithoutMass),
            _ => None,
        }
    }
}

fn bad_header() -> String {
    format!("expected the header `{HEADER}` (or, without the mass column, `{HEADER_WITHOUT_MASS}`)")
}

impl Row {
    fn to_csv(&self) -> String {
        format!(
            "{},{:?},{:?},{:?},{},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{}",
            self.index,
            self.span_m,
            self.fn_hz,
            self.mass_per_m_kg,
            self.class,
            self.gvm_t,
            self.speed_kmh,
            self.daf,
            self.total_moment_nm,
            self.static_moment_nm,
            self.dynamic_moment_nm,
            self.accel_mps2,
            self.seed
        )
    }

    fn from_csv(line: &str, cols: Columns) -> Result<Row, String> {
        let mut c: Vec<&str> = line.split(',').collect();
        let want = match cols {
            Columns::Current => 13,
            Columns::WithoutMass => 12,
        };
        if c.len() != want {
            return Err(format!("expected {want} columns, got {}", c.len()));
        }
        let mass_col = if cols == Columns::Current {
            Some(c.remove(3))
        } else {
            None
        };
        let f = |i: usize| -> Result<f64, String> {
            c[i].parse::<f64>()
                .map_err(|_| format!("column {} `{}` is not a number", i + 1, c[i]))
        };
        let u = |i: usize| -> Result<u64, String> {
            c[i].parse::<u64>()
                .map_err(|_| format!("column {} `{}` is not an integer", i + 1, c[i]))
        };
        let span_m = f(1)?;
        let mass_per_m_kg = match mass_col {
            Some(m) => m
                .parse::<f64>()
                .map_err(|_| format!("column 4 (mass_per_m_kg) `{m}` is not a number"))?,
            None => {
                stock::by_span(span_m)
                    .ok_or_else(|| {
                        format!(
                            "span {span_m} m is not a Table 5.11 stock span (10–40 m), and the \
                         file has no mass_per_m_kg column to say the bridge's mass"
                        )
                    })?
                    .mass_per_m_kg
            }
        };
        Ok(Row {
            index: u(0)?,
            span_m,
            fn_hz: f(2)?,
            mass_per_m_kg,
            class: c[3].to_string(),
            gvm_t: f(4)?,
            speed_kmh: f(5)?,
            daf: f(6)?,
            total_moment_nm: f(7)?,
            static_moment_nm: f(8)?,
            dynamic_moment_nm: f(9)?,
            accel_mps2: f(10)?,
            seed: u(11)?,
        })
    }
}

/// The fleet generator of a study (built once: its PERT tables cost more than a crossing's
/// draw).
pub fn fleet(cfg: &StudyConfig) -> Result<FleetGenerator, StudyError> {
    let mut fleet = FleetGenerator::new(cfg.class).map_err(|why| StudyError::Config {
        file: "study".into(),
        why: why.to_string(),
    })?;
    fleet.vary_mechanics = cfg.vary_mechanics;
    fleet.speed_sd_kmh = cfg.speed_sd_kmh;
    Ok(fleet)
}

/// A bridge of a study with its FE model, assembled once (its eigenvalues cost as much
/// as a tenth of a crossing).
pub struct StudyBridge {
    /// The Table 5.11 bridge.
    pub stock: stock::StockBridge,
    /// FE first natural frequency, Hz (the table's when the model fails).
    pub fn_hz: f64,
    /// The FE model; `None` when it fails (each crossing then reports why).
    pub beam: Option<Beam>,
}

impl StudyBridge {
    /// Assemble bridge `b` as the study describes it.
    pub fn new(cfg: &StudyConfig, b: stock::StockBridge) -> StudyBridge {
        let beam = Beam::new(&cfg.beam_spec(&b)).ok();
        StudyBridge {
            fn_hz: beam.as_ref().map_or(b.fn_hz, |m| m.frequencies_hz()[0]),
            stock: b,
            beam,
        }
    }
}

/// Run crossing `index` of the study with its [`fleet`], the tail ended by the energy bound
/// ([`SolverOptions::stop_when_peak_settled`]; the row is the same to the bit).
pub fn crossing(
    cfg: &StudyConfig,
    bridges: &[StudyBridge],
    fleet: &FleetGenerator,
    index: u64,
) -> Result<Row, StudyError> {
    crossing_with(cfg, bridges, fleet, index, true)
}

fn crossing_with(
    cfg: &StudyConfig,
    bridges: &[StudyBridge],
    fleet: &FleetGenerator,
    index: u64,
    cut_tail: bool,
) -> Result<Row, StudyError> {
    let StudyBridge {
        stock: b,
        fn_hz,
        beam,
    } = &bridges[(index % bridges.len() as u64) as usize];
    let seed = item_seed(cfg.seed, index);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    // Redraw the rare vehicle the body derivation refuses (deterministically).
    let mut v = fleet.draw(&mut rng);
    for _ in 0..100 {
        if crate::vbi::vehicle::Vehicle::new(&v.spec).is_ok() {
            break;
        }
        v = fleet.draw(&mut rng);
    }
    let speed = v.speed_kmh / 3.6;
    let spec = CrossingSpec {
        beam: cfg.beam_spec(b),
        vehicle: v.spec.clone(),
        speed_mps: speed,
        road: cfg.road_spec(),
        seed,
        approach_m: cfg.approach_m,
        solver: SolverOptions {
            dt_s: auto_dt_s(b.span_m, speed),
            stop_when_peak_settled: cut_tail,
            ..SolverOptions::default()
        },
    };
    let out = match beam {
        Some(beam) => run_crossing_on(beam, &spec),
        None => run_crossing(&spec),
    }
    .map_err(|source| StudyError::Solver { index, source })?;
    let p = out.peak;
    Ok(Row {
        index,
        span_m: b.span_m,
        fn_hz: *fn_hz,
        mass_per_m_kg: b.mass_per_m_kg,
        class: cfg.class.name().to_string(),
        gvm_t: v.spec.gvw_kg() / 1000.0,
        speed_kmh: v.speed_kmh,
        daf: p.daf,
        total_moment_nm: p.total_moment_nm,
        static_moment_nm: p.static_moment_nm,
        dynamic_moment_nm: p.total_moment_nm - p.static_moment_nm,
        accel_mps2: p.accel_mps2,
        seed,
    })
}

/// Which part of the study a worker runs: indices `i` with `i % count == index`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This shard (0-based).
    pub index: u64,
    /// Number of shards.
    pub count: u64,
}

impl Shard {
    /// The whole study.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parse `I/N`.
    pub fn parse(s: &str) -> Option<Shard> {
        let (a, b) = s.split_once('/')?;
        let (index, count) = (a.trim().parse().ok()?, b.trim().parse().ok()?);
        (count > 0 && index < count).then_some(Shard { index, count })
    }

    /// File of this shard's rows in `dir`.
    pub fn file(&self, dir: &Path) -> PathBuf {
        dir.join(format!("rows-{}-of-{}.csv", self.index, self.count))
    }
}

/// Rows already in a shard file. A last line cut by a crash (no newline) is dropped and
/// will be recomputed; any other bad line is an error naming it.
pub fn read_rows(path: &Path) -> Result<Vec<Row>, StudyError> {
    if !path.exists() {
        return Ok(vec![]);
    }
    let text = std::fs::read_to_string(path).map_err(io(path))?;
    let complete = match text.rfind('\n') {
        Some(i) => &text[..=i],
        None => "",
    };
    let mut rows = Vec::new();
    let mut cols = Columns::Current;
    for (i, line) in complete.lines().enumerate() {
        if i == 0 {
            cols = Columns::of(line).ok_or_else(|| StudyError::Corrupt {
                file: path.display().to_string(),
                line: 1,
                why: bad_header(),
            })?;
            continue;
        }
        rows.push(
            Row::from_csv(line, cols).map_err(|why| StudyError::Corrupt {
                file: path.display().to_string(),
                line: i + 1,
                why,
            })?,
        );
    }
    Ok(rows)
}

/// What a run did.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// Crossings of this shard.
    pub planned: u64,
    /// Found already done.
    pub resumed: u64,
    /// Computed now.
    pub computed: u64,
    /// Wall time of the computation, s.
    pub wall_s: f64,
}

/// Run (or resume) a shard of a study into `dir`, calling `progress(done, planned)` after
/// each batch. Rows are appended in index order batch by batch and flushed, so an
/// interruption loses at most the batch in flight.
pub fn run(
    cfg: &StudyConfig,
    dir: &Path,
    shard: Shard,
    mut progress: impl FnMut(u64, u64),
) -> Result<RunSummary, StudyError> {
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let file = shard.file(dir);
    let done = read_rows(&file)?;
    let done_set: std::collections::HashSet<u64> = done.iter().map(|r| r.index).collect();
    // Rewrite the file with its complete rows (drops a cut last line).
    {
        let mut w = std::io::BufWriter::new(std::fs::File::create(&file).map_err(io(&file))?);
        writeln!(w, "{HEADER}").map_err(io(&file))?;
        for r in &done {
            writeln!(w, "{}", r.to_csv()).map_err(io(&file))?;
        }
        w.flush().map_err(io(&file))?;
    }
    let bridges: Vec<StudyBridge> = cfg
        .bridges()
        .into_iter()
        .map(|b| StudyBridge::new(cfg, b))
        .collect();
    let todo: Vec<u64> = (0..cfg.total())
        .filter(|i| i % shard.count == shard.index && !done_set.contains(i))
        .collect();
    let planned = (0..cfg.total())
        .filter(|i| i % shard.count == shard.index)
        .count() as u64;
    let mut f = std::fs::OpenOptions::new()
        .append(true)
        .open(&file)
        .map_err(io(&file))?;
    let fleet = fleet(cfg)?;
    let t0 = std::time::Instant::now();
    let batch = 4 * rayon::current_num_threads().max(1) * 8;
    let mut computed = 0u64;
    progress(done.len() as u64, planned);
    for chunk in todo.chunks(batch) {
        let rows: Vec<Result<Row, StudyError>> = chunk
            .par_iter()
            .map(|&i| crossing(cfg, &bridges, &fleet, i))
            .collect();
        let mut text = String::new();
        for r in rows {
            text.push_str(&r?.to_csv());
            text.push('\n');
        }
        f.write_all(text.as_bytes()).map_err(io(&file))?;
        f.flush().map_err(io(&file))?;
        computed += chunk.len() as u64;
        progress(done.len() as u64 + computed, planned);
    }
    Ok(RunSummary {
        planned,
        resumed: done.len() as u64,
        computed,
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

/// Merge every shard file of `dir` into `dir/study.csv`, sorted by index; the study must be
/// complete (every index exactly once).
pub fn merge(cfg: &StudyConfig, dir: &Path) -> Result<PathBuf, StudyError> {
    let mut rows = Vec::new();
    for e in std::fs::read_dir(dir).map_err(io(dir))? {
        let p = e.map_err(io(dir))?.path();
        let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if name.starts_with("rows-") && name.ends_with(".csv") {
            rows.extend(read_rows(&p)?);
        }
    }
    rows.sort_by_key(|r| r.index);
    let total = cfg.total();
    let mut missing = Vec::new();
    let mut expect = 0u64;
    for r in &rows {
        if r.index < expect {
            return Err(StudyError::Incomplete(format!(
                "crossing {} appears twice",
                r.index
            )));
        }
        missing.extend(expect..r.index.min(total));
        expect = r.index + 1;
    }
    missing.extend(expect..total);
    if !missing.is_empty() {
        return Err(StudyError::Incomplete(format!(
            "{} of {total} crossings missing (first: {:?}); run the missing shards",
            missing.len(),
            &missing[..missing.len().min(5)]
        )));
    }
    let out = dir.join("study.csv");
    let mut w = std::io::BufWriter::new(std::fs::File::create(&out).map_err(io(&out))?);
    writeln!(w, "{HEADER}").map_err(io(&out))?;
    for r in &rows {
        writeln!(w, "{}", r.to_csv()).map_err(io(&out))?;
    }
    w.flush().map_err(io(&out))?;
    Ok(out)
}

/// Read a merged study table (with or without the `mass_per_m_kg` column).
pub fn read_study(path: &Path) -> Result<Vec<Row>, StudyError> {
    let f = std::fs::File::open(path).map_err(io(path))?;
    let mut rows = Vec::new();
    let mut cols = Columns::Current;
    for (i, line) in std::io::BufReader::new(f).lines().enumerate() {
        let line = line.map_err(io(path))?;
        if i == 0 {
            cols = Columns::of(&line).ok_or_else(|| StudyError::Corrupt {
                file: path.display().to_string(),
                line: 1,
                why: bad_header(),
            })?;
            continue;
        }
        rows.push(
            Row::from_csv(&line, cols).map_err(|why| StudyError::Corrupt {
                file: path.display().to_string(),
                line: i + 1,
                why,
            })?,
        );
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 18's shortcuts of the study path (the fleet's tables and each bridge's model
    /// built once, the tail ended by the energy bound, the resting bridge not stepped during
    /// the approach) against the full path (everything built afresh for the crossing, the
    /// whole tail integrated): 500 crossings over the 31 bridges, every row equal to the bit.
    #[test]
    fn five_hundred_study_crossings_equal_the_full_path_to_the_bit() {
        let mut cfg: StudyConfig =
            toml::from_str(&std::fs::read_to_string("config/studies/bd7-stock.toml").unwrap())
                .unwrap();
        cfg.seed = 18;
        let quick: Vec<StudyBridge> = cfg
            .bridges()
            .into_iter()
            .map(|b| StudyBridge::new(&cfg, b))
            .collect();
        let fresh: Vec<StudyBridge> = quick
            .iter()
            .map(|b| StudyBridge {
                stock: b.stock,
                fn_hz: b.fn_hz,
                beam: None,
            })
            .collect();
        let shared = fleet(&cfg).unwrap();
        let pairs: Vec<(Row, Row)> = (0..500u64)
            .into_par_iter()
            .map(|i| {
                let fast = crossing(&cfg, &quick, &shared, i).unwrap();
                let full = crossing_with(&cfg, &fresh, &fleet(&cfg).unwrap(), i, false).unwrap();
                (fast, full)
            })
            .collect();
        for (fast, full) in &pairs {
            assert_eq!(fast, full, "crossing {}", full.index);
        }
        // The rows are real crossings, not a degenerate case.
        let mean = pairs.iter().map(|p| p.0.daf).sum::<f64>() / 500.0;
        assert!(mean > 1.0 && mean < 1.2, "mean DAF {mean}");
    }

    #[test]
    fn files_without_the_mass_column_use_the_stock_mass_or_say_why_not() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("study.csv");
        let old = "0,30.0,3.39,bd7,50.0,80.0,1.1,2e6,1.8e6,2e5,0.1,7";
        std::fs::write(&p, format!("{HEADER_WITHOUT_MASS}\n{old}\n")).unwrap();
        let rows = read_study(&p).unwrap();
        assert_eq!(rows[0].mass_per_m_kg, 21068.0);
        assert_eq!((rows[0].class.as_str(), rows[0].seed), ("bd7", 7));
        // Round trip through the current format keeps every field.
        std::fs::write(&p, format!("{HEADER}\n{}\n", rows[0].to_csv())).unwrap();
        assert_eq!(read_study(&p).unwrap(), rows);
        // A span outside the stock cannot be given a mass.
        std::fs::write(
            &p,
            format!("{HEADER_WITHOUT_MASS}\n{}\n", old.replace("30.0", "24.8")),
        )
        .unwrap();
        let e = read_study(&p).unwrap_err().to_string();
        assert!(
            e.contains("line 2") && e.contains("24.8 m is not a Table 5.11 stock span"),
            "{e}"
        );
        std::fs::write(&p, "index,span\n").unwrap();
        assert!(read_study(&p).unwrap_err().to_string().contains("line 1"));
    }
}
