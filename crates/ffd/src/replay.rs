//! `ffd replay RECORDING.mcap…`: the recorded inputs through a fresh controller built from the
//! recorded configuration and hand, every command compared bit for bit with the recorded one.
//! A file that starts with the controller's state (`/ffd/state`, as every file of a rotating
//! recording does) replays from it on its own; consecutive files are also checked to continue
//! each other: the state the replay ends a file in is the state the next file starts with.

use std::path::{Path, PathBuf};

use clap::Args;
use ffipc::{BusCommand, BusFeedback, Frame};

use crate::record::{decode_inputs, decode_snapshot};
use crate::serve::{DaemonConfig, wire_map};
use crate::{CliError, print_json};

/// `ffd replay`.
#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The recording (MCAP) of `ffd serve` or `ffd demo`; several consecutive files of a
    /// rotating recording, in order, are replayed each from its own start and checked to
    /// continue each other.
    #[arg(required = true, num_args = 1..)]
    recordings: Vec<PathBuf>,
    /// Print the result as JSON.
    #[arg(long)]
    json: bool,
}

/// What one file's replay found.
struct FileReplay {
    ticks: u64,
    truncated: bool,
    divergence: Option<String>,
    /// The controller's state the file starts with, encoded (files with `/ffd/state`).
    start_state: Option<Vec<u8>>,
    /// The replayed controller's state after the file's last tick, encoded.
    end_state: Vec<u8>,
}

/// Replays; exit 0 only if every command is identical (and consecutive files continue).
pub fn run(args: ReplayArgs) -> Result<(), CliError> {
    let mut results = Vec::new();
    for path in &args.recordings {
        results.push(replay_file(path)?);
    }
    // A file continues the one before when it starts in the state the replay ended that in.
    let mut broken = None;
    for (k, pair) in results.windows(2).enumerate() {
        if pair[1].start_state.as_deref() != Some(pair[0].end_state.as_slice()) {
            broken = Some(format!(
                "{} does not continue {}: it starts in another controller state",
                args.recordings[k + 1].display(),
                args.recordings[k].display()
            ));
            break;
        }
    }
    let ticks: u64 = results.iter().map(|r| r.ticks).sum();
    let truncated = results.iter().any(|r| r.truncated);
    let divergence = results.iter().zip(&args.recordings).find_map(|(r, p)| {
        r.divergence
            .as_ref()
            .map(|d| format!("{}: replay diverges at {d}", p.display()))
    });
    let empty = results
        .iter()
        .zip(&args.recordings)
        .find(|(r, _)| r.ticks == 0)
        .map(|(_, p)| p);
    let identical = divergence.is_none() && empty.is_none();
    if args.json {
        let files: Vec<_> = results
            .iter()
            .zip(&args.recordings)
            .map(|(r, p)| {
                serde_json::json!({"file": p.display().to_string(), "ticks": r.ticks,
                    "identical": r.divergence.is_none() && r.ticks > 0, "truncated": r.truncated,
                    "starts_from_state": r.start_state.is_some()})
            })
            .collect();
        print_json(&serde_json::json!({
            "identical": identical, "ticks": ticks, "truncated": truncated,
            "first_divergence": divergence, "continuous": broken.is_none(), "files": files,
        }))?;
    } else if identical && broken.is_none() {
        let what = match args.recordings.as_slice() {
            [one] => one.display().to_string(),
            many => format!("{} consecutive files", many.len()),
        };
        println!(
            "{what}: {ticks} ticks replayed, every command identical{}",
            if truncated {
                " (a file ends in a torn chunk: replayed up to it)"
            } else {
                ""
            }
        );
    }
    if let Some(d) = divergence {
        return Err(CliError::domain(d));
    }
    if let Some(p) = empty {
        return Err(CliError::domain(format!(
            "{}: no ticks recorded",
            p.display()
        )));
    }
    if let Some(b) = broken {
        return Err(CliError::domain(b));
    }
    Ok(())
}

fn replay_file(path: &Path) -> Result<FileReplay, CliError> {
    let bytes =
        std::fs::read(path).map_err(|e| CliError::input(format!("{}: {e}", path.display())))?;
    let bad = |what: String| CliError::input(format!("{}: {what}", path.display()));
    // The configuration and the hand the daemon ran with.
    let mut config_text = None;
    let mut hand_urdf = None;
    // Recordings from before the key ran under revision 1.
    let mut joint_pid_revision = "1".to_string();
    let mut estimator_revision = "1".to_string();
    // The metadata record comes right after the channels, before any chunk; a file whose
    // daemon was killed (no summary, no end magic) has it too.
    let options = enumset::enum_set!(mcap::read::Options::IgnoreEndMagic);
    for rec in mcap::read::LinearReader::new_with_options(&bytes, options)
        .map_err(|e| bad(e.to_string()))?
    {
        match rec {
            Ok(mcap::records::Record::Metadata(m)) if m.name == "ffd" => {
                config_text = m.metadata.get("config").cloned();
                hand_urdf = m.metadata.get("hand_urdf").cloned();
                if let Some(r) = m.metadata.get(crate::record::JOINT_PID_REVISION_KEY) {
                    joint_pid_revision = r.clone();
                }
                if let Some(r) = m.metadata.get(crate::record::ESTIMATOR_REVISION_KEY) {
                    estimator_revision = r.clone();
                }
                break;
            }
            Ok(_) => {}
            Err(_) => break,
        }
    }
    let (Some(config_text), Some(hand_urdf)) = (config_text, hand_urdf) else {
        return Err(bad("no `ffd` metadata: not a recording of ffd serve".into()));
    };
    let config = if config_text.trim().is_empty() {
        DaemonConfig::default()
    } else {
        DaemonConfig::parse(&config_text, "the recorded configuration").map_err(bad)?
    };
    let hand = ffkin::HandModel::from_urdf_str(&hand_urdf)
        .map_err(|e| bad(format!("recorded hand: {e}")))?;
    let mut controller_config = config.controller_config().map_err(bad)?;
    controller_config.gains = joint_pid_revision
        .parse()
        .ok()
        .and_then(|r| controller_config.gains.with_joint_pid_revision(r))
        .ok_or_else(|| {
            bad(format!(
                "recorded with joint PID gains of revision {joint_pid_revision:?}; this binary knows 1..={}",
                ffctl::Gains::JOINT_PID_REVISION
            ))
        })?;
    let controller_config = estimator_revision
        .parse()
        .ok()
        .and_then(|r| controller_config.with_estimator_revision(r))
        .ok_or_else(|| {
            bad(format!(
                "recorded with the force estimate of revision {estimator_revision:?}; this binary knows 1..={}",
                ffctl::ControllerConfig::ESTIMATOR_REVISION
            ))
        })?;
    let mut controller =
        ffctl::Controller::new(&hand, controller_config).map_err(|e| bad(e.to_string()))?;
    let mut initial = controller.snapshot();
    let mut start_state = None;

    let stream =
        mcap::MessageStream::new_with_options(&bytes, options).map_err(|e| bad(e.to_string()))?;
    let mut feedback: Option<BusFeedback> = None;
    let mut pending: Option<BusCommand> = None;
    let (mut ticks, mut truncated) = (0u64, false);
    let mut divergence: Option<String> = None;
    let mut command_sequence = 0u64;
    for msg in stream {
        let msg = match msg {
            Ok(m) => m,
            Err(_) => {
                // A daemon killed mid-chunk leaves a torn tail: the complete chunks replay.
                truncated = true;
                break;
            }
        };
        match msg.channel.topic.as_str() {
            "/ffd/state" => {
                // The state the file starts in: before its first tick.
                if ticks > 0 || feedback.is_some() {
                    return Err(bad("a controller state after the first tick".into()));
                }
                let s = decode_snapshot(&msg.data).map_err(bad)?;
                controller.restore(s.current);
                initial = s.initial;
                command_sequence = s.command_sequence;
                let mut encoded = Vec::new();
                ffctl::encode_state(&s.current, &mut encoded);
                start_state = Some(encoded);
            }
            "/bus/feedback" => {
                feedback =
                    Some(BusFeedback::from_bytes(&msg.data).map_err(|e| bad(e.to_string()))?);
            }
            "/ffd/inputs" => {
                let inputs = decode_inputs(&msg.data).map_err(bad)?;
                let Some(fb) = feedback.take() else {
                    return Err(bad(format!(
                        "inputs of tick {} without its feedback",
                        inputs.sequence
                    )));
                };
                if inputs.sequence != fb.sequence {
                    return Err(bad(format!(
                        "inputs of tick {} after the feedback of tick {}",
                        inputs.sequence, fb.sequence
                    )));
                }
                if inputs.flags.restarted {
                    controller.restore(initial);
                }
                // The daemon numbers its commands by cycle, from 1.
                command_sequence += 1;
                pending = Some(wire_map::step(
                    &mut controller,
                    &fb,
                    &ffctl::Inputs {
                        request: inputs.request,
                        gravity_hand: ffkin::Vec3::from(inputs.gravity),
                        bus_silent: inputs.flags.bus_silent,
                    },
                    command_sequence,
                ));
            }
            "/bus/command" => {
                let recorded = BusCommand::from_bytes(&msg.data).map_err(|e| bad(e.to_string()))?;
                let Some(mut replayed) = pending.take() else {
                    return Err(bad("a command without its inputs".into()));
                };
                // A recording of an older wire version with the same bus frames: this build
                // writes its own version into the header, the rest must match bit for bit.
                if (ffipc::BUS_LAYOUT_SINCE..ffipc::WIRE_VERSION).contains(&recorded.version) {
                    replayed.version = recorded.version;
                }
                if replayed.as_bytes() != recorded.as_bytes() && divergence.is_none() {
                    let axis = replayed
                        .axes
                        .iter()
                        .zip(&recorded.axes)
                        .position(|(a, b)| a != b);
                    divergence = Some(match axis {
                        Some(a) => format!(
                            "tick {} (feedback sequence {}): axis {a} commanded {:?} in the recording, {:?} on replay",
                            ticks, recorded.answers_sequence, recorded.axes[a], replayed.axes[a]
                        ),
                        None => format!(
                            "tick {ticks}: the command header differs ({recorded:?} vs {replayed:?})"
                        ),
                    });
                }
                ticks += 1;
            }
            _ => {}
        }
    }
    let mut end_state = Vec::new();
    ffctl::encode_state(&controller.snapshot(), &mut end_state);
    Ok(FileReplay {
        ticks,
        truncated,
        divergence,
        start_state,
        end_state,
    })
}
