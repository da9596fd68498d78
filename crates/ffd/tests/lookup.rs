//! How an installed `ffd` finds its files, from `/` (nothing relative to a checkout):
//! `--help` prints the lookup order; `$FFHAND_CONFIG` names the configuration when `--config`
//! is not given; `$FFHAND_OBJECTS` is searched for a part's name before the built-in parts.

mod support;

use std::process::Command;

use ffipc::PlanRequest;
use support::{FFD, Proc, connect, shipped, tempdir, unique};

#[test]
fn serve_help_prints_the_lookup_order() {
    let out = Command::new(FFD)
        .current_dir("/")
        .args(["serve", "--help"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    for needle in [
        "$FFHAND_CONFIG",
        "/etc/ffhand/ffd.toml",
        "$FFHAND_OBJECTS",
        "/etc/ffhand/objects",
        "built into",
    ] {
        assert!(text.contains(needle), "{needle} not in: {text}");
    }
}

#[test]
fn ffhand_config_names_the_configuration_without_the_flag() {
    let dir = tempdir("envcfg");
    let bad = dir.join("site.toml");
    std::fs::write(&bad, "[bus]\ntimeout = 1\n").unwrap();
    let out = Command::new(FFD)
        .current_dir("/")
        .env("FFHAND_CONFIG", &bad)
        .args(["serve", "--prefix", &unique("envcfg")])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains(bad.to_str().unwrap()) && err.contains("timeout"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_site_part_in_ffhand_objects_plans_by_name_from_anywhere() {
    // A site's own part: the door mirror's file and mesh under another name.
    let dir = tempdir("envobj");
    let text = std::fs::read_to_string(shipped("config/objects/door_mirror.toml")).unwrap();
    std::fs::write(dir.join("site_mirror.toml"), text).unwrap();
    std::fs::copy(
        shipped("config/objects/door_mirror.obj"),
        dir.join("door_mirror.obj"),
    )
    .unwrap();
    let prefix = unique("envobj");
    let _sim = support::lockstep_sim(&prefix);
    let _daemon = {
        let mut c = Command::new(FFD);
        c.current_dir("/")
            .env("FFHAND_OBJECTS", &dir)
            .env_remove("FFHAND_CONFIG")
            .args([
                "serve",
                "--config",
                shipped("config/ffd.toml").to_str().unwrap(),
                "--prefix",
                &prefix,
            ])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null());
        support::Proc::from_child(c.spawn().unwrap())
    };
    let client = connect(&prefix, 3);
    let plan = client
        .plan(&PlanRequest::named("site_mirror").unwrap())
        .unwrap();
    assert!(plan.d_min > 13.0, "{}", plan.d_min);
    // The built-in parts are still there; an unknown name names where it looked.
    assert!(client.plan(&PlanRequest::named("bracket").unwrap()).is_ok());
    let e = client
        .plan(&PlanRequest::named("no_such_part").unwrap())
        .unwrap_err()
        .to_string();
    assert!(e.contains(dir.to_str().unwrap()), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn from_root_with_the_defaults_the_daemon_plans_a_built_in_part_and_ffd_plan_takes_a_name() {
    let prefix = unique("rootdefaults");
    let _sim = support::lockstep_sim(&prefix);
    let _daemon = {
        let mut c = Command::new(FFD);
        c.current_dir("/")
            .env_remove("FFHAND_CONFIG")
            .env_remove("FFHAND_OBJECTS")
            .args(["serve", "--prefix", &prefix])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null());
        Proc::from_child(c.spawn().unwrap())
    };
    drop(connect(&prefix, 4)); // the daemon is up
    let j = support::success_json(
        &support::ffd_from_root(&["client", "--prefix", &prefix, "plan", "door_mirror"]),
        "ffd client plan door_mirror",
    );
    assert!(j["plan_id"].as_u64().unwrap() > 0, "{j}");
    assert!(j["d_min"].as_f64().unwrap() > 13.0, "{j}");
    let j = support::success_json(
        &support::ffd_from_root(&["plan", "--object", "door_mirror", "--json"]),
        "ffd plan --object door_mirror",
    );
    assert!(j["optimal"]["d_min"].as_f64().unwrap() > 13.0, "{j}");
}
