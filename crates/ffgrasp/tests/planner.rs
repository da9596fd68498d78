//! The alternating optimisation on the shipped objects: V never falls, each half-step never
//! lowers it, and the optimal plan satisfies every constraint when checked here from scratch
//! (FK of the joints, limits, Theorem 1, the mesh, equilibrium, Coulomb friction and the joint
//! torques τ = Jᵀf of the hand model); the same input gives the same plan bit for bit.

mod support;

use ffgrasp::{HalfStep, ObjectModel, Plan, PlanError, Planner, PlannerSettings};
use ffkin::HandModel;
use support::check_plan_independently;

fn object(name: &str) -> ObjectModel {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/objects");
    ObjectModel::load(dir.join(format!("{name}.toml"))).unwrap()
}

fn plan(hand: &HandModel, obj: &ObjectModel, full_pose: bool) -> Plan {
    Planner::new(
        hand,
        obj,
        PlannerSettings {
            full_pose,
            ..PlannerSettings::default()
        },
    )
    .plan()
    .unwrap()
}

fn check_monotone(plan: &Plan) {
    let mut v = plan.initial.v;
    for (step, after) in &plan.history {
        assert!(*after >= v, "{step:?} lowered V from {v} to {after}");
        v = *after;
    }
    // The searches compare the active-set LP's values; the optimum is Clarabel's solve of the
    // same LP.
    assert!(
        (v - plan.optimal.v).abs() <= 1e-7 * (1.0 + v.abs()),
        "the last half-step's V {v} is not the optimum's {}",
        plan.optimal.v
    );
    assert!(plan.optimal.v >= plan.initial.v - 1e-7);
    assert!(
        plan.history.iter().any(|(s, _)| *s == HalfStep::Pose)
            && plan.history.iter().any(|(s, _)| *s == HalfStep::Contacts)
    );
}

#[test]
fn door_mirror_plan_improves_and_holds_every_constraint() {
    let hand = HandModel::default_hand();
    let obj = object("door_mirror");
    let plan = plan(&hand, &obj, false);
    check_monotone(&plan);
    check_plan_independently(&hand, &obj, &plan);
    assert!(
        plan.optimal.v > plan.initial.v,
        "the optimisation should find something better at the Example 3 start"
    );
    // Only the (X, Z) position and the base joints moved; the contacts stayed on the part.
    let start = obj.initial.unwrap().pose;
    assert_eq!(plan.optimal.config.pose.p_m.y, start.p_m.y);
    assert_eq!(plan.optimal.config.pose.r_hm, start.r_hm);
    // Same input, same plan, bit for bit.
    let again = plan_again(&hand, &obj);
    assert_eq!(again.optimal.v.to_bits(), plan.optimal.v.to_bits());
    assert_eq!(again.evaluations, plan.evaluations);
    for i in 0..4 {
        assert_eq!(
            again.optimal.q[i].to_array().map(f64::to_bits),
            plan.optimal.q[i].to_array().map(f64::to_bits)
        );
        assert_eq!(
            again.optimal.forces[i].map(f64::to_bits),
            plan.optimal.forces[i].map(f64::to_bits)
        );
    }
}

/// With the controller's estimator model (`ffgrasp::uncertainty`) V is the robust margin: the
/// plan keeps more of it than the paper's plan does when that is measured the same way, it
/// is below the plan's own d_min, and the plan passes the independent check (which finds the
/// robust margin again at the vertices of every contact's error zonotope).
#[test]
fn the_robust_plan_keeps_more_margin_against_the_estimate_than_the_papers() {
    let hand = HandModel::default_hand();
    let obj = object("door_mirror");
    let settings = PlannerSettings {
        estimator: Some(ffgrasp::EstimatorModel::default()),
        ..PlannerSettings::default()
    };
    let robust = Planner::new(&hand, &obj, settings).plan().unwrap();
    check_monotone(&robust);
    check_plan_independently(&hand, &obj, &robust);
    let paper = plan(&hand, &obj, false);
    assert_eq!(paper.optimal.robust_margin, None);
    let paper_measured = Planner::new(&hand, &obj, settings)
        .evaluate(&paper.optimal.config)
        .robust_margin
        .unwrap();
    let kept = robust.optimal.robust_margin.unwrap();
    assert_eq!(kept, robust.optimal.v);
    assert!(
        kept >= paper_measured && kept < robust.optimal.d_min,
        "robust plan {kept} N (d_min {}), the paper's plan measured robustly {paper_measured} N",
        robust.optimal.d_min
    );
    println!(
        "door mirror: robust plan {kept:.3} N (d_min {:.3} N); the paper's plan {:.3} N (robust {paper_measured:.3} N)",
        robust.optimal.d_min, paper.optimal.d_min
    );
}

/// `StartChoice::Best` plans from the hand-written start and from the synthesis (with the
/// part as the hand-written start has it) and keeps the higher V: the door mirror's synthesised
/// start wins (issue 25: 15.5 against 13.9 N with the paper's margin), and the kept plan is
/// that start's own plan, bit for bit, and passes the independent check.
#[test]
fn the_best_start_is_kept_of_the_hand_written_and_the_synthesised() {
    let hand = HandModel::default_hand();
    let obj = object("door_mirror");
    let with = |start| PlannerSettings {
        start,
        ..PlannerSettings::default()
    };
    let best = Planner::new(&hand, &obj, with(ffgrasp::StartChoice::Best))
        .plan()
        .unwrap();
    check_plan_independently(&hand, &obj, &best);
    let initial = Planner::new(&hand, &obj, with(ffgrasp::StartChoice::Initial))
        .plan()
        .unwrap();
    assert!(initial.compared.is_empty() && initial.synthesis.is_none());
    let [(a, Ok(v_initial)), (b, Ok(v_synthesised))] = best.compared[..] else {
        panic!("{:?}", best.compared);
    };
    assert_eq!(
        (a, b),
        (
            ffgrasp::StartChoice::Initial,
            ffgrasp::StartChoice::Synthesised
        )
    );
    assert_eq!(v_initial.to_bits(), initial.optimal.v.to_bits());
    assert!(v_synthesised > v_initial, "{:?}", best.compared);
    assert_eq!(best.optimal.v.to_bits(), v_synthesised.to_bits());
    assert!(
        best.synthesis.is_some(),
        "the kept plan is the synthesised one"
    );
    // The synthesis kept the part as the hand-written start has it.
    assert_eq!(
        best.optimal.config.pose.r_hm,
        obj.initial.unwrap().pose.r_hm
    );
}

fn plan_again(hand: &HandModel, obj: &ObjectModel) -> Plan {
    plan(hand, obj, false)
}

#[test]
fn the_other_parts_plan_too() {
    let hand = HandModel::default_hand();
    for name in ["bracket", "cylinder"] {
        let obj = object(name);
        let plan = plan(&hand, &obj, false);
        check_monotone(&plan);
        check_plan_independently(&hand, &obj, &plan);
    }
}

#[test]
fn full_pose_stays_within_its_bounds() {
    let hand = HandModel::default_hand();
    let obj = object("door_mirror");
    let plan = plan(&hand, &obj, true);
    check_monotone(&plan);
    check_plan_independently(&hand, &obj, &plan);
    let pose = &plan.optimal.config.pose;
    let start = obj.initial.unwrap().pose;
    assert!((pose.p_m.y - start.p_m.y).abs() <= obj.full_pose.y_range_mm + 1e-9);
    let turn = (pose.r_hm * start.r_hm.inverse()).scaled_axis();
    assert!(
        turn.iter()
            .all(|a| a.abs() <= obj.full_pose.angle_range_rad + 1e-9)
    );
}

#[test]
fn an_unreachable_initial_grasp_is_refused_with_the_reason() {
    let hand = HandModel::default_hand();
    let mut obj = object("door_mirror");
    obj.initial.as_mut().unwrap().pose.p_m.y = 600.0; // beyond every fingertip
    let err = Planner::new(&hand, &obj, PlannerSettings::default())
        .plan()
        .unwrap_err();
    assert!(
        matches!(err, PlanError::Unreachable { finger: 0, .. }),
        "{err:?}"
    );
    assert!(err.to_string().contains("finger 0"));
}

/// The door mirror with a 12 mm cube added to its mesh where finger 0's distal link is at the
/// paper's optimum, away from every contact: the contacts and the LP are as before, but that
/// finger's approach runs through the cube.
fn door_mirror_with_a_block_in_finger_0s_way(hand: &HandModel) -> (ObjectModel, Plan) {
    let mut obj = object("door_mirror");
    let plain = Planner::new(hand, &obj, PlannerSettings::default())
        .plan()
        .unwrap();
    let e = &plain.optimal;
    let f = hand.finger(0);
    let (link, distal) = f
        .collisions
        .iter()
        .find(|(l, _)| *l == ffkin::ChainLink::Link4)
        .unwrap();
    let centre_hand = f.base_in_hand * f.link_poses(&e.q[0])[link.index()] * distal.origin;
    let pose = &e.config.pose;
    let c = pose.r_hm.inverse() * (centre_hand.translation.vector - pose.p_m);
    let mesh = obj.mesh.as_ref().unwrap();
    let mut vertices = mesh.vertices().to_vec();
    let mut indices = mesh.indices().to_vec();
    let k = vertices.len() as u32;
    for corner in 0..8 {
        let at = |bit: usize, x: f64| if corner & bit == 0 { x - 6.0 } else { x + 6.0 };
        vertices.push(parry3d_f64::math::Vector::new(
            at(1, c.x),
            at(2, c.y),
            at(4, c.z),
        ));
    }
    for [a, b, c2, d] in [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ] {
        indices.push([k + a, k + b, k + c2]);
        indices.push([k + a, k + c2, k + d]);
    }
    obj.mesh = Some(parry3d_f64::shape::TriMesh::new(vertices, indices).unwrap());
    (obj, plain)
}

/// Without the approach check the planner keeps a plan whose finger passes through a block
/// beside its way (the independent check finds a vertex of the block inside the distal link);
/// with it the plan it gives, if any, has every approach clear, and a refusal names the
/// collision.
#[test]
fn with_the_approach_checked_no_finger_passes_through_the_part() {
    let hand = HandModel::default_hand();
    let (blocked, plain) = door_mirror_with_a_block_in_finger_0s_way(&hand);
    let unchecked = Planner::new(&hand, &blocked, PlannerSettings::default())
        .plan()
        .unwrap();
    assert_eq!(unchecked.optimal.v.to_bits(), plain.optimal.v.to_bits());
    let through = support::approach_meets(&hand, &blocked, &unchecked, 15.0);
    assert!(
        through
            .as_deref()
            .is_some_and(|w| w.contains("finger 0's Link4")),
        "the unchecked plan's approach should meet the block: {through:?}"
    );
    let settings = PlannerSettings {
        approach: Some(ffgrasp::ApproachSettings::default()),
        ..PlannerSettings::default()
    };
    match Planner::new(&hand, &blocked, settings).plan() {
        Ok(checked) => {
            check_plan_independently(&hand, &blocked, &checked);
            support::check_approach_clear(&hand, &blocked, &checked, 15.0);
            println!(
                "blocked door mirror: V {:.3} N with the check, {:.3} N without",
                checked.optimal.v, unchecked.optimal.v
            );
        }
        Err(e) => assert!(
            matches!(e, PlanError::Collides { finger: 0, .. })
                && e.to_string().contains("no collision-free approach"),
            "{e}"
        ),
    }
    // On the shipped part the check changes nothing: no approach of its plan meets it.
    let obj = object("door_mirror");
    let checked = Planner::new(&hand, &obj, settings).plan().unwrap();
    assert_eq!(checked.optimal.v.to_bits(), plain.optimal.v.to_bits());
    support::check_approach_clear(&hand, &obj, &checked, 15.0);
}
