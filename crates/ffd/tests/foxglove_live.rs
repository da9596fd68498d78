//! The live 3D view: `ffd serve --foxglove` on the shipped configuration speaks Foxglove's
//! WebSocket protocol to a viewer, which receives every link's frame transform and the force
//! arrows while a grasp holds; a viewer that stops reading loses its own messages (counted)
//! while the other viewer and the loop go on; a lockstep bus misses no deadline meanwhile.

mod support;

use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use serde_json::Value;
use support::*;
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket};

type Viewer = WebSocket<TcpStream>;

/// SO_RCVBUF of 4 KiB on a viewer's socket (the kernel's autotuning otherwise lets a
/// loopback socket take megabytes before the daemon's writer blocks).
fn shrink_receive_buffer(stream: &TcpStream) {
    use std::os::fd::AsRawFd;
    let bytes: libc::c_int = 4096;
    // SAFETY: a valid socket descriptor, and a c_int option value of the size given.
    let rc = unsafe {
        libc::setsockopt(
            stream.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_RCVBUF,
            (&bytes as *const libc::c_int).cast(),
            std::mem::size_of::<libc::c_int>() as libc::socklen_t,
        )
    };
    assert_eq!(
        rc,
        0,
        "setsockopt(SO_RCVBUF): {}",
        std::io::Error::last_os_error()
    );
}

/// The most a kernel send buffer grows to by itself (the third field of tcp_wmem), bytes.
fn kernel_send_buffer_max() -> u64 {
    let text = std::fs::read_to_string("/proc/sys/net/ipv4/tcp_wmem").unwrap();
    text.split_whitespace().nth(2).unwrap().parse().unwrap()
}

/// Bytes of message data the viewers of this test have read.
static RECEIVED_BYTES: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
/// The largest message-data frame they have read on a queued (not latched) channel, bytes.
static LARGEST_MESSAGE: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// A viewer connected to `addr`, offering the Foxglove subprotocols as Foxglove does.
fn viewer(addr: &str) -> Viewer {
    let mut request = format!("ws://{addr}").into_client_request().unwrap();
    request.headers_mut().insert(
        "sec-websocket-protocol",
        "foxglove.sdk.v1, foxglove.websocket.v1".parse().unwrap(),
    );
    let stream = TcpStream::connect(addr).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    let (ws, response) = tungstenite::client(request, stream).unwrap();
    assert_eq!(
        response.headers()["sec-websocket-protocol"],
        "foxglove.sdk.v1"
    );
    ws
}

fn next_text(ws: &mut Viewer) -> Value {
    loop {
        if let Message::Text(t) = ws.read().unwrap() {
            return serde_json::from_str(&t).unwrap();
        }
    }
}

/// Subscribes to every advertised channel; subscription id = channel id + 100. The channels
/// by id.
fn subscribe_all(ws: &mut Viewer) -> std::collections::HashMap<u32, Value> {
    let info = next_text(ws);
    assert_eq!(info["op"], "serverInfo", "{info}");
    let adv = next_text(ws);
    assert_eq!(adv["op"], "advertise", "{adv}");
    let channels: std::collections::HashMap<u32, Value> = adv["channels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| (c["id"].as_u64().unwrap() as u32, c.clone()))
        .collect();
    for c in channels.values() {
        assert_eq!(c["encoding"], "json");
        assert_eq!(c["schemaEncoding"], "jsonschema");
        // The schema advertised parses.
        serde_json::from_str::<Value>(c["schema"].as_str().unwrap()).unwrap();
    }
    let subs: Vec<Value> = channels
        .keys()
        .map(|id| serde_json::json!({"id": id + 100, "channelId": id}))
        .collect();
    ws.send(Message::text(
        serde_json::json!({"op": "subscribe", "subscriptions": subs}).to_string(),
    ))
    .unwrap();
    channels
}

/// The next message-data frame: (topic, log time, JSON).
fn next_message(
    ws: &mut Viewer,
    channels: &std::collections::HashMap<u32, Value>,
) -> (String, u64, Value) {
    loop {
        if let Message::Binary(b) = ws.read().unwrap() {
            assert_eq!(b[0], 1, "opcode of message data");
            use std::sync::atomic::Ordering::Relaxed;
            RECEIVED_BYTES.fetch_add(b.len() as u64, Relaxed);
            let sub = u32::from_le_bytes(b[1..5].try_into().unwrap());
            let ns = u64::from_le_bytes(b[5..13].try_into().unwrap());
            let topic = channels[&(sub - 100)]["topic"]
                .as_str()
                .unwrap()
                .to_string();
            if !["/part/scene", "/robot_description"].contains(&topic.as_str()) {
                LARGEST_MESSAGE.fetch_max(b.len() as u64, Relaxed);
            }
            return (topic, ns, serde_json::from_slice(&b[13..]).unwrap());
        }
    }
}

#[test]
fn a_viewer_sees_every_link_and_the_forces_while_a_slow_one_loses_only_its_own() {
    let prefix = unique("fxlive");
    let _sim = lockstep_sim(&prefix);
    let config = shipped("config/ffd.toml");
    let mut child = Command::new(FFD)
        .current_dir("/")
        .args([
            "serve",
            "--config",
            config.to_str().unwrap(),
            "--prefix",
            &prefix,
        ])
        .args(["--foxglove", "127.0.0.1:0"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = child.stderr.take().unwrap();
    let serve = Proc::from_child(child);
    let (lines_tx, lines) = mpsc::channel::<String>();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = lines_tx.send(line);
        }
    });
    let addr = loop {
        let line = lines
            .recv_timeout(Duration::from_secs(30))
            .expect("the daemon says where its live view is");
        if let Some(a) = line.split("foxglove live view on ws://").nth(1) {
            break a.trim().to_string();
        }
    };

    let mut good = viewer(&addr);
    let channels = subscribe_all(&mut good);
    // The URDF is latched: it comes at once, before any grasp.
    let (topic, _, description) = next_message(&mut good, &channels);
    assert_eq!(topic, "/robot_description");
    assert_eq!(description["data"], ffkin::DEFAULT_URDF);

    // A viewer that subscribes and then never reads, with a small receive buffer: its
    // socket fills after a few messages whatever the run's length, then its queue.
    let mut slow = viewer(&addr);
    shrink_receive_buffer(slow.get_ref());
    subscribe_all(&mut slow);
    let received_before_slow = RECEIVED_BYTES.load(std::sync::atomic::Ordering::Relaxed);

    let client = connect(&prefix, 7);
    grasp_to_hold(&client);

    // While holding: every link's transform, the part's, eight arrows, the part's mesh.
    let links: Vec<String> = urdf_rs::read_from_string(ffkin::DEFAULT_URDF)
        .unwrap()
        .links
        .into_iter()
        .map(|l| l.name)
        .filter(|l| l != "hand")
        .collect();
    let (mut tf_ok, mut arrows_ok, mut part_ok) = (false, false, false);
    let start = Instant::now();
    while !(tf_ok && arrows_ok && part_ok) {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "tf {tf_ok}, arrows {arrows_ok}, part {part_ok}"
        );
        let (topic, _, v) = next_message(&mut good, &channels);
        match topic.as_str() {
            "/tf" => {
                let children: Vec<&str> = v["transforms"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|t| t["child_frame_id"].as_str().unwrap())
                    .collect();
                tf_ok = links.iter().all(|l| children.contains(&l.as_str()))
                    && children.contains(&"part");
            }
            "/hand/scene" => {
                let forces = v["entities"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .find(|e| e["id"] == "forces")
                    .unwrap();
                arrows_ok = forces["arrows"].as_array().unwrap().len() == 8;
            }
            "/part/scene" => {
                part_ok = v["entities"][0]["models"][0]["media_type"] == "model/stl";
            }
            _ => {}
        }
    }
    // The good viewer keeps receiving while the slow one's queue stays full.
    let mut later = 0;
    let until = Instant::now() + Duration::from_secs(4);
    while Instant::now() < until {
        if next_message(&mut good, &channels).0 == "/tf" {
            later += 1;
        }
    }
    assert!(later >= 20, "{later} transforms in 4 s");
    // The slow viewer was offered what the good one read. Hold until that is more than
    // every buffer between the daemon and the slow viewer holds (the kernel's send buffer
    // at its largest, the 4 KiB receive buffer, the daemon's queue of 64 messages; the
    // latched part model bypasses the queue), twice:
    // then the slow viewer's messages must have been dropped, however short or slow the run.
    let budget = 2
        * (kernel_send_buffer_max()
            + 64 * LARGEST_MESSAGE.load(std::sync::atomic::Ordering::Relaxed));
    let start = Instant::now();
    while RECEIVED_BYTES.load(std::sync::atomic::Ordering::Relaxed) - received_before_slow < budget
    {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "the good viewer read {} of {budget} bytes in 120 s",
            RECEIVED_BYTES.load(std::sync::atomic::Ordering::Relaxed) - received_before_slow
        );
        next_message(&mut good, &channels);
    }
    eprintln!(
        "the good viewer read {} bytes after the slow one subscribed ({budget} needed), the last of them in {:.1} s",
        RECEIVED_BYTES.load(std::sync::atomic::Ordering::Relaxed) - received_before_slow,
        start.elapsed().as_secs_f64()
    );
    let state = client.wait_state(Duration::from_secs(5)).unwrap();
    assert_eq!(state.phase, HOLD, "reason {}", reason(state.reason));
    assert_eq!(
        state.stats.deadline_misses, 0,
        "a lockstep bus has no deadline to miss"
    );
    drop(slow);
    drop(good);

    serve.signal(libc::SIGTERM);
    let out = serve.wait(Duration::from_secs(30));
    assert!(out.status.success());
    let summary = std::iter::from_fn(|| lines.recv_timeout(Duration::from_secs(5)).ok())
        .find(|l| l.contains("foxglove live view:"))
        .expect("the daemon sums up its live view");
    let dropped: u64 = summary
        .split(" messages sent, ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{summary}"));
    eprintln!("{summary}");
    assert!(
        dropped > 0,
        "the slow viewer's messages were dropped: {summary}"
    );
    assert!(summary.contains("2 viewer(s)"), "{summary}");
}

#[test]
fn a_live_view_address_that_is_not_one_is_refused_with_its_key() {
    let out = ffd_from_root(&[
        "serve",
        "--prefix",
        &unique("fxbad"),
        "--foxglove",
        "localhost",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("foxglove.listen = \"localhost\""), "{err}");
    assert_eq!(err.lines().count(), 1, "one line: {err}");
}
