//! A URDF that the closed form cannot serve is refused with an error that names the joint or
//! link and says what is wrong. Each case edits the shipped `config/hand.urdf`.

mod support;

use ffkin::{DEFAULT_URDF, HandModel, ModelError};
use support::{edit_joint, edit_link};

fn refuse(urdf: &str) -> ModelError {
    HandModel::from_urdf_str(urdf).expect_err("the URDF must be refused")
}

fn assert_names(err: &ModelError, name: &str, phrase: &str) {
    let msg = err.to_string();
    assert!(msg.contains(name), "message does not name {name}: {msg}");
    assert!(
        msg.contains(phrase),
        "message does not say '{phrase}': {msg}"
    );
}

#[test]
fn the_shipped_urdf_loads() {
    let hand = HandModel::from_urdf_str(DEFAULT_URDF).unwrap();
    assert_eq!(hand.name, "ffhand_four_fingered_hand");
    let from_file =
        HandModel::from_urdf_file(concat!(env!("CARGO_MANIFEST_DIR"), "/config/hand.urdf"))
            .unwrap();
    assert_eq!(hand, from_file);
}

#[test]
fn missing_limit_is_refused() {
    // urdf-rs accepts a revolute joint without <limit> and sets every limit to 0.
    let urdf = edit_joint(DEFAULT_URDF, "finger0_q2", |j| {
        let start = j.find("<limit").unwrap();
        let end = start + j[start..].find("/>").unwrap() + 2;
        format!("{}{}", &j[..start], &j[end..])
    });
    let err = refuse(&urdf);
    assert!(matches!(err, ModelError::BadLimit { .. }));
    assert_names(&err, "finger0_q2", "no <limit>");
}

#[test]
fn limit_without_bounds_in_urdf_1_2_is_refused() {
    // URDF 1.2 reads omitted bounds as ±∞.
    let urdf = DEFAULT_URDF.replacen("<robot name=", "<robot version=\"1.2\" name=", 1);
    let urdf = edit_joint(&urdf, "finger3_q4", |j| {
        j.replace(
            "lower=\"-1.6406094968746698\" upper=\"2.426007660272118\" ",
            "",
        )
        .replace(
            "lower=\"-2.426007660272118\" upper=\"1.6406094968746698\" ",
            "",
        )
    });
    let err = refuse(&urdf);
    assert_names(&err, "finger3_q4", "finite");
}

#[test]
fn inverted_or_zero_effort_limits_are_refused() {
    let urdf = edit_joint(DEFAULT_URDF, "finger1_q3", |j| {
        j.replace("effort=\"11.2\"", "effort=\"0\"")
    });
    assert_names(&refuse(&urdf), "finger1_q3", "effort");
    let urdf = edit_joint(DEFAULT_URDF, "finger2_q5", |j| {
        j.replace(
            "lower=\"-0.054\" upper=\"0.0\"",
            "lower=\"0.0\" upper=\"-0.054\"",
        )
    });
    assert_names(&refuse(&urdf), "finger2_q5", "not below");
}

#[test]
fn wrong_joint_type_is_refused() {
    let urdf = edit_joint(DEFAULT_URDF, "finger1_q3", |j| {
        j.replace("type=\"revolute\"", "type=\"continuous\"")
    });
    let err = refuse(&urdf);
    assert!(matches!(err, ModelError::WrongJointType { .. }));
    assert_names(&err, "finger1_q3", "continuous");
    let urdf = edit_joint(DEFAULT_URDF, "finger0_q5", |j| {
        j.replace("type=\"prismatic\"", "type=\"revolute\"")
    });
    assert_names(&refuse(&urdf), "finger0_q5", "needs prismatic");
}

#[test]
fn moved_axis_is_refused() {
    let urdf = edit_joint(DEFAULT_URDF, "finger2_q4", |j| {
        j.replace("<axis xyz=\"0 0 -1\"/>", "<axis xyz=\"0 0.1 -1\"/>")
    });
    let err = refuse(&urdf);
    assert!(matches!(err, ModelError::WrongAxis { .. }));
    assert_names(&err, "finger2_q4", "axis");
    // A flipped axis is a different joint sign convention: refused too.
    let urdf = edit_joint(DEFAULT_URDF, "finger0_q2", |j| {
        j.replace("<axis xyz=\"0 -1 0\"/>", "<axis xyz=\"0 1 0\"/>")
    });
    assert_names(&refuse(&urdf), "finger0_q2", "axis");
}

#[test]
fn missing_inertial_is_refused() {
    // urdf-rs reads a link without <inertial> as mass 0.
    let urdf = edit_link(DEFAULT_URDF, "finger3_link3", |l| {
        let start = l.find("<inertial>").unwrap();
        let end = l.find("</inertial>").unwrap() + "</inertial>".len();
        format!("{}{}", &l[..start], &l[end..])
    });
    let err = refuse(&urdf);
    assert!(matches!(err, ModelError::BadInertial { .. }));
    assert_names(&err, "finger3_link3", "no <inertial>");
}

#[test]
fn offsets_that_eq_1_has_no_term_for_are_refused() {
    let urdf = edit_joint(DEFAULT_URDF, "finger0_q3", |j| {
        j.replace("<origin xyz=\"0 0 0\"", "<origin xyz=\"0 0.005 0\"")
    });
    let err = refuse(&urdf);
    assert!(matches!(err, ModelError::UnexpectedOrigin { .. }));
    assert_names(&err, "finger0_q3", "origin y offset");
    let urdf = edit_joint(DEFAULT_URDF, "finger1_q4", |j| {
        j.replace("rpy=\"0 0 0\"", "rpy=\"0.1 0 0\"")
    });
    assert_names(&refuse(&urdf), "finger1_q4", "rpy");
    let urdf = edit_joint(DEFAULT_URDF, "finger2_q2", |j| {
        j.replace("xyz=\"0 0.062 0\"", "xyz=\"0.01 0.062 0\"")
    });
    assert_names(&refuse(&urdf), "finger2_q2", "origin x offset");
}

#[test]
fn a_pad_rotation_of_neither_type_is_refused() {
    let urdf = edit_joint(DEFAULT_URDF, "finger0_q5", |j| {
        j.replace(
            "rpy=\"-1.5707963267948966 0 1.5707963267948966\"",
            "rpy=\"0 0 1.5707963267948966\"",
        )
    });
    let err = refuse(&urdf);
    assert_names(&err, "finger0_q5", "neither pad rotation");
}

#[test]
fn missing_or_misnamed_parts_are_refused() {
    let urdf = edit_joint(DEFAULT_URDF, "finger2_q5", |j| {
        j.replace("finger2_q5", "finger2_tip")
    });
    let err = refuse(&urdf);
    assert!(matches!(err, ModelError::MissingJoint { .. }));
    assert_names(&err, "finger2_q5", "missing");
    let urdf = DEFAULT_URDF.replace("finger3_pad", "finger3_tip");
    assert_names(&refuse(&urdf), "finger3_q5", "finger3_pad");
    let urdf = DEFAULT_URDF
        .replace("<link name=\"hand\">", "<link name=\"palm\">")
        .replace("<parent link=\"hand\"/>", "<parent link=\"palm\"/>");
    assert_names(&refuse(&urdf), "hand", "missing");
}

#[test]
fn an_extra_joint_on_a_moving_link_is_refused() {
    let extra = r#"
  <link name="finger1_sensor"><inertial><mass value="0.01"/><inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial></link>
  <joint name="finger1_sensor_mount" type="fixed">
    <parent link="finger1_link3"/>
    <child link="finger1_sensor"/>
  </joint>
</robot>"#;
    let urdf = DEFAULT_URDF.replace("</robot>", extra);
    let err = refuse(&urdf);
    assert!(matches!(err, ModelError::UnexpectedChild { .. }));
    assert_names(&err, "finger1_link3", "finger1_sensor_mount");
}

#[test]
fn a_base_not_fixed_to_the_hand_is_refused() {
    let urdf = edit_joint(DEFAULT_URDF, "finger2_mount", |j| {
        j.replace("type=\"fixed\"", "type=\"revolute\"")
            .replace("</joint>", "<axis xyz=\"0 1 0\"/><limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint>")
    });
    let err = refuse(&urdf);
    assert!(matches!(err, ModelError::BadMount { .. }));
    assert_names(&err, "finger2_base", "not fixed");
}

#[test]
fn malformed_xml_is_a_parse_error() {
    let err = refuse("<robot name=\"x\"><link name=\"hand\"></robot>");
    assert!(matches!(err, ModelError::Parse(_)), "{err:?}");
    let err = HandModel::from_urdf_file("/nonexistent/hand.urdf").unwrap_err();
    assert!(matches!(err, ModelError::Io { .. }));
    assert!(err.to_string().contains("/nonexistent/hand.urdf"));
}
