//! Past events read back from disk, so a consumer that was away (its process restarted, its
//! link down) closes its gap by `event_id` (issue 15): the answer of the Zenoh queryable
//! `bridge/{id}/daf/events/history` and the fallback of `/api/events?since_id=N` when the
//! HTTP view's memory does not reach back far enough (docs/interfaces.md §2).
//!
//! Two sources, merged and de-duplicated by `event_id` (the same id is the same event, from
//! whichever source):
//!
//! - the **journal** (`[journal].dir`, [`super::journal::read_events`]): every event until it
//!   is delivered and the journal compacted — recent events, also ones the results directory
//!   has not taken yet;
//! - the **results directory** (`[results].dir`, [`super::results::read_records`]): every
//!   closed `*.mcap` and the open `*.mcap.part` of the bridge, for as long as the files are
//!   kept.
//!
//! Without a results directory, what the journal compacted away is gone: the history reaches
//! back to the oldest undelivered event only.
//!
//! A damaged source costs only itself: a damaged journal line or a results file damaged
//! part-way is named (`file: reason`) in [`HistoryPage::damaged`] and everything else is
//! returned (the open `.part` ends mid-record while it is written: that is not damage).
//!
//! Plain synchronous file I/O; the async edges call it through `spawn_blocking`.

use super::journal::{self, JournalError};
use super::results::{self, Record, ResultsError};
use crate::signal::{BridgeInfo, Event};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Events per answer when `limit` is not given.
pub const DEFAULT_LIMIT: usize = 1000;
/// Largest `limit` accepted.
pub const MAX_LIMIT: usize = 10_000;

/// A history that cannot be read, or a query that cannot be answered.
#[derive(Debug, thiserror::Error)]
pub enum HistoryError {
    /// The journal cannot be read.
    #[error(transparent)]
    Journal(#[from] JournalError),
    /// The results directory cannot be listed.
    #[error(transparent)]
    Results(#[from] ResultsError),
    /// A selector parameter is not understood.
    #[error("history query: parameter {name}: {reason} (got {value:?})")]
    BadParameter {
        /// The parameter.
        name: String,
        /// Its value as given.
        value: String,
        /// What is expected.
        reason: String,
    },
}

/// What is asked: events with `event_id > since_id`, oldest first, at most `limit`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HistoryQuery {
    /// Only events after this id (`None`: from the first).
    pub since_id: Option<u64>,
    /// At most this many events (1 to [`MAX_LIMIT`]).
    pub limit: usize,
}

impl Default for HistoryQuery {
    fn default() -> Self {
        HistoryQuery {
            since_id: None,
            limit: DEFAULT_LIMIT,
        }
    }
}

impl HistoryQuery {
    /// The parameters of a selector (`since_id=N;limit=M`; `&` separates too). Zenoh's own
    /// parameters (starting with `_`) are ignored; any other unknown parameter, a number
    /// that does not parse or a `limit` out of range is an error naming it.
    pub fn parse(params: &str) -> Result<HistoryQuery, HistoryError> {
        let mut q = HistoryQuery::default();
        for part in params.split([';', '&']).filter(|p| !p.is_empty()) {
            let (name, value) = part.split_once('=').unwrap_or((part, ""));
            let bad = |reason: &str| HistoryError::BadParameter {
                name: name.to_string(),
                value: value.to_string(),
                reason: reason.to_string(),
            };
            match name {
                "since_id" => {
                    q.since_id = Some(
                        value
                            .parse()
                            .map_err(|_| bad("an event id (integer >= 0)"))?,
                    )
                }
                "limit" => {
                    let reason = format!("an integer from 1 to {MAX_LIMIT}");
                    q.limit = value
                        .parse()
                        .ok()
                        .filter(|n| (1..=MAX_LIMIT).contains(n))
                        .ok_or_else(|| bad(&reason))?;
                }
                n if n.starts_with('_') => {}
                _ => return Err(bad("unknown; the parameters are since_id and limit")),
            }
        }
        Ok(q)
    }

    fn wants(&self, id: u64) -> bool {
        self.since_id.map_or(true, |s| id > s)
    }
}

/// One answer (the payload of a history reply, docs/interfaces.md §2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HistoryPage {
    /// Bridge identifier.
    pub bridge: String,
    /// Events with `event_id > since_id`, oldest first, each once, at most `limit`.
    pub events: Vec<Event>,
    /// More events follow the last one: ask again with its id as `since_id`.
    pub more: bool,
    /// Damaged sources, with their place (`file: reason`); the rest was read.
    pub damaged: Vec<String>,
}

/// Where a bridge's history is kept (what `[journal]` and `[results]` configure).
#[derive(Debug, Clone, PartialEq)]
pub struct HistorySource {
    /// The bridge (its id names the results files; its description is the fallback of a
    /// results file without one).
    pub bridge: BridgeInfo,
    /// `[journal].dir`.
    pub journal_dir: Option<PathBuf>,
    /// `[results].dir`.
    pub results_dir: Option<PathBuf>,
}

impl HistorySource {
    /// Whether there is anything to read.
    pub fn is_configured(&self) -> bool {
        self.journal_dir.is_some() || self.results_dir.is_some()
    }

    /// The answer to `q` (module doc). Errors only when the journal cannot be opened or the
    /// results directory listed; damage inside a source is in [`HistoryPage::damaged`].
    pub fn read(&self, q: &HistoryQuery) -> Result<HistoryPage, HistoryError> {
        let mut found: BTreeMap<u64, Event> = BTreeMap::new();
        let mut damaged = Vec::new();
        if let Some(dir) = &self.results_dir {
            for f in results::files_of(dir, &self.bridge.id)? {
                let (records, damage, _) = results::read_records(&f, &self.bridge);
                for r in records {
                    if let Record::Event(e) = r {
                        if q.wants(e.event_id) {
                            found.entry(e.event_id).or_insert(*e);
                        }
                    }
                }
                let open = f.extension().is_some_and(|x| x == "part");
                if let Some(d) = damage.filter(|_| !open) {
                    let d = if d.contains(&*f.to_string_lossy()) {
                        d
                    } else {
                        format!("{}: {d}", f.display())
                    };
                    tracing::warn!(place = %d, "history: damaged results file; the rest was read");
                    damaged.push(d);
                }
            }
        }
        if let Some(dir) = &self.journal_dir {
            let (events, bad) = journal::read_events(&dir.join(journal::FILE_NAME))?;
            for e in events {
                if q.wants(e.event_id) {
                    found.entry(e.event_id).or_insert(e);
                }
            }
            for d in &bad {
                tracing::warn!(place = %d, "history: damaged journal line skipped");
            }
            damaged.extend(bad);
        }
        let more = found.len() > q.limit;
        Ok(HistoryPage {
            bridge: self.bridge.id.clone(),
            events: found.into_values().take(q.limit).collect(),
            more,
            damaged,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::sink::journal::{Journal, JournalConfig};
    use crate::agent::sink::results::{ResultsConfig, ResultsDir};
    use std::io::Write;

    const T0: u64 = 1_767_225_600_000_000_000;

    fn ev(id: u64) -> Event {
        crate::signal::test_event(id, T0 + id * 1_000_000_000)
    }

    fn ids(p: &HistoryPage) -> Vec<u64> {
        p.events.iter().map(|e| e.event_id).collect()
    }

    /// A journal holding 0..10 with 0..7 delivered and compacted away, and a results
    /// directory holding 0..8 in two closed files and the open `.part`.
    fn sources(dir: &std::path::Path) -> (HistorySource, Journal, ResultsDir) {
        let bridge = crate::signal::test_bridge(None);
        let (jd, rd) = (dir.join("journal"), dir.join("results"));
        let (mut j, _) = Journal::open(&jd, &JournalConfig::default()).unwrap();
        let cfg = ResultsConfig {
            max_age_s: Some(3.0),
            ..ResultsConfig::default()
        };
        let (mut r, _) = ResultsDir::open(&rd, &cfg, &bridge).unwrap();
        for id in 0..10 {
            j.append(&ev(id)).unwrap();
            if id < 7 {
                j.delivered(id).unwrap();
            }
            if id < 8 {
                r.event(&ev(id)).unwrap();
            }
        }
        j.compact().unwrap();
        let src = HistorySource {
            bridge,
            journal_dir: Some(jd),
            results_dir: Some(rd),
        };
        (src, j, r)
    }

    #[test]
    fn journal_and_results_are_merged_each_event_once_oldest_first() {
        let tmp = tempfile::tempdir().unwrap();
        let (src, _j, r) = sources(tmp.path());
        let all = |since| HistoryQuery {
            since_id: since,
            limit: 100,
        };
        let p = src.read(&all(None)).unwrap();
        assert_eq!(ids(&p), (0..10).collect::<Vec<_>>());
        assert!(!p.more && p.damaged.is_empty(), "{p:?}");
        assert_eq!(p.events[3], ev(3), "events come back bit for bit");
        // From the open .part (7), the closed files (< 6) and the journal alone (8, 9).
        assert_eq!(ids(&src.read(&all(Some(4))).unwrap()), vec![5, 6, 7, 8, 9]);
        assert!(src.read(&all(Some(9))).unwrap().events.is_empty());
        // Pages of 3: ask again from the last id until `more` is false.
        let (mut since, mut got) = (None, Vec::new());
        loop {
            let p = src
                .read(&HistoryQuery {
                    since_id: since,
                    limit: 3,
                })
                .unwrap();
            got.extend(ids(&p));
            since = p.events.last().map(|e| e.event_id);
            if !p.more {
                break;
            }
        }
        assert_eq!(got, (0..10).collect::<Vec<_>>());
        // The same after the results directory closed its last file.
        r.finish().unwrap();
        assert_eq!(ids(&src.read(&all(Some(6))).unwrap()), vec![7, 8, 9]);
    }

    #[test]
    fn a_damaged_results_file_and_journal_line_are_named_and_the_rest_is_read() {
        let tmp = tempfile::tempdir().unwrap();
        let (src, j, r) = sources(tmp.path());
        r.finish().unwrap();
        let files = results::files_of(src.results_dir.as_ref().unwrap(), &src.bridge.id).unwrap();
        assert!(files.len() >= 2, "{files:?}");
        // Cut the first closed file in half.
        let bytes = std::fs::read(&files[0]).unwrap();
        std::fs::write(&files[0], &bytes[..bytes.len() / 2]).unwrap();
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(j.path())
            .unwrap();
        f.write_all(b"{\"event\": 12}\n").unwrap();
        let p = src.read(&HistoryQuery::default()).unwrap();
        assert_eq!(p.damaged.len(), 2, "{:?}", p.damaged);
        let name = files[0].file_name().unwrap().to_string_lossy().into_owned();
        assert!(
            p.damaged.iter().any(|d| d.contains(&name)),
            "{:?}",
            p.damaged
        );
        assert!(
            p.damaged.iter().any(|d| d.contains("events.journal:")),
            "{:?}",
            p.damaged
        );
        // The events of the other file and the journal are all there.
        let got = ids(&p);
        for id in 3..10 {
            assert!(got.contains(&id), "{id} missing from {got:?}");
        }
    }

    #[test]
    fn nothing_configured_or_nothing_written_is_an_empty_history() {
        let tmp = tempfile::tempdir().unwrap();
        let src = HistorySource {
            bridge: crate::signal::test_bridge(None),
            journal_dir: Some(tmp.path().join("none")),
            results_dir: Some(tmp.path().join("none")),
        };
        let p = src.read(&HistoryQuery::default()).unwrap();
        assert!(p.events.is_empty() && !p.more && p.damaged.is_empty());
    }

    #[test]
    fn selector_parameters_are_checked_by_name() {
        assert_eq!(HistoryQuery::parse("").unwrap(), HistoryQuery::default());
        let q = HistoryQuery::parse("since_id=17;limit=5").unwrap();
        assert_eq!((q.since_id, q.limit), (Some(17), 5));
        let q = HistoryQuery::parse("since_id=3&_time=[..]").unwrap();
        assert_eq!((q.since_id, q.limit), (Some(3), DEFAULT_LIMIT));
        for (params, name) in [
            ("since_id=abc", "since_id"),
            ("since_id=-1", "since_id"),
            ("limit=0", "limit"),
            ("limit=10001", "limit"),
            ("sinceid=4", "sinceid"),
        ] {
            let e = HistoryQuery::parse(params).unwrap_err().to_string();
            assert!(e.contains(&format!("parameter {name}:")), "{params}: {e}");
        }
    }
}
