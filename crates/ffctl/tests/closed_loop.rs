//! The controller against the joint-space plant: the whole grasp sequence on fixed compliant
//! surfaces (Example 3's door-mirror contacts and planned forces), force convergence, hold,
//! release; and a force reference beyond a torque limit saturating safely.

mod support;

use ffctl::{Command, Controller, ControllerConfig, Inputs, Phase, Reason, Request, internal_part};
use ffkin::{HandModel, Vec3, Vec4};
use support::{door_mirror_target, plant_for};

const DT: f64 = 1e-3;

fn inputs(request: Request) -> Inputs {
    Inputs {
        request,
        gravity_hand: Vec3::new(0.0, 9.81, 0.0),
        bus_silent: false,
    }
}

#[test]
fn grasp_sequence_converges_holds_and_releases() {
    let (target, q_contact) = door_mirror_target();
    // The plant's pads push at one point, the pad frame's origin: the controller is told so
    // (no pad stiffness, eq. 47 at the origin), and its bounds of eq. (48) must then contain
    // the plant's force. Where a tilted area pad bears is ffsim's to check
    // (crates/ffd/tests/uncertain_world.rs); the other tests here run the shipped config.
    let config = ControllerConfig {
        pad_stiffness_n_per_mm: 0.0,
        ..ControllerConfig::default()
    };
    // Joint friction inside the configured interval (a quarter of it: the true force can
    // differ from the estimate by as much as the friction zonotope allows, and along the
    // finger that is a few percent of the planned forces).
    let coulomb = config.friction_pos.zip_map(&config.friction_neg, f64::min) * 0.25;
    let mut plant = plant_for(&target, &q_contact, coulomb);
    let mut ctl = Controller::new(&HandModel::default_hand(), config).unwrap();
    let mut cmd = Command::default();
    let mut request = Request::Grasp(target);
    let mut squeeze_at = None;
    let mut hold_at = None;
    let mut worst_after_converged: f64 = 0.0;
    let mut converged_at = None;
    for tick in 0..20_000 {
        ctl.tick(&plant.feedback(), &inputs(request), &mut cmd);
        request = Request::None;
        plant.step(&cmd, DT);
        let st = ctl.status();
        assert_ne!(
            st.phase,
            Phase::Fault,
            "fault {:?} at tick {tick}",
            st.reason
        );
        if st.phase == Phase::Squeeze && squeeze_at.is_none() {
            squeeze_at = Some(tick);
        }
        if st.phase == Phase::Hold && hold_at.is_none() {
            hold_at = Some(tick);
        }
        if hold_at.is_some() {
            // The estimator's bounds contain the true force (eq. 48), up to the contact's
            // damping and the joints' motion.
            for i in 0..4 {
                let f = plant.contact_force(i);
                let (lo, hi) = (st.force_lower[i], st.force_upper[i]);
                assert!(
                    (0..3).all(|k| f[k] >= lo[k] - 0.5 && f[k] <= hi[k] + 0.5),
                    "finger {i}: {f:?} outside [{lo:?}, {hi:?}] at tick {tick}"
                );
            }
        }
        if let Some(s) = squeeze_at {
            // The true contact forces against the planned ones, after the ramp: their internal
            // part. The surfaces here are fixed, so unlike a held part they can take a net
            // force; the controller leaves the net (external) part of the error alone, as it
            // must for a free part, whose net force physics sets.
            let errors: [Vec3; 4] =
                std::array::from_fn(|i| plant.contact_force(i) - target.forces_hand[i]);
            let internal = internal_part(&errors, &target.contacts_hand);
            let err = (0..4)
                .map(|i| internal[i].norm() / target.forces_hand[i].norm())
                .fold(0.0, f64::max);
            let t = (tick - s) as f64 * DT;
            if t > config.force_ramp_s {
                match converged_at {
                    None if err < 0.05 => converged_at = Some(t),
                    Some(_) => worst_after_converged = worst_after_converged.max(err),
                    None => {}
                }
            }
            if t > 4.0 {
                break;
            }
        }
    }
    let converged = converged_at.expect("the forces converge");
    assert!(converged < 2.0, "converged after {converged} s");
    assert!(
        worst_after_converged < 0.05,
        "drifted to {worst_after_converged}"
    );
    assert!(hold_at.is_some(), "Squeeze handed over to Hold");
    assert!(
        ctl.status().margin_min > 0.0,
        "the held forces are inside their polyhedra"
    );
    // Release: forces ramp down, the fingers open, the controller returns to Idle.
    ctl.tick(&plant.feedback(), &inputs(Request::Release), &mut cmd);
    plant.step(&cmd, DT);
    for _ in 0..10_000 {
        ctl.tick(&plant.feedback(), &inputs(Request::None), &mut cmd);
        plant.step(&cmd, DT);
        if ctl.status().phase == Phase::Idle {
            break;
        }
    }
    assert_eq!(ctl.status().phase, Phase::Idle, "{:?}", ctl.status().reason);
    assert!((0..4).all(|i| plant.contact_force(i).norm() < 0.5));
}

#[test]
fn a_reference_beyond_the_torque_limits_saturates_safely() {
    let (mut target, q_contact) = door_mirror_target();
    for f in &mut target.forces_hand {
        *f *= 30.0; // ~600 N: far beyond every joint
    }
    let config = ControllerConfig::default();
    let mut plant = plant_for(&target, &q_contact, Vec4::zeros());
    let hand = HandModel::default_hand();
    let mut ctl = Controller::new(&hand, config).unwrap();
    let mut cmd = Command::default();
    let mut request = Request::Grasp(target);
    for _ in 0..20_000 {
        ctl.tick(&plant.feedback(), &inputs(request), &mut cmd);
        request = Request::None;
        for i in 0..4 {
            let limit = hand.finger(i).tau_max();
            for k in 0..4 {
                assert!(
                    cmd.fingers[i][k + 1].effort.abs() <= limit[k] + 1e-9,
                    "effort beyond the limit"
                );
            }
        }
        plant.step(&cmd, DT);
        if ctl.status().phase == Phase::Fault {
            break;
        }
    }
    let st = ctl.status();
    assert_eq!(st.phase, Phase::Fault);
    assert!(
        matches!(
            st.reason,
            Reason::ActuatorSaturation | Reason::SqueezeTimeout
        ),
        "{:?}",
        st.reason
    );
    assert!(st.counters.saturated_ticks > 0);
}

/// The approach of every finger, the joint-space line from its stand-off to its contact,
/// passes no straight finger: the force lever (`ffkin::force_lever_mm`) stays above 1 mm at
/// 200 points of it. Without the stand-off's check, finger 0's 15 mm stand-off of the door
/// mirror's plan lies on the other q4 branch, and the lever on its way falls to 0.006 mm.
#[test]
fn the_approach_keeps_the_force_lever() {
    let (target, q) = door_mirror_target();
    let plant = plant_for(&target, &q, Vec4::zeros());
    let hand = HandModel::default_hand();
    let mut ctl = Controller::new(&hand, ControllerConfig::default()).unwrap();
    let mut cmd = Command::default();
    ctl.tick(&plant.feedback(), &inputs(Request::Grasp(target)), &mut cmd);
    let state = ctl.snapshot();
    assert_eq!(state.status.phase, Phase::Preshape);
    for (i, fs) in state.fingers.iter().enumerate() {
        let f = hand.finger(i);
        let (a, b) = (fs.standoff.to_array(), fs.contact.to_array());
        let least = (0..=200)
            .map(|k| {
                let s = k as f64 / 200.0;
                let q = ffkin::FingerJoints::from_array(std::array::from_fn(|j| {
                    a[j] + (b[j] - a[j]) * s
                }));
                ffkin::force_lever_mm(&ffkin::joints_2_to_5(&f.jacobian(&q)))
            })
            .fold(f64::INFINITY, f64::min);
        assert!(
            least > 1.0,
            "finger {i}: the approach from {:.2} mm away passes a lever of {least:.3} mm",
            fs.standoff_mm
        );
        // The stand-off is really behind the contact, along the normal.
        assert!(fs.standoff_mm > 1.0, "finger {i}: no approach left");
    }
}
