//! The hand's visual and collision geometry in `config/hand.urdf`: a shape on every link, the
//! urethane pad as a box whose outer face is the pad plane of eq. (1)–(2), read by ffkin as the
//! one source of the pad's size, and ignored by the closed forms. The references are urdf-rs's
//! own parse and the generic chain of URDF transforms (`support`), not ffkin.

mod support;

use ffkin::{DEFAULT_URDF, FingerJoints, HandModel, Joint, ModelError, PadBox};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use proptest::prelude::*;
use support::{edit_link, finger_chain, link_poses};

const MM: f64 = 1000.0;

fn robot() -> urdf_rs::Robot {
    urdf_rs::read_from_string(DEFAULT_URDF).unwrap()
}

/// The pose of a `<collision>` in its link's frame (mm).
fn collision_origin(c: &urdf_rs::Collision) -> Isometry3<f64> {
    let [x, y, z] = c.origin.xyz.0;
    let [r, p, yaw] = c.origin.rpy.0;
    Isometry3::from_parts(
        Translation3::new(x * MM, y * MM, z * MM),
        UnitQuaternion::from_euler_angles(r, p, yaw),
    )
}

fn pad_collision(robot: &urdf_rs::Robot, finger: usize) -> urdf_rs::Collision {
    let name = format!("finger{finger}_pad");
    let link = robot.links.iter().find(|l| l.name == name).unwrap();
    link.collision
        .iter()
        .find(|c| c.name.as_deref() == Some(format!("{name}_box").as_str()))
        .cloned()
        .unwrap_or_else(|| panic!("{name} has no collision {name}_box"))
}

fn box_size_mm(c: &urdf_rs::Collision) -> Vector3<f64> {
    match &c.geometry {
        urdf_rs::Geometry::Box { size } => Vector3::from(size.0) * MM,
        g => panic!("not a box: {g:?}"),
    }
}

#[test]
fn every_link_has_a_visual_and_a_collision_shape() {
    let robot = robot();
    assert_eq!(
        robot.links.len(),
        1 + 4 + 4 * 4 + 2,
        "hand, 4 bases, links 2-5, links 1 of 0/1"
    );
    for l in &robot.links {
        assert!(!l.visual.is_empty(), "{} has no <visual>", l.name);
        assert!(!l.collision.is_empty(), "{} has no <collision>", l.name);
    }
}

#[test]
fn ffkin_reads_the_pad_box_of_every_finger() {
    let hand = HandModel::default_hand();
    let robot = robot();
    for i in 0..4 {
        let size = box_size_mm(&pad_collision(&robot, i));
        let pad = hand.finger(i).pad.expect("the shipped pads");
        assert_eq!(pad.half_size_mm, [size.x / 2.0, size.y / 2.0]);
        assert_eq!(pad.thickness_mm, size.z);
        assert!(
            (pad.half_size_mm[0] - 10.0).abs() < 1e-12 && (pad.half_size_mm[1] - 6.0).abs() < 1e-12
        );
    }
}

#[test]
fn the_closed_forms_ignore_the_geometry() {
    // Remove every <visual>…</visual> and <collision …>…</collision> block (after the header
    // comment, which names them).
    let body = DEFAULT_URDF.find("<robot ").unwrap();
    let mut stripped = DEFAULT_URDF[..body].to_string();
    let mut rest = &DEFAULT_URDF[body..];
    while let Some(start) = ["<visual>", "<collision"]
        .iter()
        .filter_map(|t| rest.find(t))
        .min()
    {
        let close = if rest[start..].starts_with("<visual>") {
            "</visual>"
        } else {
            "</collision>"
        };
        let end = start + rest[start..].find(close).unwrap() + close.len();
        stripped.push_str(&rest[..start]);
        rest = &rest[end..];
    }
    stripped.push_str(rest);
    assert!(!stripped[body..].contains("<collision") && !stripped[body..].contains("<visual>"));
    let bare = HandModel::from_urdf_str(&stripped).unwrap();
    let shipped = HandModel::default_hand();
    for i in 0..4 {
        assert_eq!(bare.finger(i).pad, None);
        let mut f = shipped.finger(i).clone();
        f.pad = None;
        f.collisions.clear();
        assert_eq!(&f, bare.finger(i), "finger {i} changed with the geometry");
    }
}

fn joints_in_range(hand: &HandModel, finger: usize, unit: [f64; 5]) -> FingerJoints {
    let f = hand.finger(finger);
    let mut q = [0.0; 5];
    for (k, joint) in Joint::ALL.into_iter().enumerate() {
        let l = f.limits.get(joint);
        q[k] = l.lower + unit[k] * (l.upper - l.lower);
    }
    FingerJoints::from_array(q)
}

/// The URDF link of a chain link of finger `i`.
fn chain_link_name(i: usize, link: ffkin::ChainLink) -> String {
    use ffkin::ChainLink::*;
    match link {
        Base => format!("finger{i}_base"),
        Link1 => format!("finger{i}_link1"),
        Link2 => format!("finger{i}_link2"),
        Link3 => format!("finger{i}_link3"),
        Link4 => format!("finger{i}_link4"),
        Pad => format!("finger{i}_pad"),
    }
}

#[test]
fn ffkin_reads_every_collision_shape_but_the_pad_box() {
    let hand = HandModel::default_hand();
    let robot = robot();
    let count = |name: &str| {
        let l = robot.links.iter().find(|l| l.name == name).unwrap();
        l.collision
            .iter()
            .filter(|c| c.name.as_deref() != Some(format!("{name}_box").as_str()))
            .count()
    };
    for i in 0..4 {
        let chain = finger_chain(&robot, i);
        let links: Vec<String> = std::iter::once(format!("finger{i}_base"))
            .chain(chain.iter().map(|j| j.child.clone()))
            .filter(|n| n.starts_with(&format!("finger{i}_")))
            .collect::<std::collections::BTreeSet<_>>()
            .into_iter()
            .collect();
        let expected: usize = links.iter().map(|l| count(l)).sum();
        assert_eq!(hand.finger(i).collisions.len(), expected, "finger {i}");
    }
    assert_eq!(hand.palm().len(), count("hand"));
    // A mesh collision is refused with the link's name: the approach check has no shape for it.
    let urdf = edit_link(DEFAULT_URDF, "finger2_link3", |l| {
        l.replacen(
            "<geometry><box size=\"0.044 0.0815 0.03\"/></geometry>\n    </collision>",
            "<geometry><mesh filename=\"proximal.stl\"/></geometry>\n    </collision>",
            1,
        )
    });
    assert_ne!(urdf, DEFAULT_URDF);
    let e = HandModel::from_urdf_str(&urdf).unwrap_err();
    assert!(
        matches!(e, ModelError::BadCollision { .. }) && e.to_string().contains("finger2_link3"),
        "{e}"
    );
}

proptest! {
    /// At any joint values every collision shape ffkin reads sits where the generic chain of
    /// URDF transforms and the collision's own origin put it.
    #[test]
    fn the_link_shapes_sit_where_the_urdf_chain_puts_them(
        finger in 0usize..4,
        unit in [0.0..=1.0f64, 0.0..=1.0, 0.0..=1.0, 0.0..=1.0, 0.0..=1.0],
    ) {
        let hand = HandModel::default_hand();
        let robot = robot();
        let chain = finger_chain(&robot, finger);
        let q = joints_in_range(&hand, finger, unit);
        let chain_poses = link_poses(&chain, q.to_array());
        let f = hand.finger(finger);
        let ours = f.link_poses(&q);
        for (link, c) in &f.collisions {
            let name = chain_link_name(finger, *link);
            let link_pose = chain_poses
                .iter()
                .find(|(n, _)| *n == name)
                .map(|(_, p)| *p)
                .unwrap_or_else(|| support::base_pose(&chain, finger));
            let urdf_link = robot.links.iter().find(|l| l.name == name).unwrap();
            let urdf_c = urdf_link
                .collision
                .iter()
                .find(|u| u.name.as_deref() == Some(c.name.as_str()))
                .unwrap();
            let expected = link_pose * collision_origin(urdf_c);
            let got = f.base_in_hand * ours[link.index()] * c.origin;
            prop_assert!(
                (expected.translation.vector - got.translation.vector).norm() < 1e-9,
                "{}: {:?} vs {:?}", c.name, expected.translation, got.translation
            );
            prop_assert!(expected.rotation.angle_to(&got.rotation) < 1e-9, "{}", c.name);
        }
    }

    /// At any joint values the centre of the pad box's outer face is the contact point of
    /// eq. (1) and its outward normal is Z5 (eq. 2), through the generic chain of URDF
    /// transforms and the collision's own origin.
    #[test]
    fn the_pad_face_is_the_contact_point_and_normal_of_eq_1(
        finger in 0usize..4,
        unit in [0.0..=1.0f64, 0.0..=1.0, 0.0..=1.0, 0.0..=1.0, 0.0..=1.0],
    ) {
        let hand = HandModel::default_hand();
        let robot = robot();
        let chain = finger_chain(&robot, finger);
        let q = joints_in_range(&hand, finger, unit);
        let pad_link = link_poses(&chain, q.to_array()).last().unwrap().1;
        let c = pad_collision(&robot, finger);
        let box_in_hand = pad_link * collision_origin(&c);
        let half_z = box_size_mm(&c).z / 2.0;
        let face_centre = box_in_hand * Point3::new(0.0, 0.0, half_z);
        let face_normal = box_in_hand.rotation * Vector3::z();
        let f = hand.finger(finger);
        let pad = f.fk(&q);
        let p_hand = f.point_to_hand(&pad.p);
        let z5_hand = f.vector_to_hand(&pad.z5);
        prop_assert!((face_centre.coords - p_hand).norm() < 1e-9, "{face_centre} vs {p_hand}");
        prop_assert!((face_normal - z5_hand).norm() < 1e-12);
    }
}

/// Only the pad can touch a part in front of it: the distal link's collision shape lies at
/// least 5 mm behind the pad plane (Z5 < −5 mm) and ends behind the pad's back edge, over the
/// whole travel of q5.
#[test]
fn the_distal_link_stays_behind_the_pad_plane() {
    let robot = robot();
    let hand = HandModel::default_hand();
    for finger in 0..4 {
        let chain = finger_chain(&robot, finger);
        let l5 = hand.finger(finger).limits.get(Joint::Q5);
        for q5 in [l5.lower, l5.upper] {
            let poses = link_poses(&chain, [0.0, 0.3, 0.2, 0.4, q5]);
            let pose = |name: String| poses.iter().find(|(n, _)| *n == name).unwrap().1;
            let pad = pose(format!("finger{finger}_pad"));
            let distal = pose(format!("finger{finger}_link4"));
            let link = robot
                .links
                .iter()
                .find(|l| l.name == format!("finger{finger}_link4"))
                .unwrap();
            for c in &link.collision {
                let s = box_size_mm(c) / 2.0;
                for corner in 0..8 {
                    let sign = |b: usize| if corner & (1 << b) == 0 { -1.0 } else { 1.0 };
                    let p = Point3::new(sign(0) * s.x, sign(1) * s.y, sign(2) * s.z);
                    let in_pad = pad.inverse() * distal * collision_origin(c) * p;
                    assert!(
                        in_pad.z <= -5.0 + 1e-9,
                        "finger {finger} q5 = {q5}: a corner of link 4 is {:.3} mm off the pad plane",
                        in_pad.z
                    );
                    // And it ends short of the pad's back edge even with the pad retracted, so
                    // that a finger tilted against a part (eq. 2) meets it with the pad alone.
                    let back_edge = -hand.finger(finger).pad.unwrap().half_size_mm[0];
                    assert!(
                        in_pad.x <= back_edge,
                        "finger {finger} q5 = {q5}: link 4 reaches {:.3} mm along X5 beside the pad",
                        in_pad.x
                    );
                }
            }
        }
    }
}

fn refuse_pad(edit: impl FnOnce(&str) -> String) -> ModelError {
    let urdf = edit_link(DEFAULT_URDF, "finger2_pad", edit);
    HandModel::from_urdf_str(&urdf).expect_err("the pad box must be refused")
}

const PAD_BLOCK: &str = r#"<collision name="finger2_pad_box">
      <origin xyz="0 0 -0.0025" rpy="0 0 0"/>
      <geometry><box size="0.02 0.012 0.005"/></geometry>"#;

#[test]
fn a_pad_box_off_the_pad_plane_rotated_or_not_a_box_is_refused() {
    assert_eq!(
        DEFAULT_URDF.matches(PAD_BLOCK).count(),
        1,
        "the test edits the shipped block"
    );
    let off = refuse_pad(|l| l.replace(PAD_BLOCK, &PAD_BLOCK.replace("-0.0025", "-0.003")));
    assert!(matches!(off, ModelError::BadPad { .. }), "{off}");
    let msg = off.to_string();
    assert!(
        msg.contains("finger2_pad") && msg.contains("pad plane"),
        "{msg}"
    );

    let rotated = refuse_pad(|l| {
        l.replace(
            PAD_BLOCK,
            &PAD_BLOCK.replace("rpy=\"0 0 0\"", "rpy=\"0 0 0.1\""),
        )
    });
    assert!(rotated.to_string().contains("rotated"), "{rotated}");

    let cylinder = refuse_pad(|l| {
        l.replace(
            PAD_BLOCK,
            &PAD_BLOCK.replace(
                r#"<box size="0.02 0.012 0.005"/>"#,
                r#"<cylinder radius="0.01" length="0.005"/>"#,
            ),
        )
    });
    assert!(cylinder.to_string().contains("<box>"), "{cylinder}");

    let flat = refuse_pad(|l| {
        l.replace(
            PAD_BLOCK,
            &PAD_BLOCK.replace("0.02 0.012 0.005", "0.02 0 0.005"),
        )
    });
    assert!(flat.to_string().contains("positive"), "{flat}");
}

#[test]
fn a_hand_without_pad_boxes_still_loads() {
    let urdf = edit_link(DEFAULT_URDF, "finger1_pad", |l| {
        l.replace("finger1_pad_box", "finger1_shell")
    });
    let hand = HandModel::from_urdf_str(&urdf).unwrap();
    assert_eq!(hand.finger(1).pad, None);
    assert_eq!(
        hand.finger(0).pad,
        Some(PadBox {
            half_size_mm: [10.0, 6.0],
            thickness_mm: 5.0
        })
    );
}
