//! The controller state's byte encoding: a state taken in every phase of a grasp decodes to
//! one that encodes to the same bytes, and a controller restored from it continues with the
//! same commands, bit for bit, as the one it was taken from; bad bytes are refused by name.

mod support;

use ffctl::{
    Command, Controller, ControllerConfig, Inputs, Phase, Request, STATE_VERSION, StateDecodeError,
    decode_state, encode_state,
};
use ffkin::{HandModel, Vec3};
use support::{door_mirror_target, plant_for};

fn inputs(request: Request) -> Inputs {
    Inputs {
        request,
        gravity_hand: Vec3::new(0.0, 9.81, 0.0),
        bus_silent: false,
    }
}

fn bits(cmd: &Command) -> Vec<u64> {
    cmd.fingers
        .iter()
        .flatten()
        .flat_map(|j| [j.position.to_bits(), j.effort.to_bits(), j.mode as u64])
        .collect()
}

#[test]
fn a_restored_state_continues_bit_for_bit_in_every_phase() {
    let (target, q_contact) = door_mirror_target();
    let config = ControllerConfig::default();
    let coulomb = config.friction_pos.zip_map(&config.friction_neg, f64::min) * 0.25;
    let mut plant = plant_for(&target, &q_contact, coulomb);
    let hand = HandModel::default_hand();
    let mut ctl = Controller::new(&hand, config).unwrap();
    let mut cmd = Command::default();
    let mut request = Request::Grasp(target);
    let mut phases_checked = Vec::new();
    for tick in 0..12_000 {
        if tick == 9_000 {
            request = Request::Release;
        }
        let phase = ctl.status().phase;
        if !phases_checked.contains(&phase) {
            phases_checked.push(phase);
            // Encode, decode, encode again: the same bytes.
            let mut bytes = Vec::new();
            encode_state(&ctl.snapshot(), &mut bytes);
            let decoded = decode_state(&bytes).unwrap();
            let mut again = Vec::new();
            encode_state(&decoded, &mut again);
            assert_eq!(bytes, again, "{phase:?}");
            // A twin from the decoded state, side by side on the same plant: the next 100
            // ticks command the same (every phase lasts longer, so each is checked).
            let mut twin = Controller::new(&hand, config).unwrap();
            twin.restore(decoded);
            let mut twin_cmd = Command::default();
            for _ in 0..100 {
                let fb = plant.feedback();
                ctl.tick(&fb, &inputs(request), &mut cmd);
                twin.tick(&fb, &inputs(request), &mut twin_cmd);
                assert_eq!(bits(&cmd), bits(&twin_cmd), "{phase:?}");
                plant.step(&cmd, 1e-3);
                request = Request::None;
            }
            continue;
        }
        ctl.tick(&plant.feedback(), &inputs(request), &mut cmd);
        request = Request::None;
        plant.step(&cmd, 1e-3);
    }
    for phase in [
        Phase::Idle,
        Phase::Preshape,
        Phase::Approach,
        Phase::Squeeze,
        Phase::Hold,
        Phase::Release,
    ] {
        assert!(
            phases_checked.contains(&phase),
            "{phase:?} not reached: {phases_checked:?}"
        );
    }
}

#[test]
fn bad_bytes_are_refused_by_name() {
    let mut bytes = Vec::new();
    encode_state(
        &Controller::new(&HandModel::default_hand(), ControllerConfig::default())
            .unwrap()
            .snapshot(),
        &mut bytes,
    );
    assert_eq!(
        decode_state(&bytes[..bytes.len() - 1]),
        Err(StateDecodeError::Truncated)
    );
    let mut longer = bytes.clone();
    longer.push(0);
    assert_eq!(
        decode_state(&longer),
        Err(StateDecodeError::TrailingBytes(1))
    );
    let mut other = bytes.clone();
    other[..4].copy_from_slice(&(STATE_VERSION + 1).to_le_bytes());
    assert_eq!(
        decode_state(&other),
        Err(StateDecodeError::Version(STATE_VERSION + 1))
    );
    // The phase is the first field after the version.
    let mut bad_phase = bytes.clone();
    bad_phase[4..8].copy_from_slice(&99u32.to_le_bytes());
    assert_eq!(
        decode_state(&bad_phase),
        Err(StateDecodeError::BadCode {
            what: "phase",
            code: 99
        })
    );
}
