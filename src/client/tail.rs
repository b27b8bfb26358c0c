//! `daf tail`: a bridge's events and alerts as they are published (`bridge/{id}/daf/events`,
//! `.../alerts`, `docs/interfaces.md` §4), written to the agent's own sinks — the same table
//! or JSON lines `daf run` prints — and the agent's liveliness token watched, so the operator
//! sees an agent appear and vanish.
//!
//! The subscriber callbacks run on Zenoh's receive threads and never block them: they only
//! decode the JSON and `try_send` it into a bounded queue ([`QUEUE`]); what a full queue
//! (a terminal slower than the agent) or an undecodable payload costs is counted and reported.
//! With `bridge = "*"` every bridge's records arrive (the table has no bridge column: use
//! JSON lines).
//!
//! **Catch-up.** With `since_id`, the tail first asks the agent's history queryable
//! (`bridge/{id}/daf/events/history`, docs/interfaces.md §2) for every event after it, page by
//! page, then goes on live; and whenever an agent's liveliness token comes back (the agent
//! restarted, or the link to it was down) it asks again from the last id it wrote for that
//! bridge, so nothing published in its absence is missed. Events are de-duplicated by
//! (bridge, `event_id`): the history, the live stream and the agent's republications
//! overlap, each event is written once.

use super::{zerr, ClientError};
use crate::agent::sink::history::HistoryPage;
use crate::agent::sink::Sink;
use crate::signal::{keys, Alert, Event};
use std::collections::{BTreeMap, BTreeSet};
use std::future::Future;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use tokio::sync::mpsc;
use zenoh::sample::SampleKind;

/// Records queued between the Zenoh receive threads and the output.
pub const QUEUE: usize = 4096;
/// Events asked for per history query.
pub const HISTORY_PAGE: usize = 1000;
/// How long a history query may take.
pub const HISTORY_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(10);
/// Event ids remembered per bridge for de-duplication (the newest; an older id counts as
/// seen).
pub const DEDUP_IDS: usize = 100_000;

/// What to follow.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TailOptions {
    /// Bridge id (`*` for every bridge).
    pub bridge: String,
    /// Stop after this many events.
    pub count: Option<u64>,
    /// Events only, no alerts.
    pub no_alerts: bool,
    /// Catch up first: every event after this id, from the agent's history.
    pub since_id: Option<u64>,
}

/// What a tail received.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TailOutcome {
    /// Events written.
    pub events: u64,
    /// Alerts written.
    pub alerts: u64,
    /// Payloads that were not an event or an alert (key and reason of the latest).
    pub undecodable: u64,
    /// The latest undecodable payload's key and reason.
    pub last_error: Option<String>,
    /// Records dropped because the output could not keep up.
    pub dropped: u64,
    /// Of the events written, those that came from a history query.
    pub from_history: u64,
    /// Events not written again: already written (history, live and republication overlap).
    pub duplicates: u64,
    /// History queries that failed or were refused (the latest reason in `last_error`).
    pub history_errors: u64,
}

/// A change of the agent's liveliness token.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Liveliness {
    /// The token (key) appeared: the agent runs.
    Up(String),
    /// The token went away: the agent stopped or its session was lost.
    Down(String),
}

enum Record {
    Event(Box<Event>),
    Alert(Box<Alert>),
}

#[derive(Debug, Default)]
struct Counts {
    undecodable: AtomicU64,
    dropped: AtomicU64,
    last_error: std::sync::Mutex<Option<String>>,
}

fn offer(
    tx: &mpsc::Sender<Record>,
    counts: &Counts,
    sample: &zenoh::sample::Sample,
    decode: fn(&[u8]) -> Result<Record, serde_json::Error>,
) {
    match decode(&sample.payload().to_bytes()) {
        Ok(r) => {
            if tx.try_send(r).is_err() {
                counts.dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
        Err(e) => {
            counts.undecodable.fetch_add(1, Ordering::Relaxed);
            if let Ok(mut g) = counts.last_error.lock() {
                *g = Some(format!("{}: {e}", sample.key_expr()));
            }
        }
    }
}

fn decode_event(b: &[u8]) -> Result<Record, serde_json::Error> {
    serde_json::from_slice(b).map(|e| Record::Event(Box::new(e)))
}

fn decode_alert(b: &[u8]) -> Result<Record, serde_json::Error> {
    serde_json::from_slice(b).map(|a| Record::Alert(Box::new(a)))
}

async fn subscribe(
    session: &zenoh::Session,
    key: String,
    tx: &mpsc::Sender<Record>,
    counts: &Arc<Counts>,
    decode: fn(&[u8]) -> Result<Record, serde_json::Error>,
) -> Result<zenoh::pubsub::Subscriber<()>, ClientError> {
    let (tx, counts) = (tx.clone(), counts.clone());
    session
        .declare_subscriber(key.as_str())
        .callback(move |s| offer(&tx, &counts, &s, decode))
        .await
        .map_err(zerr(format!("subscribe to {key}")))
}

/// The (bridge, event id) pairs written, the newest [`DEDUP_IDS`] per bridge.
#[derive(Debug, Default)]
struct Seen(BTreeMap<String, BTreeSet<u64>>);

impl Seen {
    /// Whether `e` is new (and remember it).
    fn first(&mut self, e: &Event) -> bool {
        let ids = self.0.entry(e.bridge.clone()).or_default();
        if ids.len() >= DEDUP_IDS && ids.first().is_some_and(|&f| e.event_id < f) {
            return false;
        }
        let new = ids.insert(e.event_id);
        while ids.len() > DEDUP_IDS {
            ids.pop_first();
        }
        new
    }

    /// The largest id written for `bridge`.
    fn last(&self, bridge: &str) -> Option<u64> {
        self.0.get(bridge).and_then(|ids| ids.last().copied())
    }
}

/// Writes `r` to every sink and counts it.
fn write(
    r: &Record,
    sinks: &mut [Box<dyn Sink>],
    out: &mut TailOutcome,
) -> Result<(), ClientError> {
    let mut sink_error = None;
    for s in sinks.iter_mut() {
        let res = match r {
            Record::Event(e) => s.event(e),
            Record::Alert(a) => s.alert(a),
        };
        if let Err(e) = res {
            sink_error.get_or_insert(e);
        }
    }
    if let Some(e) = sink_error {
        return Err(ClientError::Sink(e));
    }
    match r {
        Record::Event(_) => out.events += 1,
        Record::Alert(_) => out.alerts += 1,
    }
    Ok(())
}

/// Writes the events of a history answer that were not written yet, oldest first, up to
/// `opts.count`.
fn write_history(
    events: Vec<Event>,
    sinks: &mut [Box<dyn Sink>],
    seen: &mut Seen,
    out: &mut TailOutcome,
    opts: &TailOptions,
) -> Result<(), ClientError> {
    for e in events {
        if opts.count.is_some_and(|n| out.events >= n) {
            break;
        }
        if !seen.first(&e) {
            out.duplicates += 1;
            continue;
        }
        write(&Record::Event(Box::new(e)), sinks, out)?;
        out.from_history += 1;
    }
    Ok(())
}

/// Every event after `since_id` of `bridge` (`*`: of every bridge that answers) from the
/// history queryable, page by page, ordered by (bridge, id). A failed or refused query is
/// counted (and logged) and ends that bridge's catch-up; what came before is kept.
async fn history(
    session: &zenoh::Session,
    bridge: &str,
    since_id: Option<u64>,
    out: &mut TailOutcome,
) -> Vec<Event> {
    let mut events = Vec::new();
    // (bridge pattern, since) still to ask.
    let mut ask = vec![(bridge.to_string(), since_id)];
    while let Some((b, since)) = ask.pop() {
        let key = keys::events_history(&b);
        let mut params = format!("limit={HISTORY_PAGE}");
        if let Some(s) = since {
            params = format!("since_id={s};{params}");
        }
        let replies = match session
            .get(format!("{key}?{params}"))
            .timeout(HISTORY_TIMEOUT)
            .await
        {
            Ok(r) => r,
            Err(e) => {
                history_failed(out, format!("{key}: {e}"));
                continue;
            }
        };
        while let Ok(reply) = replies.recv_async().await {
            let page = match reply.result() {
                Ok(sample) => serde_json::from_slice::<HistoryPage>(&sample.payload().to_bytes())
                    .map_err(|e| format!("{}: not a history page: {e}", sample.key_expr())),
                Err(e) => Err(format!(
                    "{key}: {}",
                    e.payload().try_to_string().unwrap_or_default()
                )),
            };
            match page {
                Ok(p) => {
                    for d in &p.damaged {
                        tracing::warn!(place = %d, "agent history: damaged source");
                    }
                    if p.more {
                        if let Some(last) = p.events.last() {
                            ask.push((p.bridge.clone(), Some(last.event_id)));
                        }
                    }
                    events.extend(p.events);
                }
                Err(m) => history_failed(out, m),
            }
        }
    }
    events.sort_by(|a, b| (&a.bridge, a.event_id).cmp(&(&b.bridge, b.event_id)));
    events
}

fn history_failed(out: &mut TailOutcome, m: String) {
    tracing::warn!(error = %m, "history query failed");
    out.history_errors += 1;
    out.last_error = Some(m);
}

/// Follows the events (and alerts) of `opts.bridge` on `session` into `sinks` until
/// `opts.count` events have arrived or `shutdown` resolves; `liveliness` is told each change
/// of the agent's token.
pub async fn tail(
    session: &zenoh::Session,
    opts: &TailOptions,
    sinks: &mut [Box<dyn Sink>],
    mut liveliness: impl FnMut(Liveliness),
    shutdown: impl Future<Output = ()>,
) -> Result<TailOutcome, ClientError> {
    let (tx, mut rx) = mpsc::channel::<Record>(QUEUE);
    let counts = Arc::new(Counts::default());
    let events_key = keys::events(&opts.bridge);
    let mut subscribers = vec![subscribe(session, events_key, &tx, &counts, decode_event).await?];
    if !opts.no_alerts {
        let key = keys::alerts(&opts.bridge);
        subscribers.push(subscribe(session, key, &tx, &counts, decode_alert).await?);
    }
    drop(tx);
    let alive_key = keys::alive(&opts.bridge);
    let alive = session
        .liveliness()
        .declare_subscriber(alive_key.as_str())
        .history(true)
        .await
        .map_err(zerr(format!("watch the liveliness of {alive_key}")))?;

    let mut out = TailOutcome::default();
    let mut seen = Seen::default();
    let mut down: BTreeSet<String> = BTreeSet::new();
    let mut caught_up: BTreeSet<String> = BTreeSet::new();
    if let Some(since) = opts.since_id {
        // Subscribed first: what is published while the history is read arrives live too.
        let events = history(session, &opts.bridge, Some(since), &mut out).await;
        caught_up.extend(events.iter().map(|e| e.bridge.clone()));
        if opts.bridge != "*" {
            caught_up.insert(opts.bridge.clone());
        }
        write_history(events, sinks, &mut seen, &mut out, opts)?;
    }
    tokio::pin!(shutdown);
    let done = |o: &TailOutcome| opts.count.is_some_and(|n| o.events >= n);
    while !done(&out) {
        tokio::select! {
            () = &mut shutdown => break,
            r = rx.recv() => {
                let Some(r) = r else { break };
                if let Record::Event(e) = &r {
                    if !seen.first(e) {
                        out.duplicates += 1;
                        continue;
                    }
                }
                write(&r, sinks, &mut out)?;
            }
            s = alive.recv_async() => match s {
                Ok(s) => {
                    let key = s.key_expr().to_string();
                    let bridge = key.split('/').nth(1).unwrap_or_default().to_string();
                    match s.kind() {
                        SampleKind::Put => {
                            liveliness(Liveliness::Up(key));
                            // Back after being away, or first seen with a since_id to catch
                            // up from: ask from the last id written for it.
                            let back = down.remove(&bridge);
                            let since = seen.last(&bridge).or(opts.since_id);
                            if (back || !caught_up.contains(&bridge)) && since.is_some() {
                                caught_up.insert(bridge.clone());
                                let events = history(session, &bridge, since, &mut out).await;
                                write_history(events, sinks, &mut seen, &mut out, opts)?;
                            }
                        }
                        SampleKind::Delete => {
                            down.insert(bridge);
                            liveliness(Liveliness::Down(key));
                        }
                    }
                }
                Err(e) => tracing::debug!(error = %e, "liveliness subscriber closed"),
            },
        }
    }
    for s in subscribers {
        if let Err(e) = s.undeclare().await {
            tracing::debug!(error = %e, "undeclare subscriber");
        }
    }
    out.undecodable = counts.undecodable.load(Ordering::Relaxed);
    out.dropped = counts.dropped.load(Ordering::Relaxed);
    if let Some(e) = counts.last_error.lock().ok().and_then(|g| g.clone()) {
        out.last_error = Some(e);
    }
    Ok(out)
}
