//! The `run` assembler of `daf run`: opens the journal and the results directory, the
//! Zenoh session, its publishers, queryables (status, events history), liveliness token and
//! subscribers, and drives the owning task (module doc of [`super`]) until the shutdown
//! future resolves; then drains, flushes and closes everything.
//!
//! History queries (`bridge/{id}/daf/events/history`) are answered off the owning task: the
//! files are read on a blocking thread ([`crate::agent::sink::history`]), at most
//! [`HISTORY_READERS`] at a time.

use super::http::{HttpError, HttpServer, HttpState};
use super::session::{zenoh_config, ZenohConfigError};
use super::status::{JournalStatus, LatencyStats, LiveOutcome, Status, StreamHealth, StreamStatus};
use crate::agent::core::config::CompiledConfig;
use crate::agent::core::pipeline::Pipeline;
use crate::agent::sink::history::{HistoryQuery, HistorySource};
use crate::agent::sink::journal::{Journal, JournalError};
use crate::agent::sink::publish::{now_ns, Publication};
use crate::agent::sink::results::{ResultsDir, ResultsError};
use crate::agent::sink::{Sink, SinkError};
use crate::agent::source::intake::{
    offer_vehicle, Intake, IntakeCounts, IntakeStats, Received, StreamIntake, VEHICLE_QUEUE,
};
use crate::signal::evidence::{Evidence, RecentStreams};
use crate::signal::{keys, Channel, Event, SampleBatch, VehicleRecord};
use std::collections::BTreeMap;
use std::future::Future;
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::sync::mpsc;
use zenoh::bytes::Encoding;

/// How often fault counters are checked for new drops and decode errors.
pub const FAULT_CHECK_PERIOD: Duration = Duration::from_secs(1);
/// History queries read at the same time; one more is answered with an error ("busy").
pub const HISTORY_READERS: usize = 4;

/// Errors that stop (or prevent) a live run.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// The Zenoh configuration is refused by Zenoh.
    #[error(transparent)]
    ZenohConfig(#[from] ZenohConfigError),
    /// A Zenoh operation failed (opening the session, declaring a key, ...).
    #[error("zenoh: cannot {action}: {message}")]
    Zenoh {
        /// What was being done.
        action: String,
        /// Zenoh's reason.
        message: String,
    },
    /// A local sink failed.
    #[error(transparent)]
    Sink(#[from] SinkError),
    /// The journal cannot be opened.
    #[error(transparent)]
    Journal(#[from] JournalError),
    /// The results directory cannot be opened.
    #[error(transparent)]
    Results(#[from] ResultsError),
    /// `[http]` cannot be served: its values, its secrets' files, the listen address.
    #[error(transparent)]
    Http(#[from] HttpError),
}

fn zerr(action: impl Into<String>) -> impl FnOnce(zenoh::Error) -> LiveError {
    let action = action.into();
    move |e| LiveError::Zenoh {
        action,
        message: e.to_string(),
    }
}

/// What the owning task feeds the HTTP view ([`super::http`]): the state the routes read,
/// and whether it keeps evidence windows (not when `[http] history_traces = 0`).
struct HttpFeed {
    state: Arc<HttpState>,
    traces: bool,
}

/// The owning task's state: the pipeline, where its results go, the intake's health.
struct Agent<'s> {
    pipeline: Pipeline,
    out: Publication<'s>,
    intake: IntakeStats,
    vehicle_intake: Arc<StreamIntake>,
    queue_capacity: usize,
    started: Instant,
    health: [StreamHealth; 2],
    /// Faults already reported: (dropped, decode errors, rejected samples).
    reported: (u64, u64, u64),
    faults: Vec<String>,
    /// The HTTP view, when `[http]` is served.
    http: Option<HttpFeed>,
    /// The recent batches, when evidence windows are cut: the HTTP view shows them or the
    /// results directory (or a results MCAP sink) records them.
    recent: Option<RecentStreams>,
}

impl Agent<'_> {
    fn bridge_id(&self) -> String {
        self.pipeline.bridge().id.clone()
    }

    async fn handle(&mut self, r: Received) {
        let k = match r.channel {
            Channel::Strain => 0,
            Channel::Accel => 1,
        };
        self.health[k].record(&r.batch, r.at);
        if let Some(rb) = &mut self.recent {
            rb.push(r.channel, &r.batch);
        }
        self.out.saw_samples_until(self.health[k].last_sample_ns);
        // The arrival on the wall clock (the health checks' agent clock).
        let arrival_ns = now_ns().saturating_sub(r.at.elapsed().as_nanos() as u64);
        let events = self.pipeline.push_at(r.channel, &r.batch, arrival_ns);
        let any = !events.is_empty();
        for e in events {
            self.publish(e, Some(r.at)).await;
        }
        self.health_alerts().await;
        if any {
            // The page shows the counters, health and modal tracker that came with it.
            self.http_status("running");
        }
    }

    /// Gives the HTTP view the current status reply (stream health, counters, modal).
    fn http_status(&mut self, state: &'static str) {
        if self.http.is_some() {
            let st = self.status(state);
            if let Some(h) = &self.http {
                h.state.set_status(&st);
            }
        }
    }

    /// Publishes the stream-health and modal (fn drift) alerts raised since the last call.
    async fn health_alerts(&mut self) {
        for a in self.pipeline.take_health_alerts() {
            self.out.alert(a).await;
        }
        for a in self.pipeline.take_modal_alerts() {
            self.out.alert(a).await;
        }
    }

    /// An event, then its alert when it is over the threshold.
    async fn publish(&mut self, e: Event, received: Option<Instant>) {
        let alert = self.pipeline.alert_for(&e);
        // Cut before it moves on; shown once Zenoh and the sinks have it.
        let window = self.recent.as_mut().and_then(|r| r.window(&e));
        let record = window
            .as_ref()
            .filter(|_| self.out.wants_evidence())
            .map(Evidence::from);
        let shown = self.http.as_ref().map(|h| {
            let w = window.filter(|_| h.traces);
            (e.clone(), w)
        });
        let latency = self.out.event(e, record.as_ref(), received).await;
        if let (Some(h), Some((e, window))) = (&self.http, shown) {
            h.state.push_event(&e, window);
            if let Some(d) = latency {
                h.state.observe_latency(d);
            }
        }
        if let Some(a) = alert {
            self.out.alert(a).await;
        }
    }

    fn intake_counts(&self) -> [IntakeCounts; 2] {
        self.intake.counts()
    }

    /// New drops, decode errors or rejected samples since the last check become one fault
    /// alert (so a flood of bad input makes at most one alert per check).
    async fn check_faults(&mut self) {
        let ic = self.intake_counts();
        let dropped: u64 = ic.iter().map(|c| c.dropped_full).sum();
        let decode: u64 = ic.iter().map(|c| c.decode_errors).sum();
        let c = self.pipeline.counters();
        let rejected = c.strain_rejected.total() + c.accel_rejected.total();
        let (d0, e0, r0) = self.reported;
        if (dropped, decode, rejected) == (d0, e0, r0) {
            return;
        }
        self.reported = (dropped, decode, rejected);
        let mut parts = Vec::new();
        if dropped > d0 {
            parts.push(format!(
                "{} batches dropped, intake queue full (strain {}, accel {})",
                dropped - d0,
                ic[0].dropped_full,
                ic[1].dropped_full
            ));
        }
        if decode > e0 {
            let last = ic
                .iter()
                .filter_map(|c| c.last_decode_error.clone())
                .next_back()
                .unwrap_or_default();
            parts.push(format!(
                "{} payloads not decoded; latest: {last}",
                decode - e0
            ));
        }
        if rejected > r0 {
            let last = self
                .pipeline
                .recent_rejections()
                .last()
                .map(|e| e.to_string())
                .unwrap_or_default();
            parts.push(format!(
                "{} samples rejected (strain {}, accel {}); latest: {last}",
                rejected - r0,
                c.strain_rejected.total(),
                c.accel_rejected.total()
            ));
        }
        let msg = parts.join("; ");
        self.faults.push(msg.clone());
        self.out.fault_alert(msg).await;
    }

    fn status(&mut self, state: &'static str) -> Status {
        let now = Instant::now();
        let uptime = now.duration_since(self.started);
        let ic = self.intake_counts();
        let id = self.bridge_id();
        let mut streams = BTreeMap::new();
        for (k, (name, key)) in [("strain", keys::strain(&id)), ("accel", keys::accel(&id))]
            .into_iter()
            .enumerate()
        {
            let h = &mut self.health[k];
            streams.insert(
                name,
                StreamStatus {
                    key,
                    intake: ic[k].clone(),
                    batches_processed: h.batches,
                    last_sample_time_ns: h.last_sample_ns,
                    last_received_s_ago: h.last_at.map(|t| now.duration_since(t).as_secs_f64()),
                    samples_per_s: h.rate(now, uptime),
                },
            );
        }
        Status {
            bridge: id,
            state,
            uptime_s: uptime.as_secs_f64(),
            counters: self.pipeline.counters(),
            pending_events: self.pipeline.pending_events(),
            events_published: self.out.events,
            alerts_published: self.out.alerts,
            publish_errors: self.out.publish_errors,
            queue_capacity: self.queue_capacity,
            streams,
            last_event: self.out.last_event.clone(),
            latency: LatencyStats::of(&self.out.latencies),
            recent_rejections: self
                .pipeline
                .recent_rejections()
                .map(|e| e.to_string())
                .collect(),
            health: self.pipeline.health_conditions(),
            journal: self.out.journal.as_ref().map(|j| JournalStatus {
                path: j.path().display().to_string(),
                undelivered: j.undelivered().len(),
                unwritten: j.unwritten(),
                dropped_unwritten: j.dropped_unwritten(),
                republished: self.out.republished,
            }),
            results: self.out.results.as_ref().map(|r| r.status()),
            events_subscribed: self.out.matching,
            alert_threshold_daf: self.pipeline.alert_threshold_daf(),
            vehicle_records: self.vehicle_intake.counts(),
            modal: self
                .pipeline
                .modal()
                .enabled()
                .then(|| self.pipeline.modal().status()),
        }
    }

    async fn answer(&mut self, q: zenoh::query::Query, state: &'static str) {
        let status = self.status(state);
        let json = serde_json::to_vec(&status).unwrap_or_default();
        if let Err(e) = q
            .reply(q.key_expr().clone(), json)
            .encoding(Encoding::APPLICATION_JSON)
            .await
        {
            tracing::warn!(error = %e, "status reply failed");
        }
    }
}

/// Answers one history query on a blocking thread (module doc): one reply on `key`, the
/// JSON of a [`HistoryPage`](crate::agent::sink::history::HistoryPage); a bad selector, an
/// unreadable source or too many queries at once is an error reply saying so.
fn answer_history(
    q: zenoh::query::Query,
    source: &Arc<HistorySource>,
    readers: &Arc<tokio::sync::Semaphore>,
    key: &str,
) {
    let parsed = HistoryQuery::parse(q.parameters().as_str());
    let permit = readers.clone().try_acquire_owned();
    let (source, key) = (source.clone(), key.to_string());
    tokio::spawn(async move {
        let result = match (parsed, permit) {
            (Err(e), _) => Err(e.to_string()),
            (Ok(_), Err(_)) => Err(format!(
                "history: {HISTORY_READERS} queries are being read already; ask again"
            )),
            (Ok(hq), Ok(permit)) => {
                let read = tokio::task::spawn_blocking(move || {
                    let _permit = permit;
                    source.read(&hq)
                })
                .await;
                match read {
                    Ok(Ok(page)) => serde_json::to_vec(&page).map_err(|e| e.to_string()),
                    Ok(Err(e)) => Err(e.to_string()),
                    Err(e) => Err(format!("history: the reader failed: {e}")),
                }
            }
        };
        let sent = match result {
            Ok(json) => {
                q.reply(key.as_str(), json)
                    .encoding(Encoding::APPLICATION_JSON)
                    .await
            }
            Err(msg) => {
                tracing::warn!(error = %msg, "history query refused");
                q.reply_err(msg).encoding(Encoding::TEXT_PLAIN).await
            }
        };
        if let Err(e) = sent {
            tracing::warn!(error = %e, "history reply failed");
        }
    });
}

/// Run the live agent until `shutdown` resolves: subscribe, process, publish, answer
/// status queries; then drain, flush and close the session (see the module doc). `sinks`
/// are written as events come; the caller owns them and finishes them afterwards, as in
/// replay. The configuration is compiled for the live bridge ([`AgentConfig::compile_live`](crate::agent::core::config::AgentConfig::compile_live)).
///
/// `http`: the `[http]` server, bound by the caller before this opens Zenoh
/// ([`HttpServer::bind`], so a port in use is a configuration error and the URL can be
/// printed first). It is served on this runtime from here on, fed every published event
/// (with its evidence window), every alert, the latency and a status reply on every tick
/// and after events, and shut down (gracefully: [`super::http::SHUTDOWN_GRACE`]) after
/// the drain, once it has shown the final status.
pub async fn run(
    mut compiled: CompiledConfig,
    http: Option<HttpServer>,
    sinks: &mut [Box<dyn Sink>],
    shutdown: impl Future<Output = ()>,
) -> Result<LiveOutcome, LiveError> {
    // Served from the start (`/healthz` says "starting"); dropping `http_stop` (also on an
    // early error return) ends the server.
    let (http_stop, mut http_stopped) = tokio::sync::watch::channel(false);
    let mut http_feed = None;
    let mut http_task = None;
    if let Some(server) = http {
        let hcfg = compiled.config().http.clone().unwrap_or_default();
        let state = HttpState::new(&compiled.bridge().id, &hcfg);
        http_feed = Some(HttpFeed {
            state: state.clone(),
            traces: hcfg.history_traces_or_default() > 0,
        });
        http_task = Some(tokio::spawn(server.serve(state, async move {
            let _ = http_stopped.wait_for(|stop| *stop).await;
        })));
    }
    let cfg = compiled.config();
    let zcfg = zenoh_config(&cfg.zenoh)?;
    let capacity = cfg.zenoh.queue_capacity_or_default();
    let bridge = compiled.bridge().clone();
    let id = bridge.id.clone();
    // The journal first: event ids go on from the last one it holds.
    let journal = match cfg.journal.dir.clone() {
        Some(dir) => {
            let (j, rec) = Journal::open(&dir, &compiled.config().journal)?;
            tracing::info!(
                path = %j.path().display(),
                events = rec.events,
                undelivered = rec.undelivered,
                next_event_id = j.next_event_id(),
                "journal opened"
            );
            compiled.resume_event_ids(j.next_event_id());
            Some(j)
        }
        None => None,
    };
    let results = match &compiled.config().results.dir {
        Some(dir) => {
            let (r, rec) = ResultsDir::open(dir, &compiled.config().results, &bridge)?;
            tracing::info!(
                dir = %dir.display(),
                recovered_files = rec.files,
                recovered_records = rec.records,
                "results directory opened"
            );
            Some(r)
        }
        None => None,
    };
    let history = Arc::new(HistorySource {
        bridge: bridge.clone(),
        journal_dir: compiled.config().journal.dir.clone(),
        results_dir: compiled.config().results.dir.clone(),
    });
    if let Some(h) = &http_feed {
        // Events before this process's first are on disk only.
        let first = compiled.config().pipeline.first_event_id;
        h.state.set_history((*history).clone(), first);
    }
    let keep_recent = http_feed.as_ref().is_some_and(|h| h.traces)
        || results.is_some()
        || sinks.iter().any(|s| s.wants_evidence());
    let recent = keep_recent.then(|| RecentStreams::new(compiled.evidence_span_ns()));
    let pipeline = Pipeline::new(compiled);

    let session = zenoh::open(zcfg).await.map_err(zerr(
        "open the session (check zenoh.listen / zenoh.connect)",
    ))?;
    let (intake, mut rx) = Intake::new(&id, capacity);
    let events_pub = session
        .declare_publisher(keys::events(&id))
        .encoding(Encoding::APPLICATION_JSON)
        .await
        .map_err(zerr(format!("declare the publisher {}", keys::events(&id))))?;
    let alerts_pub = session
        .declare_publisher(keys::alerts(&id))
        .encoding(Encoding::APPLICATION_JSON)
        .await
        .map_err(zerr(format!("declare the publisher {}", keys::alerts(&id))))?;
    let status_q = session
        .declare_queryable(keys::status(&id))
        .await
        .map_err(zerr(format!("declare the queryable {}", keys::status(&id))))?;
    let history_key = keys::events_history(&id);
    let history_q = session
        .declare_queryable(history_key.as_str())
        .await
        .map_err(zerr(format!("declare the queryable {history_key}")))?;
    let history_readers = Arc::new(tokio::sync::Semaphore::new(HISTORY_READERS));
    let token = session
        .liveliness()
        .declare_token(keys::alive(&id))
        .await
        .map_err(zerr(format!(
            "declare the liveliness token {}",
            keys::alive(&id)
        )))?;
    let mut subscribers = Vec::new();
    for (channel, key) in [
        (Channel::Strain, keys::strain(&id)),
        (Channel::Accel, keys::accel(&id)),
    ] {
        let intake = intake.clone();
        let sub = session
            .declare_subscriber(key.as_str())
            .callback(move |sample| {
                intake.offer_sample(channel, &sample);
            })
            .await
            .map_err(zerr(format!("subscribe to {key}")))?;
        subscribers.push(sub);
    }
    // Vehicle records (optional stream): their own small queue, so they never take the
    // samples' place; decoded on the receive thread, never blocking it.
    let (vehicle_tx, mut vehicle_rx) = mpsc::channel::<VehicleRecord>(VEHICLE_QUEUE);
    let vehicle_stats = Arc::new(StreamIntake::default());
    {
        let key = keys::vehicles(&id);
        let stats = vehicle_stats.clone();
        let k = key.clone();
        let sub = session
            .declare_subscriber(key.as_str())
            .callback(move |sample| offer_vehicle(&vehicle_tx, &stats, &k, &sample))
            .await
            .map_err(zerr(format!("subscribe to {key}")))?;
        subscribers.push(sub);
    }
    let mut vehicles_open = true;
    // Deck temperature (°C sample batches) for the modal tracker's compensated baseline: a
    // small queue of its own; undecodable payloads and a full queue are dropped (debug log),
    // the strain and acceleration health counters are not about this optional stream.
    let (temp_tx, mut temp_rx) = tokio::sync::mpsc::channel::<SampleBatch>(64);
    let temp_key = keys::temperature(&id);
    let temp_sub = session
        .declare_subscriber(temp_key.as_str())
        .callback(move |sample| {
            match serde_json::from_slice::<SampleBatch>(&sample.payload().to_bytes()) {
                Ok(b) => {
                    if temp_tx.try_send(b).is_err() {
                        tracing::debug!("temperature batch dropped: queue full");
                    }
                }
                Err(e) => tracing::debug!(error = %e, "temperature payload not decoded"),
            }
        })
        .await
        .map_err(zerr(format!("subscribe to {temp_key}")))?;
    let mut temps_open = true;
    // The callbacks now hold the only senders.
    let intake_stats = intake.stats_handle();
    drop(intake);
    tracing::info!(bridge = %id, zid = %session.zid(), capacity, "live agent running");

    let matching_events = events_pub.matching_listener().await.map_err(zerr(format!(
        "listen for subscribers of {}",
        keys::events(&id)
    )))?;
    let matching = events_pub
        .matching_status()
        .await
        .map(|m| m.matching())
        .unwrap_or(false);
    let mut agent = Agent {
        pipeline,
        out: Publication::new(
            id.clone(),
            events_pub,
            alerts_pub,
            sinks,
            journal,
            results,
            matching,
        ),
        intake: intake_stats,
        vehicle_intake: vehicle_stats.clone(),
        queue_capacity: capacity,
        started: Instant::now(),
        health: Default::default(),
        reported: (0, 0, 0),
        faults: Vec::new(),
        http: http_feed,
        recent,
    };
    if let Some(h) = &agent.http {
        let state = h.state.clone();
        agent.out.on_alert(Box::new(move |a| state.push_alert(a)));
    }
    agent.http_status("running");
    if agent.out.matching {
        agent.out.republish().await;
    }
    let mut tick = tokio::time::interval(FAULT_CHECK_PERIOD);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    tokio::pin!(shutdown);
    let mut queries_open = true;
    let mut history_open = true;
    loop {
        tokio::select! {
            biased;
            () = &mut shutdown => break,
            v = vehicle_rx.recv(), if vehicles_open => match v {
                Some(v) => agent.pipeline.push_vehicle(v),
                None => vehicles_open = false,
            },
            r = rx.recv() => match r {
                Some(r) => agent.handle(r).await,
                None => break,
            },
            q = status_q.recv_async(), if queries_open => match q {
                Ok(q) => agent.answer(q, "running").await,
                Err(e) => {
                    tracing::warn!(error = %e, "status queryable closed");
                    queries_open = false;
                }
            },
            q = history_q.recv_async(), if history_open => match q {
                Ok(q) => answer_history(q, &history, &history_readers, &history_key),
                Err(e) => {
                    tracing::warn!(error = %e, "history queryable closed");
                    history_open = false;
                }
            },
            t = temp_rx.recv(), if temps_open => match t {
                Some(b) => agent.pipeline.push_temperature(&b),
                None => temps_open = false,
            },
            m = matching_events.recv_async() => match m {
                Ok(m) => {
                    let was = std::mem::replace(&mut agent.out.matching, m.matching());
                    tracing::info!(matching = m.matching(), "subscribers of the events key");
                    if m.matching() && !was {
                        agent.out.republish().await;
                    } else if was && !m.matching() {
                        agent.out.subscriber_lost();
                    }
                }
                Err(e) => tracing::debug!(error = %e, "matching listener closed"),
            },
            _ = tick.tick() => {
                agent.out.journal_retry().await;
                agent.out.results_tick().await;
                agent.check_faults().await;
                agent.pipeline.tick(now_ns());
                agent.health_alerts().await;
                agent.http_status("running");
            }
        }
    }
    if let Err(e) = temp_sub.undeclare().await {
        tracing::warn!(error = %e, "undeclare temperature subscriber");
    }

    tracing::info!("shutting down: undeclaring subscribers, draining the queue");
    // Stop intake: undeclaring the subscribers drops their callbacks and the senders in
    // them, so recv() ends with None once the queue is drained; closing the receiver as
    // well refuses a send still in flight on a receive thread (counted `dropped_closed`).
    for s in subscribers {
        if let Err(e) = s.undeclare().await {
            tracing::warn!(error = %e, "undeclare subscriber");
        }
    }
    vehicle_rx.close();
    while let Some(v) = vehicle_rx.recv().await {
        agent.pipeline.push_vehicle(v);
    }
    rx.close();
    while let Some(r) = rx.recv().await {
        agent.handle(r).await;
    }
    for e in agent.pipeline.finish() {
        agent.publish(e, None).await;
    }
    for a in agent.pipeline.take_modal_alerts() {
        agent.out.alert(a).await;
    }
    agent.check_faults().await;
    while let Ok(Some(q)) = status_q.try_recv() {
        agent.answer(q, "stopping").await;
    }
    agent.http_status("stopping");
    if let Some(r) = agent.out.results.take() {
        if let Err(e) = r.finish() {
            tracing::error!(error = %e, "results directory");
            agent.faults.push(e.to_string());
        }
    }
    let outcome = LiveOutcome {
        events: agent.out.events,
        alerts: agent.out.alerts,
        counters: agent.pipeline.counters(),
        intake: agent.intake_counts(),
        latency: LatencyStats::of(&agent.out.latencies),
        faults: std::mem::take(&mut agent.faults),
    };
    let sink_error = agent.out.sink_error.take();
    drop(agent);
    drop(status_q);
    drop(history_q);
    if let Err(e) = token.undeclare().await {
        tracing::warn!(error = %e, "undeclare the liveliness token");
    }
    if let Err(e) = session.close().await {
        tracing::warn!(error = %e, "closing the zenoh session");
    }
    let _ = http_stop.send(true);
    if let Some(t) = http_task {
        match t.await {
            Ok(Ok(())) => {}
            Ok(Err(e)) => tracing::warn!(error = %e, "http server"),
            Err(e) => tracing::warn!(error = %e, "http server task"),
        }
    }
    match sink_error {
        Some(e) => Err(LiveError::Sink(e)),
        None => Ok(outcome),
    }
}
