//! The alternating optimisation on the shipped objects: V never falls, each half-step never
//! lowers it, and the optimal plan satisfies every constraint when checked here from scratch
//! (FK of the joints, limits, Theorem 1, the mesh, equilibrium, Coulomb friction and the joint
//! torques τ = Jᵀf of the hand model); the same input gives the same plan bit for bit.

use ffgrasp::{HalfStep, ObjectModel, Plan, PlanError, Planner, PlannerSettings};
use ffkin::{HandModel, Vec3, joints_2_to_5};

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
    assert_eq!(v, plan.optimal.v);
    assert!(plan.optimal.v >= plan.initial.v);
    assert!(
        plan.history.iter().any(|(s, _)| *s == HalfStep::Pose)
            && plan.history.iter().any(|(s, _)| *s == HalfStep::Contacts)
    );
}

/// Every constraint of the optimal grasp, recomputed without the planner.
fn check_plan_independently(hand: &HandModel, obj: &ObjectModel, plan: &Plan) {
    let e = &plan.optimal;
    let pose = &e.config.pose;
    assert!(e.v > 0.0);
    let weight = obj.gravity_hand_mps2 * obj.mass_kg;
    let mut total = weight;
    let mut moment = Vec3::zeros();
    for i in 0..4 {
        let f = hand.finger(i);
        let q = &e.q[i];
        let c = &e.config.contacts[i];
        // The contact in the hand frame is the object's point moved by the pose (eq. 23).
        let p_hand = pose.p_m + pose.r_hm * c.point;
        let n_hand = pose.r_hm * c.normal;
        assert!((p_hand - e.contacts_hand[i]).norm() < 1e-9);
        // IK reproduces the contact, the joints are within limits, q1 is the planned q_s.
        let pad = f.fk(q);
        assert!(
            (f.point_to_hand(&pad.p) - p_hand).norm() < 1e-6,
            "finger {i} misses its contact"
        );
        assert!(
            f.within_limits(q, 1e-9),
            "finger {i} outside its limits: {q:?}"
        );
        if i < 2 {
            assert_eq!(q.q1, pose.q_s_mm[i]);
        }
        // Theorem 1: the pad's long side normal to n, its normal within θ̄.
        let n_base = f.vector_to_base(&n_hand);
        assert!(pad.x5.dot(&n_base).abs() < 1e-9);
        assert!(pad.z5.dot(&n_base) >= obj.theta_bar.cos() - 1e-9);
        // The contact lies on the mesh.
        let off = obj.distance_to_surface(&c.point).unwrap();
        assert!(
            off < 0.2,
            "{}: finger {i}'s contact is {off} mm off the surface",
            obj.name
        );
        // The force: inside the Coulomb cone and within every joint's limit (τ = Jᵀf).
        let force = e.forces[i];
        let fn_ = force.dot(&n_hand);
        assert!(
            fn_ > 0.0 && (force - n_hand * fn_).norm() <= obj.mu * fn_ + 1e-6,
            "finger {i} slips"
        );
        let tau = joints_2_to_5(&f.jacobian(q)).tr_mul(&f.vector_to_base(&force));
        for k in 0..4 {
            assert!(
                tau[k].abs() <= f.tau_max()[k] * (1.0 + 1e-9),
                "finger {i} joint {} over its limit",
                k + 2
            );
        }
        total += force;
        moment += (p_hand - pose.p_m).cross(&force);
    }
    assert!(
        total.norm() < 1e-6,
        "forces do not balance the weight: {total}"
    );
    assert!(moment.norm() < 1e-4, "moments do not balance: {moment}");
    // The LP kept with the plan is the optimum's: its contacts and the polyhedra in which the
    // optimal forces keep exactly the least distance V (eq. 34–36).
    let lp = &plan.optimum_lp;
    let mut least = f64::INFINITY;
    for i in 0..4 {
        assert_eq!(lp.contacts[i].point, e.contacts_hand[i]);
        let p = &lp.polyhedra[i];
        for l in 0..p.len() {
            least = least.min(p.b(l) - p.a(l).dot(&e.forces[i]));
        }
    }
    assert!(
        (least - e.v).abs() < 1e-6 * e.v.max(1.0),
        "{}: the kept polyhedra give {least}, the plan V = {}",
        obj.name,
        e.v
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
    assert_eq!(plan.optimal.config.pose.p_m.y, obj.initial.p_m.y);
    assert_eq!(plan.optimal.config.pose.r_hm, obj.initial.r_hm);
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
    assert!((pose.p_m.y - obj.initial.p_m.y).abs() <= obj.full_pose.y_range_mm + 1e-9);
    let turn = (pose.r_hm * obj.initial.r_hm.inverse()).scaled_axis();
    assert!(
        turn.iter()
            .all(|a| a.abs() <= obj.full_pose.angle_range_rad + 1e-9)
    );
}

#[test]
fn an_unreachable_initial_grasp_is_refused_with_the_reason() {
    let hand = HandModel::default_hand();
    let mut obj = object("door_mirror");
    obj.initial.p_m.y = 600.0; // beyond every fingertip
    let err = Planner::new(&hand, &obj, PlannerSettings::default())
        .plan()
        .unwrap_err();
    assert!(
        matches!(err, PlanError::Unreachable { finger: 0, .. }),
        "{err:?}"
    );
    assert!(err.to_string().contains("finger 0"));
}
