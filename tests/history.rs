//! Issue 15, catch-up: a consumer that was away closes its gap by `event_id` from the
//! agent's history (`bridge/{id}/daf/events/history`, answered from the journal and the
//! results directory) and `/api/events?since_id=N` still answers after the agent restarted.
//!
//! `daf run` with a journal, a results directory and `[http]`; the independent Python
//! publisher (`tests/python/live_publish.py`) streams a simulated recording; the Python
//! subscriber (`tests/python/subscribe_events.py`) stays up the whole time; a `daf tail`
//! is killed (`kill -9`) mid-stream and restarted with `--since-id` of the last event it
//! wrote. Needs python3 with `eclipse-zenoh` and `mcap`; fails loudly without them unless
//! `DAF_SKIP_PYTHON=1`.

use crate::live::Live;
use crate::util::{free_port, python_ready, Guard, BIN, ROOT};
use serde_json::Value;
use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The events of a JSON-lines file (`daf tail --format jsonl`, or `subscribe_events.py`'s
/// `{"event": ...}` lines), in file order; a torn last line is left out.
fn events_in(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str::<Value>(l).ok())
        .filter_map(|v| match v.get("event") {
            Some(e) => Some(e.clone()),
            None => (v["type"] == "event").then_some(v),
        })
        .collect()
}

fn ids(events: &[Value]) -> Vec<u64> {
    events
        .iter()
        .map(|e| e["event_id"].as_u64().unwrap())
        .collect()
}

/// id → daf (as JSON: a number or null).
fn dafs(events: &[Value]) -> BTreeMap<u64, Value> {
    events
        .iter()
        .map(|e| (e["event_id"].as_u64().unwrap(), e["daf"].clone()))
        .collect()
}

/// `daf tail --format jsonl --no-alerts` of the live agent into `out`, from `since_id`.
fn tail(live: &Live, out: &Path, since_id: u64) -> Guard {
    let file = std::fs::File::create(out).unwrap();
    let child = Command::new(BIN)
        .args(["tail", "--format", "jsonl", "--no-alerts", "--quiet"])
        .args([
            "--bridge",
            &live.bridge.id,
            "--since-id",
            &since_id.to_string(),
        ])
        .arg("--endpoint")
        .arg(format!("tcp/127.0.0.1:{}", live.port))
        .current_dir(ROOT)
        .stdout(file)
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    Guard::new(child)
}

fn http_get(port: u16, path: &str) -> Value {
    let mut s = TcpStream::connect(("127.0.0.1", port)).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    write!(
        s,
        "GET {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut text = String::new();
    s.read_to_string(&mut text).unwrap();
    let (head, body) = text.split_once("\r\n\r\n").unwrap();
    assert!(head.starts_with("HTTP/1.1 200"), "{path}: {head}\n{body}");
    serde_json::from_str(body).unwrap_or_else(|e| panic!("{path}: {e}: {body}"))
}

fn wait_for(what: &str, limit: Duration, mut ok: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !ok() {
        assert!(t0.elapsed() < limit, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The history queried by an independent client (Python zenoh), `since_id=0`.
fn python_history(live: &Live) -> Value {
    let script = format!(
        r#"
import json, zenoh
conf = zenoh.Config.from_json5('{{mode:"client",connect:{{endpoints:["tcp/127.0.0.1:{port}"]}},scouting:{{multicast:{{enabled:false}}}}}}')
with zenoh.open(conf) as s:
    pages = []
    for r in s.get("bridge/{id}/daf/events/history?since_id=0;limit=5", timeout=10.0):
        pages.append(json.loads(r.ok.payload.to_string()) if r.ok is not None else {{"error": r.err.payload.to_string()}})
    bad = []
    for r in s.get("bridge/{id}/daf/events/history?since_id=x", timeout=10.0):
        bad.append(r.err.payload.to_string() if r.err is not None else "answered")
    print(json.dumps({{"pages": pages, "bad": bad}}))
"#,
        port = live.port,
        id = live.bridge.id
    );
    let out = Command::new("timeout")
        .args(["60", "python3", "-c", &script])
        .current_dir(ROOT)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "python history query: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn history_catch_up_after_a_killed_subscriber_and_an_agent_restart() {
    if !python_ready() {
        return;
    }
    let scen_dir = tempfile::tempdir().unwrap();
    let scen = scen_dir.path().join("gaps.toml");
    std::fs::write(&scen, "gap_s = 20.0\ngap_jitter_s = 0.0\n").unwrap();
    let http_port = free_port();
    let mut live = Live::prepare(
        &["--fleet", "bd7", "--scenario", scen.to_str().unwrap()],
        &format!(
            "\n[journal]\ndir = \"{{dir}}/journal\"\n\n[results]\ndir = \"{{dir}}/results\"\n\n\
             [http]\nlisten = \"127.0.0.1:{http_port}\"\n"
        ),
        12,
        31,
    );
    live.spawn();
    let dir: PathBuf = live.dir.path().to_path_buf();

    // The first subscriber, up the whole time.
    let a_out = dir.join("a.jsonl");
    let mut a = Guard::new(
        Command::new("python3")
            .arg("tests/python/subscribe_events.py")
            .arg("--endpoint")
            .arg(format!("tcp/127.0.0.1:{}", live.port))
            .args(["--bridge", &live.bridge.id, "--timeout", "150", "--out"])
            .arg(&a_out)
            .current_dir(ROOT)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    wait_for("subscriber a", Duration::from_secs(20), || {
        std::fs::read_to_string(&a_out).is_ok_and(|t| t.contains("\"ready\""))
    });
    // The second, a `daf tail` (from the start: --since-id 0).
    let (b1_out, b2_out) = (dir.join("b1.jsonl"), dir.join("b2.jsonl"));
    let mut b1 = tail(&live, &b1_out, 0);
    std::thread::sleep(Duration::from_millis(500));

    let (b1_events, b2_events) = std::thread::scope(|scope| {
        let publisher = scope.spawn(|| live.python(&["--speed", "12", "--no-subscribe"]));
        wait_for("b1's first 3 events", Duration::from_secs(60), || {
            events_in(&b1_out).len() >= 3
        });
        let mut c = b1.take();
        c.kill().unwrap();
        c.wait().unwrap();
        let b1_events = events_in(&b1_out);
        // Away for about two vehicles, then back from the last id it wrote.
        std::thread::sleep(Duration::from_secs(4));
        let last = *ids(&b1_events).last().unwrap();
        let mut b2 = tail(&live, &b2_out, last);
        publisher.join().unwrap();
        wait_for("b2 up to event 12", Duration::from_secs(30), || {
            ids(&events_in(&b2_out)).contains(&12)
        });
        wait_for("a up to event 12", Duration::from_secs(30), || {
            ids(&events_in(&a_out)).contains(&12)
        });
        // Anything late (a duplicate) would come now.
        std::thread::sleep(Duration::from_millis(500));
        let mut c = b2.take();
        c.kill().unwrap();
        c.wait().unwrap();
        (b1_events, events_in(&b2_out))
    });
    let a_events = events_in(&a_out);
    let (b1_ids, b2_ids) = (ids(&b1_events), ids(&b2_events));
    eprintln!(
        "HISTORY: a {:?}; b before the kill {b1_ids:?}; b after {b2_ids:?}",
        ids(&a_events)
    );
    // Every event exactly once across the two runs of b: nothing missed, nothing twice.
    let b_all: Vec<u64> = b1_ids.iter().chain(&b2_ids).copied().collect();
    assert_eq!(
        b_all,
        (1..=12).collect::<Vec<_>>(),
        "b1 {b1_ids:?} b2 {b2_ids:?}"
    );
    assert!(
        b2_ids.len() >= 3,
        "b2 must have caught up on what it missed: {b2_ids:?}"
    );
    // The same events as the subscriber that never left (ids and DAFs).
    let a_dafs = dafs(&a_events);
    assert_eq!(
        a_dafs.keys().copied().collect::<Vec<_>>(),
        (1..=12).collect::<Vec<_>>()
    );
    let b_events: Vec<Value> = b1_events.into_iter().chain(b2_events).collect();
    assert_eq!(dafs(&b_events), a_dafs);
    let a_by_id: BTreeMap<u64, &Value> = a_events
        .iter()
        .map(|e| (e["event_id"].as_u64().unwrap(), e))
        .collect();
    for e in &b_events {
        let id = e["event_id"].as_u64().unwrap();
        let mut e = e.clone();
        e.as_object_mut().unwrap().remove("type");
        assert_eq!(&e, a_by_id[&id], "event {id}: tail and subscriber differ");
    }
    a.take().kill().unwrap();

    // The agent restarts: /api/events?since_id=0 still holds every event from before.
    let (exit, err) = live.stop();
    assert!(exit.success(), "daf run: {exit:?}\n{err}");
    live.spawn();
    wait_for("the HTTP view", Duration::from_secs(20), || {
        TcpStream::connect(("127.0.0.1", http_port)).is_ok()
    });
    let page = http_get(http_port, "/api/events?since_id=0");
    let got = page["events"].as_array().unwrap().clone();
    assert_eq!(ids(&got), (1..=12).collect::<Vec<_>>(), "{page:#}");
    assert_eq!(dafs(&got), a_dafs);
    assert_eq!(page["complete"], Value::Bool(true));
    let page = http_get(http_port, "/api/events?since_id=9&limit=2");
    assert_eq!(ids(page["events"].as_array().unwrap()), vec![10, 11]);
    assert_eq!(page["more"], Value::Bool(true));

    // An independent client asks the queryable: pages of 5, and a bad selector is named.
    let h = python_history(&live);
    let pages = h["pages"].as_array().unwrap();
    assert_eq!(pages.len(), 1, "{h:#}");
    assert_eq!(
        ids(pages[0]["events"].as_array().unwrap()),
        vec![1, 2, 3, 4, 5]
    );
    assert_eq!(pages[0]["more"], Value::Bool(true));
    let bad = h["bad"].as_array().unwrap();
    assert_eq!(bad.len(), 1, "{h:#}");
    assert!(
        bad[0].as_str().unwrap().contains("parameter since_id"),
        "{h:#}"
    );
    let (exit, err) = live.stop();
    assert!(exit.success(), "daf run: {exit:?}\n{err}");
}
