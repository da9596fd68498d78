//! The shipped object models: they load, and the door mirror's surface passes through the
//! paper's Example 1 and Example 3 contact points with normals within 10° of the printed ones.

use ffgrasp::ObjectModel;
use ffkin::Vec3;

fn objects_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/objects")
}

/// The sample nearest a point and its distance.
fn nearest(obj: &ObjectModel, p: &Vec3) -> (Vec3, f64) {
    obj.samples
        .iter()
        .map(|s| (s.normal, (s.point - p).norm()))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap()
}

#[test]
fn door_mirror_passes_through_the_papers_contacts() {
    let obj = ObjectModel::load(objects_dir().join("door_mirror.toml")).unwrap();
    assert_eq!(obj.mass_kg, 2.32);
    let example1 = [
        ([69.0, -21.0, 27.0], [-0.94, 0.19, 0.29]),
        ([-67.0, -21.0, 26.0], [0.95, 0.28, 0.17]),
        ([-69.0, -21.0, -33.0], [0.92, 0.16, 0.37]),
        ([59.0, -21.0, -45.0], [-0.83, 0.04, 0.55]),
    ];
    let example3: Vec<([f64; 3], [f64; 3])> = obj
        .initial
        .unwrap()
        .contacts
        .iter()
        .map(|c| (c.point.into(), c.normal.into()))
        .collect();
    for (p, n) in example1.iter().chain(&example3) {
        let p = Vec3::from(*p);
        let d = obj.distance_to_surface(&p).unwrap();
        assert!(d < 0.2, "{p:?} is {d} mm off the surface");
        let (normal, dist) = nearest(&obj, &p);
        assert!(dist < 2.0, "no sample near {p:?}");
        let angle = normal.dot(&Vec3::from(*n).normalize()).acos().to_degrees();
        assert!(angle < 10.0, "normal at {p:?} is {angle:.1}° off");
    }
    // About 150 × 100 × 90 mm (the fitted housing is taller than 90: see tools/make_objects.py).
    let (lo, hi) = obj.samples.iter().fold(
        (Vec3::repeat(f64::MAX), Vec3::repeat(f64::MIN)),
        |(lo, hi), s| (lo.inf(&s.point), hi.sup(&s.point)),
    );
    let size = hi - lo;
    println!("door mirror size {size:?}");
    assert!(
        (130.0..170.0).contains(&size.x)
            && (85.0..120.0).contains(&size.y)
            && (80.0..125.0).contains(&size.z),
        "{size:?}"
    );
    // The centre of mass is inside.
    assert!(lo.x < 0.0 && hi.x > 0.0 && lo.y < 0.0 && hi.y > 0.0 && lo.z < 0.0 && hi.z > 0.0);
}

#[test]
fn every_shipped_object_loads() {
    for entry in std::fs::read_dir(objects_dir()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let obj = ObjectModel::load(&path).unwrap_or_else(|e| panic!("{e}"));
            assert!(obj.samples.len() > 500, "{}", obj.name);
            for c in obj.initial.iter().flat_map(|i| i.contacts.iter()) {
                assert!(
                    obj.distance_to_surface(&c.point).unwrap() < 0.5,
                    "{}: contact of finger {} off the surface",
                    obj.name,
                    c.finger
                );
            }
        }
    }
}

#[test]
fn the_embedded_library_is_the_shipped_directory() {
    // Every file of config/objects is embedded, and the embedded model is the file's.
    let mut on_disk: Vec<String> = std::fs::read_dir(objects_dir())
        .unwrap()
        .filter_map(|e| {
            let p = e.unwrap().path();
            (p.extension()? == "toml").then(|| p.file_stem().unwrap().to_string_lossy().into())
        })
        .collect();
    on_disk.sort();
    let mut embedded: Vec<String> = ffgrasp::shipped_names().map(String::from).collect();
    embedded.sort();
    assert_eq!(
        on_disk, embedded,
        "config/objects and the embedded library differ"
    );
    for name in &embedded {
        let file = ObjectModel::load(objects_dir().join(format!("{name}.toml"))).unwrap();
        let shipped = ObjectModel::shipped(name).unwrap().unwrap();
        assert_eq!(file.samples, shipped.samples, "{name}");
        assert_eq!(file.initial, shipped.initial, "{name}");
        assert_eq!((file.mass_kg, file.mu), (shipped.mass_kg, shipped.mu));
    }
    // By name: a library directory first, then the shipped parts; a path as it is.
    let here = ObjectModel::resolve("door_mirror", None).unwrap();
    assert!(here.path.starts_with("<shipped>"));
    let dir = ObjectModel::resolve("door_mirror", Some(&objects_dir())).unwrap();
    assert_eq!(dir.path, objects_dir().join("door_mirror.toml"));
    let e = ObjectModel::resolve("no_such_part", Some(&objects_dir()))
        .err()
        .unwrap();
    assert!(
        e.to_string().contains("no_such_part") && e.to_string().contains("door_mirror"),
        "{e}"
    );
    let path = objects_dir().join("bracket.toml");
    assert_eq!(
        ObjectModel::resolve(path.to_str().unwrap(), None)
            .unwrap()
            .name,
        "bracket"
    );
}

#[test]
fn bad_object_files_name_the_field() {
    let dir = std::env::temp_dir().join(format!("ffgrasp-objects-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mesh = objects_dir().join("door_mirror.obj");
    let good = std::fs::read_to_string(objects_dir().join("door_mirror.toml"))
        .unwrap()
        .replace(
            "mesh = \"door_mirror.obj\"",
            &format!("mesh = {:?}", mesh.display().to_string()),
        );
    let cases = [
        (good.replace("mass_kg = 2.32", "mass_kg = -1"), "mass_kg"),
        (good.replace("mu = 2.86", "mu = 2.86\nmuu = 3"), "muu"),
        (
            good.replace(
                &format!("mesh = {:?}", mesh.display().to_string()),
                "mesh = \"missing.obj\"",
            ),
            "mesh missing.obj",
        ),
        (good.replace("finger = 3", "finger = 2"), "each finger"),
    ];
    for (text, phrase) in cases {
        let path = dir.join("bad.toml");
        std::fs::write(&path, text).unwrap();
        let err = ObjectModel::load(&path).err().expect("refused").to_string();
        assert!(err.contains(phrase), "'{phrase}' not in: {err}");
    }
    // A point cloud with normals works in place of a mesh.
    std::fs::write(
        dir.join("cloud.xyzn"),
        "# x y z nx ny nz\n10 0 0 1 0 0\n-10 0 0 -1 0 0\n0 0 10 0 0 1\n",
    )
    .unwrap();
    let text = good.replace(
        &format!("mesh = {:?}", mesh.display().to_string()),
        "points = \"cloud.xyzn\"",
    );
    std::fs::write(dir.join("cloud.toml"), text).unwrap();
    let obj = ObjectModel::load(dir.join("cloud.toml")).unwrap();
    assert_eq!(obj.samples.len(), 3);
    assert_eq!(obj.samples[0].normal, Vec3::new(-1.0, 0.0, 0.0)); // inward
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The content digest the daemon's plan cache keys on: the same for the same bytes under
/// another name and path, and for a shipped part and a copy of its files; another for a
/// changed byte of the TOML or of the mesh; an unreadable mesh is an error naming it.
#[test]
fn the_content_digest_follows_the_bytes_not_the_path() {
    let dir = std::env::temp_dir().join(format!("ffgrasp-digest-{}", std::process::id()));
    let (a, b) = (dir.join("a"), dir.join("b"));
    std::fs::create_dir_all(&a).unwrap();
    std::fs::create_dir_all(&b).unwrap();
    let shipped = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/objects");
    for d in [&a, &b] {
        for f in ["door_mirror.toml", "door_mirror.obj"] {
            std::fs::copy(shipped.join(f), d.join(f)).unwrap();
        }
    }
    std::fs::rename(b.join("door_mirror.toml"), b.join("other.toml")).unwrap();
    let digest = |spec: &str, lib: &std::path::Path| ObjectModel::content_digest(spec, Some(lib));
    let original = digest("door_mirror", &a).unwrap();
    assert_eq!(digest("other", &b).unwrap(), original);
    assert_eq!(
        ObjectModel::content_digest(a.join("door_mirror.toml").to_str().unwrap(), None).unwrap(),
        original
    );
    assert_eq!(
        ObjectModel::content_digest("door_mirror", None).unwrap(),
        original
    );
    let toml = std::fs::read_to_string(b.join("other.toml")).unwrap();
    std::fs::write(b.join("other.toml"), format!("{toml}\n# a comment\n")).unwrap();
    assert_ne!(digest("other", &b).unwrap(), original);
    let mut mesh = std::fs::read(a.join("door_mirror.obj")).unwrap();
    mesh.push(b'\n');
    std::fs::write(a.join("door_mirror.obj"), &mesh).unwrap();
    assert_ne!(digest("door_mirror", &a).unwrap(), original);
    std::fs::remove_file(a.join("door_mirror.obj")).unwrap();
    let e = digest("door_mirror", &a).unwrap_err();
    assert!(e.to_string().contains("door_mirror.obj"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}
