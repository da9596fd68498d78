//! Synthesis of the initial grasp from the surface alone: the shipped parts with their
//! `[initial]` tables removed plan as well as from the hand-written start, every part of the
//! catalogue gets a grasp (or a stated reason), a mesh no test has seen gets a valid grasp,
//! and every plan passes the independent check of `support::check_plan_independently`.

mod support;

use std::io::Write;

use ffgrasp::{ObjectModel, PlanError, Planner, PlannerSettings};
use ffkin::HandModel;
use support::{check_pads_fit, check_plan_independently};

fn config_dir(sub: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../config")
        .join(sub)
}

/// The catalogue's part files, sorted.
fn catalogue_files() -> Vec<std::path::PathBuf> {
    let mut files: Vec<_> = std::fs::read_dir(config_dir("catalogue"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
}

fn plan(hand: &HandModel, obj: &ObjectModel) -> Result<ffgrasp::Plan, PlanError> {
    Planner::new(hand, obj, PlannerSettings::default()).plan()
}

#[test]
fn the_shipped_parts_without_their_initial_tables_plan_as_well() {
    let hand = HandModel::default_hand();
    for name in ["door_mirror", "bracket", "cylinder"] {
        let obj = ObjectModel::load(config_dir("objects").join(format!("{name}.toml"))).unwrap();
        let written = plan(&hand, &obj).unwrap();
        assert!(written.synthesis.is_none());
        let mut bare =
            ObjectModel::load(config_dir("objects").join(format!("{name}.toml"))).unwrap();
        bare.initial = None;
        let synthesised = plan(&hand, &bare).unwrap();
        let report = synthesised.synthesis.as_ref().expect("a synthesised start");
        assert!(report.feasible > 0 && !report.starts.is_empty());
        check_plan_independently(&hand, &bare, &synthesised);
        println!(
            "{name}: from [initial] d_min {:.3} N, synthesised {:.3} N ({} poses, {} scored)",
            written.optimal.v, synthesised.optimal.v, report.poses, report.scored
        );
        assert!(
            synthesised.optimal.v >= 0.98 * written.optimal.v,
            "{name}: synthesised d_min {} is more than 2 % below the plan from [initial], {}",
            synthesised.optimal.v,
            written.optimal.v
        );
    }
}

#[test]
fn synthesis_is_deterministic() {
    let hand = HandModel::default_hand();
    let mut bare = ObjectModel::shipped("bracket").unwrap().unwrap();
    bare.initial = None;
    let a = plan(&hand, &bare).unwrap();
    let b = plan(&hand, &bare).unwrap();
    assert_eq!(a.optimal.v.to_bits(), b.optimal.v.to_bits());
    assert_eq!(a.evaluations, b.evaluations);
    assert_eq!(a.start, b.start);
    for i in 0..4 {
        assert_eq!(
            a.optimal.forces[i].map(f64::to_bits),
            b.optimal.forces[i].map(f64::to_bits)
        );
    }
}

#[test]
fn every_catalogue_part_gets_a_grasp_or_a_reason() {
    let hand = HandModel::default_hand();
    let files = catalogue_files();
    assert!(files.len() >= 5, "the catalogue has {} parts", files.len());
    let mut planned = 0;
    for file in &files {
        let obj = ObjectModel::load(file).unwrap_or_else(|e| panic!("{e}"));
        assert!(
            obj.initial.is_none(),
            "{}: the catalogue has no hand-written grasps",
            obj.name
        );
        match plan(&hand, &obj) {
            Ok(p) => {
                check_plan_independently(&hand, &obj, &p);
                planned += 1;
                println!("{}: d_min {:.3} N", obj.name, p.optimal.v);
            }
            Err(PlanError::NoGrasp(reason)) => {
                assert!(!reason.0.is_empty());
                println!("{}: no grasp: {reason}", obj.name);
            }
            Err(e) => panic!("{}: {e}", obj.name),
        }
    }
    // With the paper's point contacts every catalogue part gets a grasp (the shipped planner,
    // its pads fitted, refuses the clip and the L bracket: README.md's table).
    assert_eq!(planned, files.len(), "catalogue parts with a grasp");
}

/// The planner with the pad-fit check on ([`ffgrasp::pad_fit`], 3 mm).
fn pad_fit_settings() -> PlannerSettings {
    PlannerSettings {
        pad_fit: Some(ffgrasp::PadFitSettings::default()),
        ..PlannerSettings::default()
    }
}

#[test]
fn with_the_pad_fit_check_every_catalogue_part_but_the_l_bracket_and_the_clip_gets_pads_that_fit() {
    let hand = HandModel::default_hand();
    let files = catalogue_files();
    let fit = ffgrasp::PadFitSettings::default();
    for file in &files {
        let obj = ObjectModel::load(file).unwrap_or_else(|e| panic!("{e}"));
        let result = Planner::new(&hand, &obj, pad_fit_settings()).plan();
        match obj.name.as_str() {
            "l_bracket" => {
                // Its legs are 6 mm plates: the four pads meet it together only on their edges.
                let err = result.unwrap_err();
                assert!(err.to_string().contains("pad does not fit"), "{err}");
                continue;
            }
            "clip" => {
                // Four pads meet it together only with two of them on its 14 mm ring, which
                // turns 35° under the pad's core.
                let err = result.unwrap_err().to_string();
                assert!(err.contains("too curved for a flat pad"), "{err}");
                continue;
            }
            _ => {}
        }
        let p = result.unwrap_or_else(|e| panic!("{}: {e}", obj.name));
        check_plan_independently(&hand, &obj, &p);
        check_pads_fit(&hand, &obj, &p, &fit);
    }
    // Without the turn bound the clip is planned, with two pads on the ring's flanks.
    let clip = ObjectModel::load(config_dir("catalogue").join("clip.toml")).unwrap();
    let flat_only = PlannerSettings {
        pad_fit: Some(ffgrasp::PadFitSettings {
            max_turn_deg: 90.0,
            ..fit
        }),
        ..PlannerSettings::default()
    };
    let p = Planner::new(&hand, &clip, flat_only).plan().unwrap();
    check_plan_independently(&hand, &clip, &p);
    // The foot is a box: a contact whose normal is 20° off every axis of the part is on the
    // ring.
    let on_ring = p.optimal.config.contacts.iter().filter(|c| {
        let n = c.normal.normalize();
        n.iter().all(|x| x.abs() < 20f64.to_radians().cos())
    });
    assert!(
        on_ring.count() >= 1,
        "the clip's flatness-only plan keeps off its ring"
    );
    // The paper's point contacts put some pad of the door handle where it does not fit (its
    // fourth pad at the grip's end): the check is what moves it.
    let handle = ObjectModel::load(config_dir("catalogue").join("door_handle.toml")).unwrap();
    let p = plan(&hand, &handle).unwrap();
    let unfit = std::panic::catch_unwind(|| check_pads_fit(&hand, &handle, &p, &fit));
    assert!(
        unfit.is_err(),
        "the door handle's point-contact plan fits its pads"
    );
}

#[test]
fn the_l_bracket_is_refused_because_the_pads_do_not_fit_it() {
    let hand = HandModel::default_hand();
    let obj = ObjectModel::load(config_dir("catalogue").join("l_bracket.toml")).unwrap();
    let err = Planner::new(&hand, &obj, pad_fit_settings())
        .plan()
        .unwrap_err();
    assert!(matches!(err, PlanError::NoGrasp(_)), "{err:?}");
    assert!(err.to_string().contains("pad does not fit"), "{err}");
    // With the paper's point contacts (the default) it is planned, and then fails in the loop.
    let p = plan(&hand, &obj).unwrap();
    assert!(p.optimal.v > 0.0);
}

#[test]
fn a_bar_narrower_than_the_pads_gets_no_grasp_and_says_why() {
    // Faces 7.5 mm wide: no pad fits any of them (the check's cells span 8 mm across).
    let obj = hex_part("thin_bar", 13.0, 150.0, [0.0, 0.0, 0.0], 0.05);
    let hand = HandModel::default_hand();
    let err = Planner::new(&hand, &obj, pad_fit_settings())
        .plan()
        .unwrap_err();
    assert!(matches!(err, PlanError::NoGrasp(_)), "{err:?}");
    assert!(err.to_string().contains("pad does not fit"), "{err}");
    // Without the check the reason is the reach alone, and names no pad.
    if let Err(e) = plan(&hand, &obj) {
        assert!(!e.to_string().contains("pad does not fit"), "{e}");
    }
}

/// A binary STL of a triangle list (mm).
fn write_stl(path: &std::path::Path, tris: &[[[f32; 3]; 3]]) {
    let mut f = std::fs::File::create(path).unwrap();
    f.write_all(&[0u8; 80]).unwrap();
    f.write_all(&(tris.len() as u32).to_le_bytes()).unwrap();
    for t in tris {
        f.write_all(&[0u8; 12]).unwrap();
        for v in t {
            for x in v {
                f.write_all(&x.to_le_bytes()).unwrap();
            }
        }
        f.write_all(&[0u8; 2]).unwrap();
    }
}

/// A hexagonal prism (across flats `width`, `length` long along Z, off-centre in its own
/// coordinates): a shape none of the shipped or catalogue parts has.
fn hex_prism(width: f32, length: f32, offset: [f32; 3]) -> Vec<[[f32; 3]; 3]> {
    let r = width / 3f32.sqrt();
    let ring: Vec<[f32; 2]> = (0..6)
        .map(|k| {
            let a = std::f32::consts::PI / 3.0 * k as f32;
            [r * a.cos(), r * a.sin()]
        })
        .collect();
    let p = |xy: [f32; 2], z: f32| [xy[0] + offset[0], xy[1] + offset[1], z + offset[2]];
    let (lo, hi) = (-length / 2.0, length / 2.0);
    let mut tris = Vec::new();
    for k in 0..6 {
        let (a, b) = (ring[k], ring[(k + 1) % 6]);
        tris.push([p(a, lo), p(b, lo), p(b, hi)]);
        tris.push([p(a, lo), p(b, hi), p(a, hi)]);
        tris.push([p([0.0, 0.0], hi), p(a, hi), p(b, hi)]);
        tris.push([p([0.0, 0.0], lo), p(b, lo), p(a, lo)]);
    }
    tris
}

/// A part from a [`hex_prism`] mesh alone (μ 0.9, the centre of mass its centroid), the
/// mesh written to a scratch directory named by `tag` and removed again.
fn hex_part(tag: &str, width: f32, length: f32, offset: [f32; 3], mass_kg: f64) -> ObjectModel {
    let dir = std::env::temp_dir().join(format!("ffgrasp-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{tag}.stl"));
    write_stl(&path, &hex_prism(width, length, offset));
    let obj = ObjectModel::from_mesh(&path, mass_kg, None, 0.9);
    std::fs::remove_dir_all(&dir).unwrap();
    obj.unwrap()
}

#[test]
fn a_mesh_never_seen_gets_a_valid_grasp() {
    let obj = hex_part("hex_bar", 60.0, 130.0, [40.0, -25.0, 10.0], 0.8);
    assert!(obj.initial.is_none());
    let hand = HandModel::default_hand();
    let p = plan(&hand, &obj).unwrap();
    check_plan_independently(&hand, &obj, &p);
    assert!(p.optimal.v > 0.0);
}

#[test]
fn a_part_no_hand_can_hold_gets_a_reason() {
    let obj = hex_part("beam", 600.0, 900.0, [0.0, 0.0, 0.0], 5.0);
    let err = plan(&HandModel::default_hand(), &obj).unwrap_err();
    assert!(matches!(err, PlanError::NoGrasp(_)), "{err:?}");
    assert!(err.to_string().contains("no grasp"), "{err}");
}

#[test]
fn the_door_mirror_s_finger_0_contact_moves_off_its_ridge_to_where_the_pad_fits() {
    let hand = HandModel::default_hand();
    let obj = ObjectModel::load(config_dir("objects").join("door_mirror.toml")).unwrap();
    let fit = ffgrasp::PadFitSettings::default();
    // The hand-written finger-0 contact is 2 mm from a ridge: the start does not fit.
    let written = plan(&hand, &obj).unwrap();
    assert_eq!(
        written.initial.config.contacts[0].point,
        written.start.contacts[0].point
    );
    let mut planner = Planner::new(&hand, &obj, pad_fit_settings());
    let p = planner.plan().unwrap();
    // The start's contact 0 moved before the optimisation, and every pad of the plan fits.
    assert_ne!(
        p.initial.config.contacts[0].point,
        p.start.contacts[0].point
    );
    check_plan_independently(&hand, &obj, &p);
    check_pads_fit(&hand, &obj, &p, &fit);
    let unfit = std::panic::catch_unwind(|| check_pads_fit(&hand, &obj, &written, &fit));
    assert!(
        unfit.is_err(),
        "the point-contact plan of the door mirror fits its pads"
    );
}
