//! The control lease belongs to the client port that took it, not to the `client_id` it
//! wrote: a second process that copies the holder's id cannot release, take or use the
//! lease; once the holder's port is gone, the lease is free for the next client.

mod support;

use std::process::Command;
use std::time::{Duration, Instant};

use support::{FFD, Proc, connect, shipped, unique};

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
    let _sim = Proc::spawn_in("/", &["sim", "--lockstep", "--prefix", &prefix]);
    let config = shipped("config/ffd.toml");
    let _daemon = Proc::spawn_in(
        "/",
        &[
            "serve",
            "--config",
            config.to_str().unwrap(),
            "--prefix",
            &prefix,
        ],
    );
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

#[test]
fn sixty_four_clients_connect_at_once_and_the_sixty_fifth_is_told_the_limit() {
    let prefix = unique("many");
    let _sim = Proc::spawn_in("/", &["sim", "--lockstep", "--prefix", &prefix]);
    let config = shipped("config/ffd.toml");
    let _daemon = Proc::spawn_in(
        "/",
        &[
            "serve",
            "--config",
            config.to_str().unwrap(),
            "--prefix",
            &prefix,
        ],
    );
    let first = connect(&prefix, 1);
    let mut clients = vec![first];
    for id in 2..=ffipc::services::settings::CLIENTS as u64 {
        let c = ffipc::Client::builder()
            .prefix(&prefix)
            .client_id(id)
            .timeout(Duration::from_secs(10))
            .connect()
            .unwrap_or_else(|e| panic!("client {id} of 64: {e}"));
        clients.push(c);
    }
    // Every one of them is served.
    for c in &clients {
        c.ping().unwrap();
        c.wait_state(Duration::from_secs(5)).unwrap();
    }
    let e = ffipc::Client::builder()
        .prefix(&prefix)
        .client_id(65)
        .connect()
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("slots are taken") && e.contains("64 clients"),
        "the 65th: {e}"
    );
    // One leaves, and a newcomer is served.
    clients.pop();
    let c = ffipc::Client::builder()
        .prefix(&prefix)
        .client_id(66)
        .connect()
        .unwrap();
    c.ping().unwrap();
}
