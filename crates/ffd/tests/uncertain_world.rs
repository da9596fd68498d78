//! Picks in a world that is not the plan (`ffd demo --lockstep --max-speed 0` with the
//! simulator's deviations): the seat error reaches the physics exactly, a slippery part fails
//! with its phase and reason, and a lockstep pick is the same on every run however loaded the
//! machine is. One test, so that its runs do not compete for the two cores (but for the load it
//! makes on purpose); each demo uses a private prefix and stops its children on every exit path.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use nalgebra::{UnitQuaternion, Vector3};

mod support;

use support::lockstep_demo as pick;

/// Two busy threads for as long as the guard lives.
struct Load(Arc<AtomicBool>, Vec<std::thread::JoinHandle<()>>);

impl Load {
    fn start() -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let threads = (0..2)
            .map(|_| {
                let stop = stop.clone();
                std::thread::spawn(move || {
                    let mut x = 0u64;
                    while !stop.load(Ordering::Relaxed) {
                        x = std::hint::black_box(
                            x.wrapping_mul(6364136223846793005).wrapping_add(1),
                        );
                    }
                })
            })
            .collect();
        Load(stop, threads)
    }
}

impl Drop for Load {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Relaxed);
        for t in self.1.drain(..) {
            let _ = t.join();
        }
    }
}

#[test]
fn the_world_is_not_the_plan() {
    // 1. The seat error reaches the physics: at the start of Approach the part lies at the
    //    planned pose offset in the hand frame and rotated about its planned origin (X, then
    //    Y, then Z), exactly.
    let j = pick(&["--seat-error-mm=1.5,-2,0.5", "--seat-error-deg=1,-2,3"]);
    assert_eq!(
        j["world"]["seat_error_mm"],
        serde_json::json!([1.5, -2.0, 0.5])
    );
    let (p, r) = support::pose_of(&j["planned_pose"]);
    let (tp, tr) = support::pose_of(&j["true_pose_at_approach"]);
    assert!(
        (tp - (p + Vector3::new(1.5, -2.0, 0.5))).norm() < 1e-6,
        "{j:#}"
    );
    let error = UnitQuaternion::from_euler_angles(
        1f64.to_radians(),
        (-2f64).to_radians(),
        3f64.to_radians(),
    );
    assert!(tr.angle_to(&(error * r)) < 1e-9, "{j:#}");
    // Every failure carries its phase and reason.
    if j["success"] != true {
        assert!(j["outcome"]["phase"].is_string() && j["outcome"]["reason"].is_string());
    }

    // 2. μ × 0.3: the lifted door mirror slips or the controller faults, and says where and why.
    let slippery = pick(&["--mu-scale", "0.3"]);
    assert_eq!(slippery["success"], false, "{slippery:#}");
    let outcome = &slippery["outcome"];
    assert!(
        outcome["phase"].is_string() && outcome["reason"].is_string(),
        "{slippery:#}"
    );

    // 3. Deterministic at any speed: the same summary, but for the wall-clock figures under
    //    `timing`, on a loaded machine.
    let nominal = {
        let _load = Load::start();
        let a = pick(&[]);
        let b = pick(&[]);
        (a, b)
    };
    let (mut a, mut b) = nominal;
    assert_eq!(a["success"], true, "{a:#}");
    assert_eq!(a["outcome"], "held");
    assert!(a["timing"]["wall_s"].as_f64().unwrap() > 0.0);
    a.as_object_mut().unwrap().remove("timing");
    b.as_object_mut().unwrap().remove("timing");
    assert_eq!(a, b, "two lockstep picks differ");

    // 4. The estimate reads a tilted pad where it bears (`pad_stiffness_n_per_mm`, the
    //    shipped 20 N/mm): fingers 1–3, which meet the door mirror 12–30° off their pad's
    //    normal, estimate their true force within 6 % in Hold (9.5–11 % when read at the pad
    //    frame's origin). Finger 0's short force lever (5.3 mm) leaves it far off still.
    let by_finger = &a["by_finger"]["estimate_vs_true_pct"];
    for i in 1..4 {
        let pct = by_finger[i].as_f64().unwrap();
        assert!(
            pct < 6.0,
            "finger {i}: the estimate is {pct} % off the truth: {a:#}"
        );
    }
}
