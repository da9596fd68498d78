//! The daemon against many and hostile clients, each limit of docs/security.md with its test:
//! the control lease belongs to the client port that took it, not to the `client_id` it
//! wrote (a second process that copies the holder's id cannot release, take or use it; once
//! the holder's port is gone it is free); 64 clients at once and a clear error for the 65th;
//! ABORT from the holder only when so configured; PLANs beyond the planner's queue get BUSY.

mod support;

use std::process::Command;
use std::time::{Duration, Instant};

use support::{FFD, connect, shipped, unique};

/// `ffd client --prefix P --client-id ID ARGS…` in another process.
fn other_process(prefix: &str, id: u64, args: &[&str]) -> (bool, String) {
    let out = Command::new(FFD)
        .current_dir("/")
        .args(["client", "--prefix", prefix, "--client-id", &id.to_string()])
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        ),
    )
}

#[test]
fn a_copied_client_id_cannot_release_take_or_use_the_lease() {
    let prefix = unique("lease");
    let _sim = support::lockstep_sim(&prefix);
    let _daemon = support::serve_config(&prefix, &shipped("config/ffd.toml"));
    let holder = connect(&prefix, 77);
    assert_eq!(holder.acquire_lease().unwrap().lease_holder, 77);
    // Another process, the holder's id: every lease operation and motion is refused.
    for args in [
        &["unlease"][..],
        &["lease"][..],
        &["orientation", "0", "9.81", "0"][..],
        &["reset"][..],
    ] {
        let (ok, text) = other_process(&prefix, 77, args);
        assert!(!ok, "{args:?} from a copied id succeeded: {text}");
        assert!(
            text.contains("lease"),
            "{args:?}: the refusal names the lease: {text}"
        );
    }
    // The holder still holds it and may use it.
    let r = holder.ping().unwrap();
    assert_eq!(r.lease_holder, 77);
    holder.set_orientation([0.0, 9.81, 0.0]).unwrap();
    // The holder's port gone (its process exited, or here: its client dropped), the lease
    // is free for the next client.
    drop(holder);
    let start = Instant::now();
    loop {
        let (ok, text) = other_process(&prefix, 5, &["lease"]);
        if ok {
            assert!(text.contains("\"lease_holder\":5"), "{text}");
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "the lease outlived its holder's port: {text}"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// `[ipc] max_clients` of a configuration file.
fn max_clients(config: &std::path::Path) -> usize {
    let v: toml::Value = toml::from_str(&std::fs::read_to_string(config).unwrap()).unwrap();
    v["ipc"]["max_clients"].as_integer().unwrap() as usize
}

/// With the daemon on `config`: exactly `[ipc] max_clients` clients connect and are served
/// at once; one more is told the limit (the number and the key); when one leaves, a
/// newcomer is served.
fn the_client_limit_holds(tag: &str, config: &std::path::Path) {
    let limit = max_clients(config);
    let prefix = unique(tag);
    let _sim = support::lockstep_sim(&prefix);
    let _daemon = support::serve_config(&prefix, config);
    let first = connect(&prefix, 1);
    let mut clients = vec![first];
    for id in 2..=limit as u64 {
        let c = ffipc::Client::builder()
            .prefix(&prefix)
            .client_id(id)
            .timeout(Duration::from_secs(10))
            .connect()
            .unwrap_or_else(|e| panic!("client {id} of {limit}: {e}"));
        clients.push(c);
    }
    // Every one of them is served.
    for c in &clients {
        c.ping().unwrap();
        c.wait_state(Duration::from_secs(5)).unwrap();
    }
    let e = ffipc::Client::builder()
        .prefix(&prefix)
        .client_id(limit as u64 + 1)
        .connect()
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(&format!("all its {limit} client slots are taken"))
            && e.contains("[ipc] max_clients"),
        "client {}: {e}",
        limit + 1
    );
    // One leaves, and a newcomer is served.
    clients.pop();
    let c = ffipc::Client::builder()
        .prefix(&prefix)
        .client_id(limit as u64 + 2)
        .connect()
        .unwrap();
    c.ping().unwrap();
}

#[test]
fn sixty_four_clients_connect_at_once_and_the_sixty_fifth_is_told_the_limit() {
    let shipped = shipped("config/ffd.toml");
    assert_eq!(max_clients(&shipped), 64, "the shipped limit");
    the_client_limit_holds("many", &shipped);
    assert_eq!(ffipc::Limits::default().clients, 64, "the built-in default");
}

#[test]
fn a_site_sets_the_client_limit_and_requests_in_flight_in_its_configuration() {
    let dir = support::tempdir("limits");
    let text = std::fs::read_to_string(shipped("config/ffd.toml")).unwrap();
    let config = dir.join("ffd.toml");
    std::fs::write(
        &config,
        text.replace("max_clients = 64 ", "max_clients = 5 ")
            .replace("requests_in_flight = 2 ", "requests_in_flight = 1 "),
    )
    .unwrap();
    assert_eq!(max_clients(&config), 5);
    the_client_limit_holds("fewer", &config);
    // The service as the daemon made it: what a client sees of the site's limits.
    let prefix = unique("inflight");
    let _sim = support::lockstep_sim(&prefix);
    let _daemon = support::serve_config(&prefix, &config);
    let c = connect(&prefix, 1);
    assert_eq!(
        c.limits(),
        ffipc::Limits {
            clients: 5,
            requests_in_flight: 1
        }
    );
    c.ping().unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn with_abort_from_holder_only_the_lease_holder_may_abort() {
    let dir = support::tempdir("abortholder");
    let text = std::fs::read_to_string(shipped("config/ffd.toml")).unwrap();
    assert!(
        text.contains("abort_from = \"anyone\""),
        "the shipped default"
    );
    let config = dir.join("ffd.toml");
    std::fs::write(
        &config,
        text.replace("abort_from = \"anyone\"", "abort_from = \"holder\""),
    )
    .unwrap();
    let prefix = unique("abortholder");
    let _sim = support::lockstep_sim(&prefix);
    let _daemon = support::serve_config(&prefix, &config);
    let holder = connect(&prefix, 1);
    let other = connect(&prefix, 2);
    holder.acquire_lease().unwrap();
    match other.abort() {
        Err(ffipc::ClientError::Rejected { status, .. }) => {
            assert_eq!(status, ffipc::response_status::LEASE_HELD)
        }
        r => panic!("a non-holder's abort: {r:?}"),
    }
    holder.abort().unwrap();
    let s = support::state_where(&holder, Duration::from_secs(10), "the abort", |s| {
        s.phase == support::FAULT
    });
    assert_eq!(s.reason, ffipc::reason::ABORTED);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn plans_beyond_the_planners_queue_of_four_get_busy_and_are_counted() {
    let prefix = unique("busy");
    let _sim = support::lockstep_sim(&prefix);
    let _daemon = support::serve_config(&prefix, &shipped("config/ffd.toml"));
    let watcher = connect(&prefix, 100);
    let before = watcher.statistics().unwrap().bad_requests;
    // Eight clients ask for a plan at the same moment; the planner takes four at a time.
    let barrier = std::sync::Barrier::new(8);
    let statuses: Vec<u32> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..8u64)
            .map(|k| {
                let (prefix, barrier) = (&prefix, &barrier);
                scope.spawn(move || {
                    let c = connect(prefix, 10 + k);
                    barrier.wait();
                    match c.plan(&ffipc::PlanRequest::named("door_mirror").unwrap()) {
                        Ok(_) => ffipc::response_status::OK,
                        Err(ffipc::ClientError::Rejected { status, .. }) => status,
                        Err(e) => panic!("client {k}: {e}"),
                    }
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let busy = statuses
        .iter()
        .filter(|s| **s == ffipc::response_status::BUSY)
        .count();
    let ok = statuses
        .iter()
        .filter(|s| **s == ffipc::response_status::OK)
        .count();
    assert_eq!(busy + ok, 8, "{statuses:?}");
    assert!(busy >= 1 && ok >= 4, "{statuses:?}");
    let after = watcher.statistics().unwrap().bad_requests;
    assert_eq!(after - before, busy as u64, "each BUSY counted once");
}

#[test]
fn a_process_of_another_user_cannot_open_the_daemons_services() {
    use std::os::unix::fs::PermissionsExt;
    use std::os::unix::process::CommandExt;
    // Starting a process as another user needs root; CI runs as root, so the model of
    // docs/security.md is checked there. Elsewhere the test says why it did nothing.
    // SAFETY: geteuid(2) cannot fail.
    if unsafe { libc::geteuid() } != 0 {
        eprintln!("not root: no process of another user can be started; not checked here");
        return;
    }
    let prefix = unique("otheruser");
    let _sim = support::lockstep_sim(&prefix);
    let _daemon = support::serve_config(&prefix, &shipped("config/ffd.toml"));
    let own = connect(&prefix, 1);
    own.ping().unwrap();
    // The same binary, where user `nobody` may run it.
    let dir = support::tempdir("otheruser");
    let ffd = dir.join("ffd");
    std::fs::copy(FFD, &ffd).unwrap();
    for p in [&dir, &ffd] {
        std::fs::set_permissions(p, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    let out = Command::new(&ffd)
        .uid(65534)
        .gid(65534)
        .current_dir("/")
        .args(["client", "--prefix", &prefix, "status"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "nobody opened the services: {err}");
    assert!(
        err.contains("only the daemon's user may open its services"),
        "{err}"
    );
    // The daemon goes on serving its own user.
    own.ping().unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
}
