//! Bounded recordings: a lockstep grasp held long enough to rotate files many times leaves
//! at most `keep_files` files, each under `max_file_mb` plus one chunk, each replaying on its
//! own and the kept ones continuing each other; a recording directory below
//! `min_free_mb` stops the recorder with one message while the loop runs on, missing
//! nothing. Each test has its own prefix and directory; children are killed on every exit.

mod support;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use support::{HOLD, Proc, connect, reason, shipped, state_where, tempdir, unique};

/// The shipped configuration with the `[recording]` keys of `recording` (TOML lines) instead
/// of its own.
fn config_with(dir: &Path, recording: &str) -> PathBuf {
    let text = std::fs::read_to_string(shipped("config/ffd.toml")).unwrap();
    let start = text.find("[recording]").unwrap();
    let end = start + text[start..].find("\n[").unwrap();
    let text = format!(
        "{}[recording]\n{recording}\n{}",
        &text[..start],
        &text[end..]
    );
    let path = dir.join("ffd.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn mcaps(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        .collect();
    v.sort();
    v
}

/// Simulator (lockstep) and daemon on `config`, the door mirror grasped and held.
fn holding(tag: &str, config: &Path) -> (String, Proc, Proc, ffipc::Client) {
    let prefix = unique(tag);
    let sim = support::lockstep_sim(&prefix);
    let daemon = support::serve_config(&prefix, config);
    let client = connect(&prefix, 5);
    support::grasp_to_hold(&client);
    (prefix, sim, daemon, client)
}

#[test]
fn a_rotating_recording_keeps_its_last_files_each_replayable_and_continuous() {
    let dir = tempdir("rotate");
    let base = dir.join("rec.mcap");
    let config = config_with(
        &dir,
        &format!(
            "path = {:?}\nmax_file_mb = 2\nkeep_files = 3\nchunk_bytes = 262144",
            base.display().to_string()
        ),
    );
    let (_prefix, sim, daemon, _client) = holding("rotate", &config);
    // Hold until the sixth file has begun (names carry their number).
    let start = Instant::now();
    loop {
        let files = mcaps(&dir);
        let newest = files
            .last()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned());
        if newest.is_some_and(|n| n.starts_with("rec-00006-")) {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(300),
            "no sixth file: {files:?}"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    daemon.signal(libc::SIGTERM);
    let out = daemon.wait(Duration::from_secs(30));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("3 file(s) kept"), "{stderr}");
    drop(sim);
    let files = mcaps(&dir);
    assert_eq!(files.len(), 3, "{files:?}");
    for (k, f) in files.iter().enumerate() {
        let size = std::fs::metadata(f).unwrap().len();
        assert!(
            size < 2_000_000 + 262_144 + 65_536,
            "{} is {size} bytes",
            f.display()
        );
        let j = support::replay_json(f, "one file");
        assert_eq!(j["identical"], true, "{j}");
        assert_eq!(j["files"][0]["starts_from_state"], true, "{j}");
        // The newest file had just begun when the daemon stopped.
        let least = if k + 1 < files.len() { 1000 } else { 1 };
        assert!(j["ticks"].as_u64().unwrap() >= least, "{j}");
    }
    // The kept files, in order, continue each other.
    let mut args = vec!["replay", "--json"];
    args.extend(files.iter().map(|p| p.to_str().unwrap()));
    let out = support::ffd(&args);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    let j: serde_json::Value = serde_json::from_str(text.trim()).unwrap();
    assert_eq!(j["continuous"], true, "{j}");
    assert_eq!(j["identical"], true, "{j}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn below_the_free_space_floor_the_recorder_stops_once_and_the_loop_runs_on() {
    let dir = tempdir("floor");
    let base = dir.join("rec.mcap");
    // A floor no disk meets (1 EB): the first look at the free space stops the recorder.
    let config = config_with(
        &dir,
        &format!(
            "path = {:?}\nmin_free_mb = 1000000000000",
            base.display().to_string()
        ),
    );
    let (_prefix, sim, daemon, client) = holding("floor", &config);
    let before = client.wait_state(Duration::from_secs(5)).unwrap();
    // The loop goes on in Hold, missing nothing.
    let later = state_where(&client, Duration::from_secs(60), "3000 more cycles", |s| {
        s.stats.cycles > before.stats.cycles + 3000
    });
    assert_eq!(later.phase, HOLD, "reason {}", reason(later.reason));
    assert_eq!(later.stats.stale_frames, 0);
    assert_eq!(later.stats.sequence_gaps, 0);
    assert_eq!(later.stats.recorder_drops, 0, "the RT ring never filled");
    daemon.signal(libc::SIGTERM);
    let out = daemon.wait(Duration::from_secs(30));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert_eq!(
        stderr.matches("recorder stopped").count(),
        1,
        "one message: {stderr}"
    );
    assert!(stderr.contains("recording.min_free_mb"), "{stderr}");
    drop(sim);
    // What was recorded before the stop replays.
    let j = support::replay_json(&base, "the stopped recording");
    assert_eq!(j["identical"], true, "{j}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_full_disk_stops_the_recorder_once_and_the_loop_runs_on() {
    // A 1 MB tmpfs: mounting needs root (CI runs as root; elsewhere this says so and stops).
    let dir = tempdir("fulldisk");
    let mounted = std::process::Command::new("mount")
        .args([
            "-t",
            "tmpfs",
            "-o",
            "size=1m",
            "tmpfs",
            dir.to_str().unwrap(),
        ])
        .output()
        .is_ok_and(|o| o.status.success());
    if !mounted {
        eprintln!("cannot mount a tmpfs here (not root): the full-disk path is not exercised");
        std::fs::remove_dir_all(&dir).unwrap();
        return;
    }
    struct Unmount(PathBuf);
    impl Drop for Unmount {
        fn drop(&mut self) {
            let _ = std::process::Command::new("umount").arg(&self.0).status();
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
    let _unmount = Unmount(dir.clone());
    let conf_dir = tempdir("fulldisk_conf");
    let base = dir.join("rec.mcap");
    // No floor: the disk itself runs out.
    let config = config_with(
        &conf_dir,
        &format!("path = {:?}\nmin_free_mb = 0", base.display().to_string()),
    );
    let (_prefix, sim, daemon, client) = holding("fulldisk", &config);
    let before = client.wait_state(Duration::from_secs(5)).unwrap();
    let later = state_where(
        &client,
        Duration::from_secs(120),
        "10000 more cycles",
        |s| s.stats.cycles > before.stats.cycles + 10_000,
    );
    assert_eq!(later.phase, HOLD, "reason {}", reason(later.reason));
    assert_eq!(later.stats.stale_frames, 0);
    assert_eq!(later.stats.sequence_gaps, 0);
    daemon.signal(libc::SIGTERM);
    let out = daemon.wait(Duration::from_secs(30));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert_eq!(stderr.matches("recorder stopped").count(), 1, "{stderr}");
    assert!(stderr.contains("No space left on device"), "{stderr}");
    drop(sim);
    // The file holds what fitted, and that replays (up to its torn last chunk).
    let j = support::replay_json(&base, "the full disk's recording");
    assert_eq!(j["identical"], true, "{j}");
    std::fs::remove_dir_all(&conf_dir).unwrap();
}
