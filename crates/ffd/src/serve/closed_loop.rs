//! The controller against the simulator in one process, tick for tick (no shared memory):
//! the daemon's mapping, the planner's target and ffsim's physics. A diagnostic, not yet a
//! gate: it prints finger 1's estimate, reference, true force, fingertip offset and joints
//! every second and fails on a fault. Today the grasp reaches Hold, but the tangential
//! forces chatter and the part slips (see the issue notes), so it is ignored by default:
//! `cargo test --release -p ffd closed_loop -- --ignored --nocapture` (PAD=5,3 shrinks the
//! simulated pad).

#[cfg(test)]
mod tests {
    use ffctl::{Controller, ControllerConfig, Inputs, Phase, Request};
    use ffgrasp::ObjectModel;
    use ffkin::{HandModel, Vec3};
    use ffsim::{Scenario, SimConfig, Simulator};

    use crate::serve::wire_map;

    fn root(p: &str) -> std::path::PathBuf {
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../..")
            .join(p)
    }

    #[test]
    #[ignore = "diagnostic: the closed loop on the simulator does not hold the part within the demo's checks yet"]
    fn grasp_converges_on_the_simulator() {
        let hand = HandModel::default_hand();
        let plan = super::super::planner::plan_object(
            &hand,
            &root("config/objects"),
            1,
            "door_mirror",
            None,
            false,
        )
        .unwrap();
        let object = ObjectModel::load(root("config/objects/door_mirror.toml")).unwrap();
        let mut config = SimConfig::default();
        if let Ok(h) = std::env::var("PAD") {
            let v: Vec<f64> = h.split(',').map(|x| x.parse().unwrap()).collect();
            config.contact.pad_half_size_mm = [v[0], v[1]];
        }
        let mut sim = Simulator::new(&config, hand.clone(), &object, Scenario::builtin()).unwrap();
        let mut ctl = Controller::new(&hand, ControllerConfig::default()).unwrap();
        let g = Vec3::new(0.0, 9.81, 0.0);
        let mut request = Request::Grasp(plan.target);
        for n in 0..20000u64 {
            let fb = sim.feedback();
            let command = wire_map::step(
                &mut ctl,
                &fb,
                &Inputs {
                    request,
                    gravity_hand: g,
                    bus_silent: false,
                },
                n + 1,
            );
            request = Request::None;
            sim.apply(&command);
            sim.advance();
            let st = ctl.snapshot();
            if n % 500 == 0 {
                let t = sim.truth();
                let errs: Vec<String> = (0..4)
                    .map(|i| {
                        let f = &st.fingers[i];
                        let r = st.status.force_ref[i];
                        let tr = Vec3::from(t.contact_force_hand[i]);
                        format!(
                            "f{i} |r| {:4.1} est-r {:4.1} true-r {:4.1} q5 {:6.1}",
                            r.norm(),
                            (f.force_filtered - r).norm(),
                            (tr - r).norm(),
                            fb.axes[ffipc::axis_index(i, 5).unwrap()].position
                        )
                    })
                    .collect();
                eprintln!(
                    "{n:6} {:?} {} slip {:.2?}",
                    st.status.phase,
                    errs.join(" | "),
                    t.slip_mm
                );
                let f0 = &st.fingers[0];
                eprintln!(
                    "       f0 est {:.1?} ref {:.1?} true {:.1?} off {:.2?} qref {:.3?} q {:.3?}",
                    f0.force_filtered.as_slice(),
                    st.status.force_ref[0].as_slice(),
                    t.contact_force_hand[0],
                    f0.offset.as_slice(),
                    f0.q_ref.to_array(),
                    &fb.axes[0..5].iter().map(|a| a.position).collect::<Vec<_>>()
                );
            }
            if st.status.phase == Phase::Fault {
                panic!("fault {:?}", st.status.reason);
            }
        }
    }
}
