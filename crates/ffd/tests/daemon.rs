//! End-to-end tests of the daemon: `ffd serve` against `ffd sim --lockstep` in child
//! processes over shared memory, driven through the client API. Every test has its own
//! service prefix and stops its children on every exit path (a guard kills them on drop).

mod support;

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use ffipc::{Client, ClientError, ClientRequest, PlanRequest, response_status};
use support::{FAULT, FFD, HOLD, IDLE, PRESHAPE, Proc, connect, state_where, tempdir, unique};

fn root(p: &str) -> std::path::PathBuf {
    support::shipped(p)
}

fn sim(prefix: &str) -> Proc {
    let object = root("config/objects/door_mirror.toml");
    Proc::spawn(&[
        "sim",
        "--lockstep",
        "--prefix",
        prefix,
        "--object",
        object.to_str().unwrap(),
    ])
}

/// A daemon with a lockstep-friendly bus timeout, recording to `recording` if given.
fn serve(prefix: &str, dir: &Path, recording: Option<&Path>) -> Proc {
    serve_parts(prefix, dir, recording, &root("config/objects"))
}

/// [`serve`] with its part library in `objects`.
fn serve_parts(prefix: &str, dir: &Path, recording: Option<&Path>, objects: &Path) -> Proc {
    let cfg = serve_config(prefix, dir, recording, objects, "");
    Proc::spawn(&["serve", "--config", cfg.to_str().unwrap()])
}

/// The configuration file of [`serve_parts`], with `more` appended.
fn serve_config(
    prefix: &str,
    dir: &Path,
    recording: Option<&Path>,
    objects: &Path,
    more: &str,
) -> std::path::PathBuf {
    let cfg = dir.join(format!("{prefix}.toml"));
    let mut text = format!(
        "prefix = {prefix:?}\nobjects = {:?}\n[bus]\ntimeout_s = 0.5\n",
        objects.display().to_string()
    );
    if let Some(r) = recording {
        text += &format!("[recording]\npath = {:?}\n", r.display().to_string());
    }
    std::fs::write(&cfg, text + more).unwrap();
    cfg
}

/// `ffd plan-catalogue parts --db <dir>/grasps.json` as shipped: the database's path and text.
fn plan_catalogue(parts: &Path, dir: &Path) -> (std::path::PathBuf, serde_json::Value) {
    let db = dir.join("grasps.json");
    let out = support::ffd(&[
        "plan-catalogue",
        parts.to_str().unwrap(),
        "--db",
        db.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&db).unwrap();
    (db, serde_json::from_str(&text).unwrap())
}

/// The flanged ring as `ring.toml` in `parts`, beside its mesh; the ring's file.
fn ring_part(parts: &Path) -> std::path::PathBuf {
    std::fs::create_dir_all(parts).unwrap();
    let part = parts.join("ring.toml");
    let text = std::fs::read_to_string(root("config/catalogue/flanged_ring.toml")).unwrap();
    std::fs::write(
        &part,
        text.replace("name = \"flanged_ring\"", "name = \"ring\""),
    )
    .unwrap();
    std::fs::copy(
        root("config/catalogue/flanged_ring.stl"),
        parts.join("flanged_ring.stl"),
    )
    .unwrap();
    part
}

#[test]
fn a_part_without_an_initial_grasp_is_planned_from_its_mesh_and_grasped() {
    // A catalogue part: the daemon synthesises its plan, the simulator seats the part where that
    // plan puts it (the same deterministic planner), and the grasp converges to Hold. (Of the
    // catalogue, the flanged ring is the part the simulated grasp holds today; README.md, "A
    // grasp from the mesh alone", says why the others fault.)
    let p = unique("mesh");
    let dir = tempdir("mesh");
    let part = root("config/catalogue/flanged_ring.toml");
    let _sim = Proc::spawn(&[
        "sim",
        "--lockstep",
        "--prefix",
        &p,
        "--object",
        part.to_str().unwrap(),
    ]);
    let _daemon = serve_parts(&p, &dir, None, &root("config/catalogue"));
    let c = connect(&p, 9);
    c.acquire_lease().unwrap();
    let plan = c
        .plan(&PlanRequest::named("flanged_ring").unwrap())
        .unwrap();
    // The same plan as `ffd plan` makes from the file.
    let out = support::ffd(&["plan", "--object", part.to_str().unwrap(), "--json"]);
    assert!(out.status.success());
    let cli: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(cli["start"]["source"], "synthesised");
    assert_eq!(plan.d_min, cli["optimal"]["d_min"].as_f64().unwrap());
    for k in 0..3 {
        assert_eq!(
            plan.object_position_mm[k],
            cli["optimal"]["p_m"][k].as_f64().unwrap()
        );
    }
    support::seat(&p, &plan);
    c.grasp(plan.plan_id).unwrap();
    let s = state_where(&c, Duration::from_secs(60), "Hold", |s| {
        s.phase == HOLD || s.phase == FAULT
    });
    assert_eq!(s.phase, HOLD, "reason {}", s.reason);
    assert!(s.margin_min > 0.0, "margin {}", s.margin_min);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A PLAN of a part already planned — the same file content and options — is answered from
/// the planner thread's cache under a new plan id, its message saying so; a changed byte of
/// the part's files is planned again, and a plan from the cache is grasped like any other.
#[test]
fn a_part_planned_again_is_answered_from_the_plan_cache_until_its_file_changes() {
    let p = unique("cache");
    let dir = tempdir("cache");
    let parts = dir.join("parts");
    let part = ring_part(&parts);
    let _sim = Proc::spawn(&[
        "sim",
        "--lockstep",
        "--prefix",
        &p,
        "--object",
        part.to_str().unwrap(),
    ]);
    let _daemon = serve_parts(&p, &dir, None, &parts);
    let c = connect(&p, 11);
    c.acquire_lease().unwrap();
    let request = PlanRequest::named("ring").unwrap();
    let first = c.plan(&request).unwrap();
    assert_eq!(first.message(), "source: planned");
    let started = Instant::now();
    let again = c.plan(&request).unwrap();
    let cached_s = started.elapsed().as_secs_f64();
    assert_eq!(again.message(), "source: cache");
    assert_ne!(again.plan_id, first.plan_id);
    assert_eq!(again.d_min.to_bits(), first.d_min.to_bits());
    assert_eq!(again.forces_hand, first.forces_hand);
    assert_eq!(again.object_position_mm, first.object_position_mm);
    eprintln!("a PLAN from the cache: {:.1} ms round trip", cached_s * 1e3);
    // A changed byte of the mesh (a comment in the TOML would do too): planned again.
    let mut stl = std::fs::read(parts.join("flanged_ring.stl")).unwrap();
    stl[0] ^= 0x20; // the binary STL's free 80-byte header
    std::fs::write(parts.join("flanged_ring.stl"), &stl).unwrap();
    let changed = c.plan(&request).unwrap();
    assert_eq!(changed.message(), "source: planned");
    // The cached plan is grasped to Hold.
    support::seat(&p, &again);
    c.grasp(again.plan_id).unwrap();
    let s = state_where(&c, Duration::from_secs(60), "Hold", |s| {
        s.phase == HOLD || s.phase == FAULT
    });
    assert_eq!(s.phase, HOLD, "reason {}", s.reason);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_catalogued_part_is_answered_from_the_grasp_database_until_its_file_changes() {
    let p = unique("db");
    let dir = tempdir("db");
    let parts = dir.join("parts");
    let part = ring_part(&parts);
    // A part no hand can hold: the database keeps the planner's refusal.
    std::fs::write(
        parts.join("anvil.toml"),
        "name = \"anvil\"\nmass_kg = 200.0\nmu = 0.2\nmesh = \"flanged_ring.stl\"\n",
    )
    .unwrap();
    let (db, stored) = plan_catalogue(&parts, &dir);
    let ring = stored["parts"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == "ring")
        .unwrap();
    let _sim = Proc::spawn(&[
        "sim",
        "--lockstep",
        "--prefix",
        &p,
        "--object",
        part.to_str().unwrap(),
    ]);
    let more = format!("[planner]\ndatabase = {:?}\n", db.display().to_string());
    let cfg = serve_config(&p, &dir, None, &parts, &more);
    let daemon = Proc::spawn(&["serve", "--config", cfg.to_str().unwrap()]);
    let c = connect(&p, 12);
    c.acquire_lease().unwrap();
    // The library's file has the content the catalogue planned (from another path): a lookup.
    let request = PlanRequest::named("ring").unwrap();
    let started = Instant::now();
    let plan = c.plan(&request).unwrap();
    let looked_up_s = started.elapsed().as_secs_f64();
    assert_eq!(plan.message(), "source: database");
    assert_eq!(
        plan.d_min.to_bits(),
        ring["d_min"].as_f64().unwrap().to_bits()
    );
    assert_eq!(
        plan.q_s_mm.to_vec(),
        serde_json::from_value::<Vec<f64>>(ring["plan"]["q_s"].clone()).unwrap()
    );
    eprintln!(
        "a PLAN from the database: {:.1} ms round trip",
        looked_up_s * 1e3
    );
    // The stored refusal is the planner's (the wire carries its first words), at once.
    let anvil = stored["parts"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == "anvil")
        .unwrap();
    assert_eq!(anvil["status"], "no_grasp");
    match c.plan(&PlanRequest::named("anvil").unwrap()) {
        Err(ClientError::Rejected {
            status, message, ..
        }) => {
            assert_eq!(status, response_status::PLAN_FAILED);
            assert!(
                message.starts_with("no grasp found")
                    && anvil["reason"].as_str().unwrap().starts_with(&message),
                "{message}"
            );
        }
        other => panic!("{other:?}"),
    }
    // The stored plan is grasped to Hold (its LP follows gravity as a planned one's).
    support::seat(&p, &plan);
    c.grasp(plan.plan_id).unwrap();
    let s = state_where(&c, Duration::from_secs(60), "Hold", |s| {
        s.phase == HOLD || s.phase == FAULT
    });
    assert_eq!(s.phase, HOLD, "reason {}", s.reason);
    c.release().unwrap();
    // The file changed: the stored plan is not its plan any more; planned.
    let mut text = std::fs::read_to_string(&part).unwrap();
    text.push_str("# re-measured\n");
    std::fs::write(&part, text).unwrap();
    let changed = c.plan(&request).unwrap();
    assert_eq!(changed.message(), "source: planned");
    daemon.signal(libc::SIGTERM);
    let out = daemon.wait(Duration::from_secs(30));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("grasp database") && err.contains("1 plans, 1 refusals served"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_grasp_database_planned_otherwise_is_refused_at_start_up_with_the_reason() {
    let p = unique("dbbad");
    let dir = tempdir("dbbad");
    let parts = dir.join("parts");
    ring_part(&parts);
    let (_, good) = plan_catalogue(&parts, &dir);
    let serve_with = |what: &str, edit: &dyn Fn(&mut serde_json::Value), more: &str| {
        let mut d = good.clone();
        edit(&mut d);
        let file = dir.join(format!("{what}.json"));
        std::fs::write(&file, d.to_string()).unwrap();
        let text = format!(
            "prefix = {p:?}\n[planner]\ndatabase = {:?}\n{more}",
            file.display().to_string()
        );
        let cfg = dir.join(format!("{what}.toml"));
        std::fs::write(&cfg, text).unwrap();
        let out = Command::new(FFD)
            .args(["serve", "--config", cfg.to_str().unwrap()])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr).to_string();
        assert_eq!(out.status.code(), Some(2), "{what}: {err}");
        assert!(
            err.lines().count() == 1 && err.contains("planner.database"),
            "{what}: {err}"
        );
        err
    };
    // Other settings than the daemon's: pads as points.
    let err = serve_with("settings", &|_| {}, "pad_flatness_mm = 0.0\n");
    assert!(err.contains("other planner settings"), "{err}");
    let err = serve_with(
        "hand",
        &|d| d["header"]["hand_digest"] = "0".repeat(64).into(),
        "",
    );
    assert!(err.contains("another hand model"), "{err}");
    // A stored plan that does not give its stored d_min here.
    let err = serve_with("d_min", &|d| d["parts"][0]["d_min"] = 1.0.into(), "");
    assert!(err.contains("the plan of ring gives d_min"), "{err}");
    let err = serve_with("old", &|d| d["header"] = serde_json::Value::Null, "");
    assert!(err.contains("no header"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_recorded_grasp_replays_bit_for_bit_and_a_tampered_one_does_not() {
    let p = unique("rec");
    let dir = tempdir("rec");
    let rec = dir.join("run.mcap");
    let _sim = sim(&p);
    let daemon = serve(&p, &dir, Some(&rec));
    let c = connect(&p, 7);
    c.acquire_lease().unwrap();
    let plan = c.plan(&PlanRequest::named("door_mirror").unwrap()).unwrap();
    assert!(plan.d_min > 10.0, "d_min {}", plan.d_min);
    support::seat(&p, &plan);
    c.grasp(plan.plan_id).unwrap();
    // The grasp converges and holds.
    let s = state_where(&c, Duration::from_secs(60), "Hold", |s| {
        s.phase == HOLD || s.phase == FAULT
    });
    assert_eq!(s.phase, HOLD, "reason {}", s.reason);
    c.set_orientation([0.0, 9.0, 3.0]).unwrap();
    let s = state_where(&c, Duration::from_secs(60), "the new gravity", |s| {
        s.gravity_hand_mps2 == [0.0, 9.0, 3.0]
    });
    let t0 = s.stamp_ns;
    // The force LP follows the new gravity (the planner's re-solve reaches the controller).
    let s = state_where(&c, Duration::from_secs(60), "a second of Hold", |s| {
        s.stamp_ns > t0 + 1_000_000_000
    });
    assert_eq!(s.phase, HOLD);
    assert!(s.stats.replans >= 1, "{:?}", s.stats);
    assert!(s.xi > 0.0);
    // SIGTERM during Hold: safe state, file finished, exit 0.
    daemon.signal(libc::SIGTERM);
    let out = daemon.wait(Duration::from_secs(30));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("finished"), "{err}");
    let j = support::replay_json(&rec, "the recorded grasp");
    assert_eq!(j["identical"], true);
    assert!(j["ticks"].as_u64().unwrap() > 2000);
    assert_eq!(j["truncated"], false);

    // The file opens with the mcap reader and holds the channels the docs list.
    let bytes = std::fs::read(&rec).unwrap();
    let mut counts = std::collections::BTreeMap::<String, u64>::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        *counts.entry(m.unwrap().channel.topic.clone()).or_default() += 1;
    }
    let ticks = j["ticks"].as_u64().unwrap();
    for topic in ["/bus/feedback", "/bus/command", "/ffd/inputs"] {
        assert_eq!(counts[topic], ticks, "{topic}");
    }
    for topic in ["/hand/joint_states", "/hand/forces", "/hand/margins"] {
        assert_eq!(
            counts[topic],
            ticks.div_ceil(10),
            "{topic}: every 10th cycle"
        );
    }
    assert!(
        counts["/hand/phase"] >= 3,
        "idle, preshape, approach at least"
    );
    assert_eq!(counts["/hand/plan"], 1);

    // One changed byte in a recorded effort: replay names the divergence, exit 1. The
    // recording is rewritten uncompressed so the byte is easy to find: a raw command frame.
    let tampered = dir.join("tampered.mcap");
    {
        let mut w = mcap::WriteOptions::new()
            .compression(None)
            .create(std::io::BufWriter::new(
                std::fs::File::create(&tampered).unwrap(),
            ))
            .unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        for idx in &summary.metadata_indexes {
            w.write_metadata(&mcap::read::metadata(&bytes, idx).unwrap())
                .unwrap();
        }
        let mut n = 0u64;
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let mut m = m.unwrap();
            if m.channel.topic == "/bus/command" {
                n += 1;
                if n == 1500 {
                    let mut d = m.data.to_vec();
                    let effort = 24 + 24 * 2 + 16; // axes[2].effort
                    d[effort + 7] ^= 0x01;
                    m.data = std::borrow::Cow::Owned(d);
                }
            }
            w.write(&m).unwrap();
        }
        w.finish().unwrap();
    }
    let replay = Command::new(FFD)
        .args(["replay", tampered.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&replay.stderr);
    assert_eq!(replay.status.code(), Some(1), "{err}");
    assert!(
        err.contains("diverges at tick 1499") && err.contains("axis 2"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_requests_get_typed_errors_and_the_lease_keeps_a_second_client_out() {
    let p = unique("req");
    let dir = tempdir("req");
    let _sim = sim(&p);
    let _daemon = serve(&p, &dir, None);
    let a = connect(&p, 1);
    let b = connect(&p, 2);
    let before = state_where(&a, Duration::from_secs(30), "a state", |_| true);
    // Bad code, NaN, wrong version, unknown object, unknown plan.
    let mut bad = ClientRequest::Ping.to_frame(1, 10);
    bad.code = 77;
    let r = a.send_frame(&bad, Duration::from_secs(5)).unwrap();
    assert_eq!(r.status, response_status::BAD_REQUEST);
    assert!(r.message().contains("unknown code 77"));
    let mut nan = ClientRequest::SetOrientation {
        gravity_hand_mps2: [0.0; 3],
    }
    .to_frame(1, 11);
    nan.gravity_hand_mps2[0] = f64::NAN;
    let r = a.send_frame(&nan, Duration::from_secs(5)).unwrap();
    assert_eq!(r.status, response_status::BAD_REQUEST);
    // A number the code does not use is checked too.
    let mut unused = ClientRequest::Ping.to_frame(1, 13);
    unused.gravity_hand_mps2[2] = f64::NAN;
    let r = a.send_frame(&unused, Duration::from_secs(5)).unwrap();
    assert_eq!(r.status, response_status::BAD_REQUEST);
    assert!(r.message().contains("gravity_hand_mps2"), "{}", r.message());
    let mut old = ClientRequest::Ping.to_frame(1, 12);
    old.version = 0;
    let r = a.send_frame(&old, Duration::from_secs(5)).unwrap();
    assert!(r.message().contains("wire version 0"), "{}", r.message());
    match a.plan(&PlanRequest::named("no_such_part").unwrap()) {
        Err(ClientError::Rejected {
            status, message, ..
        }) => {
            assert_eq!(status, response_status::UNKNOWN_OBJECT);
            assert!(message.contains("no_such_part"));
        }
        other => panic!("{other:?}"),
    }
    // Motion needs the lease; a holds it, b is refused; anyone may abort.
    assert!(matches!(
        a.grasp(1),
        Err(ClientError::Rejected {
            status: response_status::LEASE_HELD,
            ..
        })
    ));
    a.acquire_lease().unwrap();
    // Not in this phase: REFUSED.
    assert!(matches!(
        a.release(),
        Err(ClientError::Rejected {
            status: response_status::REFUSED,
            ..
        })
    ));
    assert!(matches!(
        b.acquire_lease(),
        Err(ClientError::Rejected {
            status: response_status::LEASE_HELD,
            ..
        })
    ));
    assert!(matches!(
        b.release(),
        Err(ClientError::Rejected {
            status: response_status::LEASE_HELD,
            ..
        })
    ));
    assert!(matches!(
        a.grasp(99),
        Err(ClientError::Rejected {
            status: response_status::UNKNOWN_PLAN,
            ..
        })
    ));
    let plan = b.plan(&PlanRequest::named("door_mirror").unwrap()).unwrap(); // planning needs no lease
    assert!(matches!(
        b.grasp(plan.plan_id),
        Err(ClientError::Rejected {
            status: response_status::LEASE_HELD,
            ..
        })
    ));
    a.grasp(plan.plan_id).unwrap();
    state_where(&a, Duration::from_secs(30), "the preshape", |s| {
        s.phase == PRESHAPE
    });
    b.abort().unwrap();
    let s = state_where(&a, Duration::from_secs(30), "the abort", |s| {
        s.phase == FAULT
    });
    assert_eq!(s.reason, ffipc::reason::ABORTED);
    // Every refusal counted once: bad code, NaN, unused NaN, old version, unknown object,
    // grasp without the lease, release in Idle, b's acquire, b's release, unknown plan, b's
    // grasp. And the loop never missed a cycle for them (a lockstep bus has no deadline, so no
    // frame went stale either).
    assert_eq!(
        s.stats.bad_requests,
        before.stats.bad_requests + 11,
        "{:?}",
        s.stats
    );
    assert_eq!((s.stats.stale_frames, s.stats.bad_frames), (0, 0));
    // By kind, in every response: 4 bad requests, 4 LEASE_HELD (a's grasp, b's acquire,
    // release and grasp), 1 unknown object, 1 unknown plan, 1 REFUSED; the last was b's
    // grasp. The daemon started with none.
    let r = a.ping().unwrap().refusals;
    let mut want = [0u64; 9];
    want[response_status::BAD_REQUEST as usize] = 4;
    want[response_status::LEASE_HELD as usize] = 4;
    want[response_status::UNKNOWN_OBJECT as usize] = 1;
    want[response_status::UNKNOWN_PLAN as usize] = 1;
    want[response_status::REFUSED as usize] = 1;
    assert_eq!(r.by_status, want, "{r:?}");
    assert_eq!(before.stats.bad_requests, 0);
    assert_eq!(r.total(), s.stats.bad_requests, "{r:?}");
    assert_eq!(
        (r.last_code, r.last_status, r.last_client_id),
        (ffipc::request_code::GRASP, response_status::LEASE_HELD, 2)
    );
    a.reset_fault().unwrap();
    state_where(&a, Duration::from_secs(30), "idle again", |s| {
        s.phase == IDLE
    });
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_killed_simulator_is_noticed_and_a_new_one_is_served() {
    let p = unique("stale");
    let dir = tempdir("stale");
    let first = sim(&p);
    let _daemon = serve(&p, &dir, None);
    let c = connect(&p, 3);
    c.acquire_lease().unwrap();
    let plan = c.plan(&PlanRequest::named("door_mirror").unwrap()).unwrap();
    support::seat(&p, &plan);
    c.grasp(plan.plan_id).unwrap();
    let s = state_where(&c, Duration::from_secs(60), "Hold", |s| {
        s.phase == HOLD || s.phase == FAULT
    });
    assert_eq!(s.phase, HOLD, "reason {}", s.reason);
    first.kill();
    // The bus timeout (0.5 s) passes: the controller's safe state, reason stale feedback.
    let s = state_where(&c, Duration::from_secs(10), "the stale bus", |s| {
        s.phase == FAULT
    });
    assert_eq!(s.reason, ffipc::reason::STALE_FEEDBACK);
    assert!(s.stats.stale_frames >= 1);
    // A new simulator: a new bus session, the controller starts again, a grasp runs again.
    let _second = sim(&p);
    // (The old bus ended in Fault: idle can only be the new session.)
    state_where(&c, Duration::from_secs(30), "idle on the new bus", |s| {
        s.phase == IDLE
    });
    support::seat(&p, &plan);
    c.grasp(plan.plan_id).unwrap();
    state_where(&c, Duration::from_secs(60), "a new grasp", |s| {
        s.phase >= PRESHAPE && s.phase != FAULT
    });
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_killed_daemon_is_replaced_and_clients_reconnect() {
    let p = unique("restart");
    let dir = tempdir("restart");
    let _sim = sim(&p);
    let first = serve(&p, &dir, None);
    let c = connect(&p, 4);
    c.ping().unwrap();
    first.kill();
    // A new daemon cleans the dead one's shared memory (its single publisher and server
    // places) and serves; a new connection works.
    let second = serve(&p, &dir, None);
    let start = Instant::now();
    let c2 = loop {
        let c = Client::builder()
            .prefix(&p)
            .client_id(5)
            .timeout(Duration::from_millis(500))
            .connect();
        if let Ok(c) = c {
            if c.ping().is_ok() {
                break c;
            }
        }
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "no client could reach the new daemon"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    state_where(
        &c2,
        Duration::from_secs(30),
        "state from the new daemon",
        |s| s.stats.cycles > 10,
    );
    second.signal(libc::SIGTERM);
    assert!(second.wait(Duration::from_secs(30)).status.success());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn serve_refuses_a_bad_configuration_with_the_keys_name() {
    let dir = tempdir("cfg");
    let cfg = dir.join("bad.toml");
    std::fs::write(&cfg, "[bus]\ntimeout = 1.0\n").unwrap();
    let out = Command::new(FFD)
        .args(["serve", "--config", cfg.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("timeout") && err.lines().count() == 1, "{err}");
    std::fs::write(&cfg, "prefix = \"a b\"\n").unwrap();
    let out = Command::new(FFD)
        .args(["serve", "--config", cfg.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_recording_made_before_a_change_replays_bit_for_bit_with_this_binary() {
    // tools/make_replay_fixture.py made it with the wire-v2 daemon: a lockstep grasp of the
    // door mirror to Hold, a turn of the hand and its re-solve, SIGTERM.
    let fixture = root("crates/ffd/tests/fixtures/grasp-wire-v2.mcap");
    let j = support::replay_json(&fixture, "the fixture");
    assert_eq!(j["identical"], true, "{j}");
    assert_eq!(j["ticks"], 4963);
    assert_eq!(j["truncated"], false);
    // It exercises what a refactoring could break: a grasp target and a gravity re-solve
    // among its inputs (kind at byte 32 of each `/ffd/inputs` record, docs in record.rs).
    let bytes = std::fs::read(&fixture).unwrap();
    let mut kinds = std::collections::BTreeMap::<u32, u64>::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic == "/ffd/inputs" {
            let k = u32::from_le_bytes(m.data[32..36].try_into().unwrap());
            *kinds.entry(k).or_default() += 1;
        }
    }
    assert_eq!(kinds.get(&1), Some(&1), "one GRASP: {kinds:?}");
    assert!(
        kinds.get(&2).is_some_and(|n| *n >= 1),
        "a re-solve: {kinds:?}"
    );
}
