//! `ffd replay RECORDING.mcap`: the recorded inputs through a fresh controller built from the
//! recorded configuration and hand, every command compared bit for bit with the recorded one.

use std::path::PathBuf;

use clap::Args;
use ffipc::{BusCommand, BusFeedback, Frame};

use crate::record::decode_inputs;
use crate::serve::{DaemonConfig, wire_map};
use crate::{CliError, print_json};

/// `ffd replay`.
#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The recording (MCAP) of `ffd serve` or `ffd demo`.
    recording: PathBuf,
    /// Print the result as JSON.
    #[arg(long)]
    json: bool,
}

/// Replays; exit 0 only if every command is identical.
pub fn run(args: ReplayArgs) -> Result<(), CliError> {
    let path = &args.recording;
    let bytes =
        std::fs::read(path).map_err(|e| CliError::input(format!("{}: {e}", path.display())))?;
    let bad = |what: String| CliError::input(format!("{}: {what}", path.display()));
    // The configuration and the hand the daemon ran with.
    let mut config_text = None;
    let mut hand_urdf = None;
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
    let mut controller = ffctl::Controller::new(&hand, config.controller_config().map_err(bad)?)
        .map_err(|e| bad(e.to_string()))?;
    let initial = controller.snapshot();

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
                let Some(replayed) = pending.take() else {
                    return Err(bad("a command without its inputs".into()));
                };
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
    let identical = divergence.is_none() && ticks > 0;
    if args.json {
        print_json(
            &serde_json::json!({"identical": identical, "ticks": ticks, "truncated": truncated, "first_divergence": divergence}),
        )?;
    } else if identical {
        println!(
            "{}: {ticks} ticks replayed, every command identical{}",
            path.display(),
            if truncated {
                " (the file ends in a torn chunk: replayed up to it)"
            } else {
                ""
            }
        );
    }
    match divergence {
        Some(d) => Err(CliError::domain(format!("replay diverges at {d}"))),
        None if ticks == 0 => Err(CliError::domain(format!(
            "{}: no ticks recorded",
            path.display()
        ))),
        None => Ok(()),
    }
}
