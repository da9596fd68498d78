//! The tick allocates nothing, and is bit-for-bit deterministic: 100 000 ticks through every
//! phase (Idle, Preshape, Approach, Squeeze, Hold with re-planned forces, Release, Fault and
//! recovery) with a counting allocator; the recorded inputs replayed through a fresh
//! controller give identical commands; a snapshot restored mid-way continues identically.
//!
//! One test in its own binary: the allocator counts only while this thread is inside `tick`.

mod support;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

use ffctl::{Command, Controller, ControllerConfig, Feedback, Inputs, Phase, Request};
use ffkin::{HandModel, Vec3, Vec4};
use support::{door_mirror_target, plant_for};

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);
thread_local! {
    static IN_TICK: Cell<bool> = const { Cell::new(false) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if IN_TICK.with(Cell::get) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if IN_TICK.with(Cell::get) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn counted_tick(ctl: &mut Controller, fb: &Feedback, inputs: &Inputs, cmd: &mut Command) {
    IN_TICK.with(|c| c.set(true));
    ctl.tick(fb, inputs, cmd);
    IN_TICK.with(|c| c.set(false));
}

/// FNV-1a over every bit of a command.
fn hash(cmd: &Command) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |x: u64| {
        for b in x.to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    };
    eat(cmd.answers_sequence);
    for j in cmd.fingers.iter().flatten() {
        eat(j.mode as u64);
        eat(j.position.to_bits());
        eat(j.effort.to_bits());
    }
    h
}

const TICKS: usize = 100_000;

#[test]
fn no_allocation_and_bit_identical_replay_across_every_phase() {
    let (target, q) = door_mirror_target();
    let config = ControllerConfig::default();
    let coulomb = config.friction_pos.zip_map(&config.friction_neg, f64::min) * 0.25;
    let mut plant = plant_for(&target, &q, coulomb);
    let hand = HandModel::default_hand();
    let mut ctl = Controller::new(&hand, config).unwrap();
    let mut cmd = Command::default();
    let gravity = Vec3::new(0.0, 9.81, 0.0);

    let mut feedback: Vec<Feedback> = Vec::with_capacity(TICKS);
    let mut requests: Vec<(usize, Request)> = Vec::new();
    let mut hashes: Vec<u64> = Vec::with_capacity(TICKS);
    let mut seen = [false; 7];
    let mut hold_ticks = 0;
    let mut cycle = 0;
    let mut snapshot = None;
    for tick in 0..TICKS {
        let phase = ctl.status().phase;
        seen[phase as usize] = true;
        // A scripted client: grasp from Idle, re-plan then release in Hold, every third cycle
        // abort in Hold, reset from Fault.
        let request = match phase {
            Phase::Idle if ctl.status().phase_time_s > 0.2 => {
                cycle += 1;
                Request::Grasp(target)
            }
            Phase::Hold => {
                hold_ticks += 1;
                match hold_ticks {
                    300 => Request::UpdateForces(target.forces_hand.map(|f| f * 1.1)),
                    1200 if cycle % 3 == 0 => Request::Abort,
                    1200 => Request::Release,
                    _ => Request::None,
                }
            }
            Phase::Fault if ctl.status().phase_time_s > 0.5 => Request::ResetFault,
            _ => Request::None,
        };
        if phase != Phase::Hold {
            hold_ticks = 0;
        }
        if request != Request::None {
            requests.push((tick, request));
        }
        if tick == TICKS / 2 {
            snapshot = Some(ctl.snapshot());
        }
        let fb = plant.feedback();
        counted_tick(
            &mut ctl,
            &fb,
            &Inputs {
                request,
                gravity_hand: gravity,
                bus_silent: false,
            },
            &mut cmd,
        );
        feedback.push(fb);
        hashes.push(hash(&cmd));
        plant.step(&cmd, 1e-3);
    }
    assert_eq!(ALLOCATIONS.load(Ordering::Relaxed), 0, "the tick allocated");
    assert!(seen.iter().all(|s| *s), "phases seen: {seen:?}");
    assert!(cycle >= 5, "only {cycle} grasp cycles");

    // Replay: the recorded inputs through a fresh controller give the same commands.
    let replay = |mut ctl: Controller, from: usize| {
        let mut cmd = Command::default();
        let mut next = requests.partition_point(|(t, _)| *t < from);
        for tick in from..TICKS {
            let request = match requests.get(next) {
                Some((t, r)) if *t == tick => {
                    next += 1;
                    *r
                }
                _ => Request::None,
            };
            ctl.tick(
                &feedback[tick],
                &Inputs {
                    request,
                    gravity_hand: gravity,
                    bus_silent: false,
                },
                &mut cmd,
            );
            assert_eq!(hash(&cmd), hashes[tick], "divergence at tick {tick}");
        }
    };
    replay(Controller::new(&hand, config).unwrap(), 0);
    // A snapshot taken half-way, restored into another controller, continues identically.
    let mut thawed = Controller::new(&hand, config).unwrap();
    thawed.restore(snapshot.unwrap());
    replay(thawed, TICKS / 2);
    let _ = Vec4::zeros();
}
