//! Fuzz campaigns (proptest) for the loaders of files a user hands the system: the hand's
//! URDF, an object model (its TOML and its OBJ mesh) and the simulator's configuration, each
//! mutated from the shipped file. Every input is either accepted or refused with the loader's
//! typed error and a message; none panics. Short campaigns here (CI); a long one:
//! `FFHAND_FUZZ_CASES=20000 cargo test --release --test fuzz_loaders` (results in
//! BENCHMARKS.md, "Fuzz campaigns").

#[path = "fuzz/mutate.rs"]
mod mutate;

use std::path::{Path, PathBuf};

use proptest::prelude::*;

fn root(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ffhand_fuzz_{tag}_{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(mutate::cases(300)))]

    #[test]
    fn a_mutated_urdf_loads_or_is_refused_with_a_model_error(edits in mutate::edits()) {
        let urdf = std::fs::read(root("config/hand.urdf")).unwrap();
        let text = String::from_utf8_lossy(&mutate::apply(&urdf, &edits)).into_owned();
        if let Err(e) = ffkin::HandModel::from_urdf_str(&text) {
            prop_assert!(!e.to_string().is_empty());
        }
    }

    #[test]
    fn a_mutated_object_model_or_mesh_loads_or_is_refused_with_an_object_error(
        toml_edits in mutate::edits(),
        mesh_edits in mutate::edits(),
        which in 0..3u8,
    ) {
        let dir = scratch("object");
        let toml = std::fs::read(root("config/objects/door_mirror.toml")).unwrap();
        let mesh = std::fs::read(root("config/objects/door_mirror.obj")).unwrap();
        // The TOML, the mesh, or both.
        let (t, m) = match which {
            0 => (mutate::apply(&toml, &toml_edits), mesh),
            1 => (toml, mutate::apply(&mesh, &mesh_edits)),
            _ => (mutate::apply(&toml, &toml_edits), mutate::apply(&mesh, &mesh_edits)),
        };
        std::fs::write(dir.join("part.toml"), &t).unwrap();
        std::fs::write(dir.join("door_mirror.obj"), &m).unwrap();
        if let Err(e) = ffgrasp::ObjectModel::load(dir.join("part.toml")) {
            prop_assert!(e.to_string().contains("part.toml"), "{e}");
        }
    }

    #[test]
    fn a_mutated_simulator_configuration_loads_or_is_refused_with_a_config_error(
        edits in mutate::edits(),
    ) {
        let dir = scratch("simcfg");
        let text = std::fs::read(root("config/ffsim.toml")).unwrap();
        let path = dir.join("ffsim.toml");
        std::fs::write(&path, mutate::apply(&text, &edits)).unwrap();
        if let Err(e) = ffsim::config::SimConfig::load(&path) {
            prop_assert!(e.to_string().contains("ffsim.toml"), "{e}");
        }
    }
}
