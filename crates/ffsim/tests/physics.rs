//! Physics invariants of the simulator: free fall with g, static friction up to μ·f_n and slip
//! beyond it, τ = Jᵀf at equilibrium (against ffkin's analytic Jacobian, not the simulator's
//! contact-point Jacobian), no energy gain in a passive contact, the drive limits of §2.1, and
//! the true mass and centre of mass in the load the pads carry.

use ffipc::axis_mode;
use ffkin::{DEFAULT_THETA_BAR_RAD, FingerJoints, HandModel, Vec3, joints_2_to_5};
use ffsim::config::{ContactConfig, DriveConfig};
use ffsim::world::{Body, DriveInput, World};
use nalgebra::UnitQuaternion;
use parry3d_f64::shape::Cuboid;

const DT: f64 = 0.25e-3;

/// A 148 × 80 × 60 mm box of `mass_kg` with friction `mu`.
fn box_body(mass_kg: f64, mu: f64) -> Body {
    box_body_off(mass_kg, mu, Vec3::zeros())
}

/// The same box with its true centre of mass `com_mm` off its frame's origin (mm, box frame).
fn box_body_off(mass_kg: f64, mu: f64, com_mm: Vec3) -> Body {
    let (v, i) = Cuboid::new(parry3d_f64::math::Vector::new(HALF_X, 40.0, 30.0)).to_trimesh();
    Body::from_mesh(&v, &i, mass_kg, mu, com_mm).unwrap()
}

fn no_joint_friction() -> DriveConfig {
    DriveConfig {
        static_friction: [0.0; 5],
        coulomb_friction: [0.0; 5],
        ..DriveConfig::default()
    }
}

/// Joints putting finger `i`'s pad origin at `p_hand` pushing along `n_hand`.
fn posture(hand: &HandModel, i: usize, p_hand: Vec3, n_hand: Vec3) -> [f64; 5] {
    let f = hand.finger(i);
    let q = f
        .ik_nearest(
            0.0,
            &f.point_to_base(&p_hand),
            &f.vector_to_base(&n_hand),
            DEFAULT_THETA_BAR_RAD,
            &f.middle_joints(),
        )
        .unwrap_or_else(|e| panic!("finger {i}: {e}"));
    q.to_array()
}

/// Fingers far from the object (the simulator's default open posture).
fn open() -> [[f64; 5]; 4] {
    ffsim::SimConfig::default().initial_joints
}

fn hold(joints: &[[f64; 5]; 4]) -> [[DriveInput; 5]; 4] {
    std::array::from_fn(|i| {
        std::array::from_fn(|k| DriveInput {
            mode: axis_mode::POSITION,
            position: joints[i][k],
            effort: 0.0,
            dead: false,
        })
    })
}

fn off() -> [[DriveInput; 5]; 4] {
    [[DriveInput::default(); 5]; 4]
}

/// Where the box sits: its ±X faces at Example 3's contacts A and B.
const CENTRE: Vec3 = Vec3::new(12.0, 306.0, 90.0);
const HALF_X: f64 = 74.0;

#[test]
fn a_free_object_falls_with_g() {
    let g = Vec3::new(0.0, 9.81, 0.0);
    let mut w = World::new(
        HandModel::default_hand(),
        DriveConfig::default(),
        ContactConfig::default(),
        box_body(1.0, 1.0),
        open(),
        Some((CENTRE, UnitQuaternion::identity())),
        g,
    )
    .expect("the shipped hand has pads");
    w.seat.offset_mm = 1.0e4; // the seat is gone
    let x0 = w.object.position_mm;
    let inputs = hold(&open());
    let n = 400;
    for _ in 0..n {
        w.step(&inputs, DT);
    }
    let t = n as f64 * DT;
    // Semi-implicit Euler: v_n = g·t exactly, x_n = g·dt²·n(n+1)/2.
    assert!(
        (w.object.velocity - g * 1000.0 * t).norm() < 1e-9,
        "{}",
        w.object.velocity
    );
    let expected = g * 1000.0 * DT * DT * (n * (n + 1)) as f64 / 2.0;
    assert!((w.object.position_mm - x0 - expected).norm() < 1e-9);
    assert!((0.5 * 9810.0 * t * t - (w.object.position_mm - x0).y).abs() < 9810.0 * t * DT);
    assert!(w.object.angular_velocity.norm() < 1e-12);
    assert!(w.pads.iter().all(|p| !p.active));
}

/// The box `body` squeezed from ±X by the pads of fingers 0 and 1, each `depth_mm` into its
/// face, its seat moved away (only the pads hold it), no gravity yet; and the fingers' inputs
/// that hold that posture.
fn squeezed_box(body: Body, depth_mm: f64) -> (World, [[DriveInput; 5]; 4]) {
    let hand = HandModel::default_hand();
    let mut joints = open();
    joints[0] = posture(
        &hand,
        0,
        CENTRE + Vec3::new(HALF_X - depth_mm, 0.0, 0.0),
        Vec3::new(-1.0, 0.0, 0.0),
    );
    joints[1] = posture(
        &hand,
        1,
        CENTRE + Vec3::new(-HALF_X + depth_mm, 0.0, 0.0),
        Vec3::new(1.0, 0.0, 0.0),
    );
    let mut w = World::new(
        hand,
        DriveConfig::default(),
        ContactConfig::default(),
        body,
        joints,
        Some((CENTRE, UnitQuaternion::identity())),
        Vec3::zeros(),
    )
    .expect("the shipped hand has pads");
    w.seat.offset_mm = 1.0e4;
    (w, hold(&joints))
}

/// Two pads squeeze the box from ±X; gravity along −Z_h (tangential to both faces) loads
/// the friction. Returns the pads' normal force and the slip after 0.5 s.
fn squeeze_and_load(load_factor: f64) -> (f64, f64, f64) {
    let mu = 0.8;
    let mass = 0.5;
    let (mut w, inputs) = squeezed_box(box_body(mass, mu), 0.4);
    for _ in 0..2000 {
        w.step(&inputs, DT);
    }
    assert!(w.pads[0].active && w.pads[1].active);
    let f_n = w.pads[0]
        .force_hand
        .x
        .abs()
        .min(w.pads[1].force_hand.x.abs());
    assert!(f_n > 1.0, "squeeze force {f_n} N");
    // Load the friction: the weight is load_factor · (2 μ f_n), ramped in over 0.25 s so that
    // the load is quasi-static (a step load would overshoot twofold).
    let g = load_factor * 2.0 * mu * f_n / mass;
    let z0 = w.object.position_mm.z;
    let slip0 = [w.pads[0].slip_mm, w.pads[1].slip_mm];
    // Slip while loaded (a pad that loses its contact restarts its count: keep the largest).
    let mut slip: f64 = 0.0;
    for n in 0..2000 {
        w.gravity_hand_mps2 = Vec3::new(0.0, 0.0, -g * (n as f64 / 1000.0).min(1.0));
        w.step(&inputs, DT);
        for (pad, s0) in w.pads.iter().zip(slip0) {
            if pad.active {
                slip = slip.max(pad.slip_mm - s0);
            }
        }
    }
    (f_n, slip, z0 - w.object.position_mm.z)
}

#[test]
fn static_friction_holds_a_load_below_mu_fn() {
    let (f_n, slip, drop) = squeeze_and_load(0.7);
    assert!(
        slip < 1e-9,
        "slipped {slip} mm at 70 % of 2μf_n (f_n {f_n} N)"
    );
    // The pads stick; the object sinks only as far as the position-held fingers yield.
    assert!(drop < 2.0, "object sank {drop} mm");
}

#[test]
fn the_pads_slip_above_mu_fn() {
    let (f_n, slip, drop) = squeeze_and_load(1.5);
    assert!(slip > 1.0, "slip {slip} mm at 150 % of 2μf_n (f_n {f_n} N)");
    assert!(drop > 10.0, "object fell only {drop} mm");
}

#[test]
fn pad_force_equals_joint_torques_through_the_jacobian_at_equilibrium() {
    let hand = HandModel::default_hand();
    let mut joints = open();
    // Finger 0 presses on the +X face, the box on its seat under gravity +Y_h.
    joints[0] = posture(
        &hand,
        0,
        CENTRE + Vec3::new(HALF_X, 0.0, 0.0),
        Vec3::new(-1.0, 0.0, 0.0),
    );
    let contact = ContactConfig {
        pad_samples: [1, 1],
        ..ContactConfig::default()
    };
    let mut w = World::new(
        hand.clone(),
        no_joint_friction(),
        contact,
        box_body(1.0, 1.0),
        joints,
        Some((CENTRE, UnitQuaternion::identity())),
        Vec3::new(0.0, 9.81, 0.0),
    )
    .expect("the shipped hand has pads");
    let mut inputs = hold(&joints);
    // Torque mode on q2..q4 of finger 0: gravity compensation plus a push of ~5 N along −X.
    let f = hand.finger(0);
    let q = FingerJoints::from_array(joints[0]);
    let j = joints_2_to_5(&f.jacobian(&q));
    let push = j.transpose() * f.vector_to_base(&Vec3::new(-5.0, 0.0, 0.0));
    let g_tau = f.gravity_torques_hand(&q, &w.gravity_hand_mps2);
    for k in 1..4 {
        inputs[0][k] = DriveInput {
            mode: axis_mode::TORQUE,
            position: 0.0,
            effort: push[k - 1] + g_tau[k - 1],
            dead: false,
        };
    }
    let mut settled = false;
    for step in 0..400_000 {
        w.step(&inputs, DT);
        if step > 4000
            && w.fingers[0].qd.iter().all(|v| v.abs() < 1e-11)
            && w.object.velocity.norm() < 1e-8
        {
            settled = true;
            break;
        }
    }
    assert!(settled, "did not settle: qd {:?}", w.fingers[0].qd);
    assert!(w.pads[0].active);
    // At rest M q̈ = 0: τ_drive = τ_g(q) + Jᵀ f, with f the pad's force on the object.
    let q = FingerJoints::from_array(w.fingers[0].q);
    let j = joints_2_to_5(&f.jacobian(&q));
    let f_base = f.vector_to_base(&w.pads[0].force_hand);
    let expected = j.transpose() * f_base + f.gravity_torques_hand(&q, &w.gravity_hand_mps2);
    for k in 1..4 {
        let tau = w.fingers[0].effort[k];
        assert!(
            (tau - expected[k - 1]).abs() <= 1e-9 * (1.0 + tau.abs()),
            "q{}: drive {tau} vs Jᵀf + τ_g {}",
            k + 1,
            expected[k - 1]
        );
    }
    assert!(f_base.norm() > 1.0);
}

#[test]
fn a_passive_contact_does_not_gain_energy() {
    let hand = HandModel::default_hand();
    let mut joints = open();
    // Finger 0's pad starts 1 mm inside the free-floating box; drives off, no gravity.
    joints[0] = posture(
        &hand,
        0,
        CENTRE + Vec3::new(HALF_X - 1.0, 0.0, 0.0),
        Vec3::new(-1.0, 0.0, 0.0),
    );
    let mut w = World::new(
        hand,
        no_joint_friction(),
        ContactConfig::default(),
        box_body(1.0, 1.0),
        joints,
        Some((CENTRE, UnitQuaternion::identity())),
        Vec3::zeros(),
    )
    .expect("the shipped hand has pads");
    w.seat.offset_mm = 1.0e4;
    let e0 = w.energy();
    assert!(e0 > 1.0, "stored energy {e0} N·mm");
    let mut e_max: f64 = e0;
    for _ in 0..4000 {
        w.step(&off(), DT);
        e_max = e_max.max(w.energy());
    }
    let e1 = w.energy();
    assert!(
        e_max <= e0 * (1.0 + 1e-3),
        "energy grew from {e0} to {e_max} N·mm"
    );
    assert!(e1 < e0, "no dissipation: {e0} → {e1}");
}

#[test]
fn drive_limits_are_the_urdfs_efforts() {
    let hand = HandModel::default_hand();
    let d = DriveConfig::default();
    for f in hand.fingers() {
        for k in 0..5 {
            if k == 0 && !f.has_base_joint {
                continue;
            }
            let urdf = f.limits.joints[k].effort;
            assert!(
                (d.effort_limit(k) - urdf).abs() < 1e-4 * urdf,
                "finger {} q{}: {} vs {urdf}",
                f.index,
                k + 1,
                d.effort_limit(k)
            );
        }
    }
}

#[test]
fn torque_saturates_at_the_limit() {
    let hand = HandModel::default_hand();
    let joints = open();
    let mut w = World::new(
        hand,
        DriveConfig::default(),
        ContactConfig::default(),
        box_body(1.0, 1.0),
        joints,
        Some((CENTRE, UnitQuaternion::identity())),
        Vec3::new(0.0, 9.81, 0.0),
    )
    .expect("the shipped hand has pads");
    let mut inputs = hold(&joints);
    inputs[2][2] = DriveInput {
        mode: axis_mode::TORQUE,
        position: 0.0,
        effort: 1.0e6,
        dead: false,
    };
    w.step(&inputs, DT);
    assert_eq!(w.fingers[2].effort[2], w.effort_limits()[2]);
    assert!(w.fingers[2].saturated[2] && !w.fingers[2].saturated[3]);
}

/// The box of `mass_kg` with its centre of mass `com_mm` off its frame's origin (the world's
/// `mass_scale` and `com_error_mm`), squeezed from ±X and then loaded by gravity along −X_h
/// (into pad 1: the pads' normal pressure carries the weight and its moment). Averaged over
/// every step of 0.5 s once it has settled (the part rings in its pads; its acceleration
/// averages out): the pads' force, their moment about the part's origin, and the moment of
/// that force at the true centre of mass, (c − o) × ΣF.
fn held_load(mass_kg: f64, com_mm: Vec3) -> (Vec3, Vec3, Vec3) {
    let (mut w, inputs) = squeezed_box(box_body_off(mass_kg, 0.8, com_mm), 1.5);
    let (mut force, mut moment, mut at_com) = (Vec3::zeros(), Vec3::zeros(), Vec3::zeros());
    // Squeeze 0.5 s, ramp the weight in over 0.25 s, settle 0.25 s, average 0.5 s.
    for n in 0..6000 {
        let ramp = ((n as f64 - 2000.0) / 1000.0).clamp(0.0, 1.0);
        w.gravity_hand_mps2 = Vec3::new(-9.81 * ramp, 0.0, 0.0);
        w.step(&inputs, DT);
        if n >= 4000 {
            let f: Vec3 = w.pads.iter().map(|p| p.force_hand).sum();
            force += f / 2000.0;
            moment += w.pads.iter().map(|p| p.moment_hand_nmm).sum::<Vec3>() / 2000.0;
            at_com += (w.part_pose().1 * com_mm).cross(&f) / 2000.0;
        }
    }
    assert!(w.pads[0].active && w.pads[1].active);
    (force, moment, at_com)
}

#[test]
fn the_pads_carry_the_true_mass_and_centre_of_mass() {
    let g = Vec3::new(-9.81, 0.0, 0.0);
    // The nominal box, a heavier one, and one whose centre of mass lies 3 mm along Y and 5 mm
    // up (and 6 mm along gravity, which no moment sees).
    for (mass, com) in [
        (0.5, Vec3::zeros()),
        (0.65, Vec3::zeros()),
        (0.5, Vec3::new(6.0, 3.0, 5.0)),
    ] {
        let (force, moment, at_com) = held_load(mass, com);
        // ΣF + m g = 0: the pads carry the true weight.
        assert!(
            (force + g * mass).norm() < 2e-3 * mass * 9.81,
            "mass {mass} kg: the pads carry {force} N"
        );
        // ΣM about the part's origin = (c − o) × ΣF: the true centre of mass's moment, about
        // Y and Z. (About X, the line through the two pads, their pressure turns nothing:
        // the box turns there as freely as the pads let it.)
        let off_axis = |v: Vec3| Vec3::new(0.0, v.y, v.z);
        assert!(
            (off_axis(moment) - off_axis(at_com)).norm() < 0.05 + 0.01 * at_com.norm(),
            "centre of mass {com}: the pads' moment {moment} N·mm, its weight's {at_com} N·mm"
        );
        if com != Vec3::zeros() {
            assert!(at_com.norm() > 20.0, "{at_com}: the offset is seen");
        }
    }
}
