//! The controller against the simulator in one process, tick for tick (no shared memory):
//! the daemon's mapping (`wire_map::step`), the planner's target and ffsim's physics.
//!
//! The grasp on the simulator when the loop does not keep time: a command that arrives after
//! the bus's next cycle began is lost (the drives keep the previous one, as the real-time bus
//! does), and a stalled daemon answers no frame for a few cycles, then the newest. A
//! general-purpose host does both now and then; the joint PID's gains keep enough delay margin
//! for it (with the gains of before, every third command late was a squeeze timeout).

#[cfg(test)]
mod late_commands {
    use ffctl::{Controller, ControllerConfig, Inputs, Phase, Request};
    use ffgrasp::ObjectModel;
    use ffkin::{HandModel, Vec3};
    use ffsim::{Scenario, SimConfig, Simulator};

    use crate::serve::wire_map;

    /// How the loop misses its time: on average every `late_every`-th command is one cycle
    /// late, every `stall_every`-th cycle begins a stall of `stall_cycles` (0: never).
    #[derive(Clone, Copy, Debug)]
    struct Timing {
        late_every: u64,
        stall_every: u64,
        stall_cycles: u64,
    }

    /// What the run saw: the cycle Hold began, the largest relative error of a pad's true
    /// contact force (the simulator's, its mean over the last second) against its reference,
    /// and how far
    /// the pads slipped on the part over the last three seconds (mm, the most of the four).
    #[derive(Debug)]
    struct Outcome {
        hold_at: Option<u64>,
        fault: Option<ffctl::Reason>,
        true_force_error: f64,
        slip_mm: f64,
    }

    /// The simulator holding the door mirror, a controller, and the GRASP of its plan.
    fn set_up() -> (Simulator, Controller, Request) {
        set_up_part("config/objects", "door_mirror")
    }

    /// The simulator holding the part `name` of the directory `dir` (from the repository's
    /// root), a controller, and the GRASP of its plan with the shipped planner settings.
    fn set_up_part(dir: &str, name: &str) -> (Simulator, Controller, Request) {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let hand = HandModel::default_hand();
        let plan = super::super::planner::plan_object(
            &hand,
            &root.join(dir),
            1,
            name,
            None,
            false,
            super::super::config::PlannerSection::default()
                .planner_settings(&super::super::config::ControllerSection::default()),
        )
        .unwrap();
        let object = ObjectModel::load(root.join(dir).join(format!("{name}.toml"))).unwrap();
        // The scenario's arm motion does not start (nobody asks): the hand holds still. The
        // part lies where the plan wants it (the arm brought the hand there).
        let mut sim = Simulator::new(
            &SimConfig::default(),
            hand.clone(),
            &object,
            Scenario::builtin(),
        )
        .unwrap();
        let [w, x, y, z] = plan.response.object_rotation_wxyz;
        sim.seat((
            Vec3::from(plan.response.object_position_mm),
            nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z)),
        ))
        .unwrap();
        let ctl = Controller::new(&hand, ControllerConfig::default()).unwrap();
        (sim, ctl, Request::Grasp(plan.target))
    }

    /// Gravity in Σh, m/s² (the hand upright).
    const GRAVITY_HAND_MPS2: Vec3 = Vec3::new(0.0, 9.81, 0.0);

    fn grasp(timing: Timing) -> Outcome {
        const CYCLES: u64 = 9000;
        let (mut sim, mut ctl, mut request) = set_up();
        // xorshift64: the same pattern of misses every run.
        let mut rng = 0x9e37_79b9_7f4a_7c15_u64;
        let mut one_in = |n: u64| {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            n > 0 && rng % n == 0
        };
        let (mut stall_left, mut sequence) = (0, 0);
        let mut outcome = Outcome {
            hold_at: None,
            fault: None,
            true_force_error: 0.0,
            slip_mm: 0.0,
        };
        let mut slip_from = [0.0; 4];
        let (mut true_sum, mut ref_sum) = ([Vec3::zeros(); 4], [Vec3::zeros(); 4]);
        for n in 0..CYCLES {
            if stall_left == 0 && one_in(timing.stall_every) {
                stall_left = timing.stall_cycles;
            }
            if stall_left > 0 {
                stall_left -= 1;
                sim.command_missed();
                sim.advance().unwrap();
                continue;
            }
            sequence += 1;
            let inputs = Inputs {
                request,
                gravity_hand: GRAVITY_HAND_MPS2,
                bus_silent: false,
            };
            let command = wire_map::step(&mut ctl, &sim.feedback(), &inputs, sequence);
            request = Request::None;
            if one_in(timing.late_every) {
                // The next frame's command overwrites it before the drives apply it.
                sim.command_missed();
            } else {
                sim.apply(&command);
            }
            sim.advance().unwrap();
            let status = ctl.status();
            match status.phase {
                Phase::Fault => {
                    outcome.fault = Some(status.reason);
                    return outcome;
                }
                Phase::Hold if outcome.hold_at.is_none() => outcome.hold_at = Some(n),
                _ => {}
            }
            if n + 3000 == CYCLES {
                slip_from = sim.truth().slip_mm;
            }
            if n + 1000 >= CYCLES {
                let truth = sim.truth();
                for i in 0..4 {
                    true_sum[i] += Vec3::from(truth.contact_force_hand[i]);
                    ref_sum[i] += status.force_ref[i];
                }
            }
        }
        // Each pad's mean over the last second: a pad's sampled force can alternate between
        // two contact states from one cycle to the next while the part stays still.
        outcome.true_force_error = (0..4)
            .map(|i| (true_sum[i] - ref_sum[i]).norm() / ref_sum[i].norm())
            .fold(0.0, f64::max);
        let slip = sim.truth().slip_mm;
        outcome.slip_mm = (0..4).map(|i| slip[i] - slip_from[i]).fold(0.0, f64::max);
        outcome
    }

    const ON_TIME: Timing = Timing {
        late_every: 0,
        stall_every: 0,
        stall_cycles: 0,
    };

    #[test]
    fn the_grasp_holds_when_commands_come_late_or_the_loop_stalls() {
        let on_time = grasp(ON_TIME);
        assert_eq!(on_time.fault, None, "on time: {on_time:?}");
        assert!(on_time.slip_mm < 0.5, "on time: {on_time:?}");
        let on_time_hold = on_time.hold_at.expect("the grasp on time holds");
        for timing in [
            Timing {
                late_every: 2,
                stall_every: 0,
                stall_cycles: 0,
            },
            Timing {
                late_every: 0,
                stall_every: 30,
                stall_cycles: 4,
            },
            Timing {
                late_every: 0,
                stall_every: 100,
                stall_cycles: 8,
            },
        ] {
            let o = grasp(timing);
            assert_eq!(o.fault, None, "{timing:?}: {o:?}");
            let hold_at = o
                .hold_at
                .unwrap_or_else(|| panic!("{timing:?}: never held"));
            // Within half a second of the grasp on time (the squeeze timeout is 3 s).
            assert!(hold_at <= on_time_hold + 500, "{timing:?}: {o:?}");
            // The true forces: the estimate's own bias (eq. 48's friction interval) is the
            // on-time error; a late loop adds at most a tenth of the reference.
            assert!(
                o.true_force_error <= on_time.true_force_error + 0.1,
                "{timing:?}: {o:?}"
            );
            assert!(o.slip_mm < 0.5, "{timing:?}: {o:?}");
        }
    }

    /// The flanged ring's pads lift it off its seat while they close (ffsim: 1–2 mm), so in
    /// Squeeze physics sets the part's net force, as in Hold, and the estimates' summed error
    /// is their bias, which no finger can correct. Judged on the whole error, that squeeze
    /// never converged (every nominal pick a squeeze timeout with the pad-fit check's plan);
    /// judged on the internal part, it hands over to Hold.
    #[test]
    fn the_squeeze_converges_on_a_part_the_pads_lifted_off_its_seat() {
        let (mut sim, mut ctl, mut request) = set_up_part("config/catalogue", "flanged_ring");
        let mut squeezed_off_seat = false;
        for n in 0..8000u64 {
            let inputs = Inputs {
                request,
                gravity_hand: GRAVITY_HAND_MPS2,
                bus_silent: false,
            };
            let command = wire_map::step(&mut ctl, &sim.feedback(), &inputs, n + 1);
            request = Request::None;
            sim.apply(&command);
            sim.advance().unwrap();
            let status = ctl.status();
            match status.phase {
                Phase::Fault => panic!("{:?} after {n} cycles", status.reason),
                Phase::Squeeze => squeezed_off_seat |= sim.truth().on_seat == 0,
                Phase::Hold => {
                    assert!(
                        squeezed_off_seat,
                        "the part stayed on its seat: this test no longer tests what it says"
                    );
                    return;
                }
                _ => {}
            }
        }
        panic!("no Hold after 8 s: {:?}", ctl.status().phase);
    }

    /// A minute of Hold on time: the grasp stays where Squeeze put it. The summed estimates
    /// miss the summed references (a net wrench no static grasp gives); when each finger's
    /// force integral chased its share, together they turned the part in the hand (1.7° →
    /// 11.8° in 35 s, finger 0's offset 5 → 25 mm) until the pads slipped and a force left its
    /// polyhedron after 50 s. Hold now integrates only the errors' internal part
    /// (`ffctl::internal_part`; BENCHMARKS.md, "Sixty seconds").
    #[test]
    fn a_minute_of_hold_stays_put() {
        let (mut sim, mut ctl, mut request) = set_up();
        // From a second into Hold: the cycle, the slip then, and each second's mean margin.
        let mut held: Option<(u64, [f64; 4])> = None;
        let mut second_means: Vec<f64> = Vec::new();
        let (mut sum, mut least_margin, mut furthest_mm) = (0.0, f64::INFINITY, 0.0_f64);
        for n in 0..75_000u64 {
            let inputs = Inputs {
                request,
                gravity_hand: GRAVITY_HAND_MPS2,
                bus_silent: false,
            };
            let command = wire_map::step(&mut ctl, &sim.feedback(), &inputs, n + 1);
            request = Request::None;
            sim.apply(&command);
            sim.advance().unwrap();
            let state = ctl.snapshot();
            let status = &state.status;
            assert_ne!(
                status.phase,
                Phase::Fault,
                "{:?} after {n} cycles",
                status.reason
            );
            match held {
                None if status.phase == Phase::Hold => held = Some((n + 1000, [0.0; 4])),
                Some((from, ref mut slip)) if n == from => *slip = sim.truth().slip_mm,
                Some((from, _)) if n > from => {
                    least_margin = least_margin.min(status.margin_min);
                    sum += status.margin_min;
                    if (n - from) % 1000 == 0 {
                        second_means.push(sum / 1000.0);
                        sum = 0.0;
                    }
                    for f in &state.fingers {
                        furthest_mm = furthest_mm.max(f.offset.norm());
                    }
                }
                _ => {}
            }
        }
        let (from, slip_from) = held.expect("the grasp holds");
        assert!(from < 15_000, "Hold began late: {from}");
        let slip = sim.truth().slip_mm;
        for i in 0..4 {
            assert!(
                slip[i] - slip_from[i] < 0.5,
                "finger {i} slipped {} mm in Hold",
                slip[i] - slip_from[i]
            );
        }
        // Every force inside its polyhedron all the time; no second's mean margin below 80 %
        // of the first second's, and no trend: the last ten seconds' mean within a tenth of
        // the first ten's (the means swing by about a newton as the pads' contact states
        // alternate; a collapse falls steadily).
        assert!(least_margin > 0.0, "least margin {least_margin} N");
        let first = second_means[0];
        let worst = second_means.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(
            worst > 0.8 * first,
            "the mean margin fell from {first} to {worst} N: {second_means:.2?}"
        );
        let mean = |s: &[f64]| s.iter().sum::<f64>() / s.len() as f64;
        let (early, late) = (
            mean(&second_means[..10]),
            mean(&second_means[second_means.len() - 10..]),
        );
        assert!(
            late > 0.9 * early,
            "the mean margin fell from {early} N over the first ten seconds to {late} N over the \
             last ten: {second_means:.2?}"
        );
        assert!(
            furthest_mm < 10.0,
            "a fingertip reference walked {furthest_mm} mm"
        );
        println!(
            "a minute of Hold: least margin {least_margin:.2} N, second means {first:.2} → least {worst:.2} N, first ten seconds {early:.2} → last ten {late:.2} N, furthest reference offset {furthest_mm:.2} mm, slip {:?} mm",
            (0..4).map(|i| slip[i] - slip_from[i]).collect::<Vec<_>>()
        );
    }
}
