//! `ffd client …`: the client API from the shell. Every invocation uses the same client id
//! (per user, or `--client-id`), so a lease taken by one command holds for the next.

use std::time::{Duration, Instant};

use clap::{Args, Subcommand};
use ffipc::{
    Client, ClientError, ControlResponse, HandState, ObjectName, ObjectPoseHand, PlanRequest,
};

use crate::{CliError, print_json};
use ffipc::{phase::name as phase_name, reason::name as reason_name};

/// `ffd client`.
#[derive(Debug, Args)]
pub struct ClientArgs {
    /// Service prefix of the daemon.
    #[arg(long, default_value = ffipc::DEFAULT_PREFIX)]
    prefix: String,
    /// Client id (non-zero): a label, reported as the lease holder; default: one per user.
    /// The lease itself belongs to this command's connection and ends with it.
    #[arg(long)]
    client_id: Option<u64>,
    /// Request timeout, s (PLAN waits up to 30 s).
    #[arg(long, default_value_t = 2.0)]
    timeout_s: f64,
    #[command(subcommand)]
    command: ClientCommand,
}

#[derive(Debug, Subcommand)]
enum ClientCommand {
    /// Phase, reason, lease holder, forces, margins and loop statistics (JSON).
    Status,
    /// Plan a grasp of a library object; prints the plan (JSON) with its id.
    Plan {
        /// Object name in the daemon's library (e.g. door_mirror).
        object: String,
        /// Start from this pose of the object in the hand frame: X,Y,Z (mm),QW,QX,QY,QZ.
        #[arg(long, value_delimiter = ',', num_args = 7, allow_hyphen_values = true)]
        pose: Option<Vec<f64>>,
        /// Optimise the full pose (orientation and p_m,y too).
        #[arg(long)]
        full_pose: bool,
        /// Ask N times from this one client (the first answer planned, the rest from the
        /// daemon's plan cache or database); prints the last plan with every round trip.
        #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
        repeat: u32,
    },
    /// Execute plan ID (takes the lease if it is free).
    Grasp {
        /// Plan id from `ffd client plan`.
        plan_id: u32,
    },
    /// Release the part (takes the lease if it is free).
    Release,
    /// Stop into the safe state (no lease needed).
    Abort,
    /// Leave the fault state for idle (takes the lease if it is free).
    Reset,
    /// Set the hand's orientation: gravity in the hand frame, m/s² (takes the lease if free).
    Orientation {
        /// GX,GY,GZ.
        #[arg(value_delimiter = ',', num_args = 3, allow_hyphen_values = true)]
        gravity: Vec<f64>,
    },
    /// Take the control lease.
    Lease,
    /// Give the control lease back.
    Unlease,
    /// Show the live state (phase, forces, margins) until Ctrl-C, or for --seconds.
    Watch {
        /// Stop after this long, s.
        #[arg(long)]
        seconds: Option<f64>,
        /// Refresh rate, Hz.
        #[arg(long, default_value_t = 5.0)]
        rate_hz: f64,
    },
}

fn user_client_id() -> u64 {
    // SAFETY: getuid(2) cannot fail.
    0x0ffd_0000_0000_0000 | u64::from(unsafe { libc::getuid() }) | 1 << 32
}

fn err(e: ClientError) -> CliError {
    match e {
        ClientError::Ipc(_) | ClientError::Timeout { .. } => CliError::domain(e.to_string()),
        ClientError::Rejected { .. } => CliError::domain(e.to_string()),
        _ => CliError::input(e.to_string()),
    }
}

fn plan_json(r: &ControlResponse) -> serde_json::Value {
    serde_json::json!({
        "plan_id": r.plan_id, "d_min": r.d_min, "xi": r.xi, "xi_eq": r.xi_eq, "q_s": r.q_s_mm,
        "object_position_mm": r.object_position_mm, "object_rotation_wxyz": r.object_rotation_wxyz,
        "contacts_hand": r.contacts_hand_mm, "normals_hand": r.normals_hand, "forces_hand": r.forces_hand,
        "source": r.message().strip_prefix("source: ").unwrap_or(""),
    })
}

fn finite(v: f64) -> serde_json::Value {
    if v.is_finite() {
        serde_json::json!(v)
    } else {
        serde_json::Value::Null
    }
}

/// The state as JSON.
pub fn state_json(s: &HandState) -> serde_json::Value {
    serde_json::json!({
        "phase": phase_name(s.phase), "reason": reason_name(s.reason), "plan_id": s.plan_id,
        "sequence": s.sequence, "stamp_s": s.stamp_ns as f64 * 1e-9, "lease_holder": s.lease_holder,
        "in_contact": (0..4).map(|i| s.in_contact_mask & (1 << i) != 0).collect::<Vec<_>>(),
        "force_hand": s.force_mean_hand, "force_lower_hand": s.force_lower_hand,
        "force_upper_hand": s.force_upper_hand, "force_ref_hand": s.force_ref_hand,
        "margin": s.margin.iter().map(|m| finite(*m)).collect::<Vec<_>>(), "margin_min": finite(s.margin_min),
        "xi": s.xi, "gravity_hand": s.gravity_hand_mps2,
        "stats": {"cycles": s.stats.cycles, "last_cycle_ns": s.stats.last_cycle_ns, "max_cycle_ns": s.stats.max_cycle_ns,
                  "max_jitter_ns": s.stats.max_jitter_ns, "deadline_misses": s.stats.deadline_misses,
                  "stale_frames": s.stats.stale_frames, "bad_frames": s.stats.bad_frames,
                  "bad_requests": s.stats.bad_requests, "sequence_gaps": s.stats.sequence_gaps,
                  "recorder_drops": s.stats.recorder_drops, "replans": s.stats.replans},
    })
}

/// The control server's refusals by kind (docs/wire.md, `Refusals`) as JSON.
pub fn refusals_json(r: &ffipc::Refusals) -> serde_json::Value {
    use ffipc::response_status as s;
    let last = (r.last_code != 0).then(|| {
        serde_json::json!({"request": ffipc::request_code::name(r.last_code),
                           "status": ffipc::status_name(r.last_status), "client_id": r.last_client_id})
    });
    serde_json::json!({
        "total": r.total(), "bad_request": r.by_status[s::BAD_REQUEST as usize],
        "lease_held": r.by_status[s::LEASE_HELD as usize], "unknown_object": r.by_status[s::UNKNOWN_OBJECT as usize],
        "unknown_plan": r.by_status[s::UNKNOWN_PLAN as usize], "refused": r.by_status[s::REFUSED as usize],
        "busy": r.by_status[s::BUSY as usize], "by_controller": r.by_controller, "last": last,
    })
}

/// Takes the lease unless this client has it (a lease held by another is an error).
fn ensure_lease(c: &Client) -> Result<(), CliError> {
    c.acquire_lease().map(|_| ()).map_err(err)
}

/// Runs one `ffd client` command.
pub fn run(args: ClientArgs) -> Result<(), CliError> {
    if !(args.timeout_s.is_finite() && args.timeout_s > 0.0) {
        return Err(CliError::input("--timeout-s must be positive"));
    }
    let client = Client::builder()
        .prefix(&args.prefix)
        .client_id(args.client_id.unwrap_or_else(user_client_id))
        .timeout(Duration::from_secs_f64(args.timeout_s))
        .connect()
        .map_err(err)?;
    match args.command {
        ClientCommand::Status => {
            let ping = client.ping().map_err(err)?;
            let state = client.wait_state(Duration::from_secs(1)).map_err(err)?;
            let mut j = state_json(&state);
            j["lease_holder"] = serde_json::json!(ping.lease_holder);
            j["refusals"] = refusals_json(&ping.refusals);
            print_json(&j)
        }
        ClientCommand::Plan {
            object,
            pose,
            full_pose,
            repeat,
        } => {
            let object = ObjectName::new(&object).ok_or_else(|| {
                CliError::input(format!(
                    "{object:?}: an object name is 1..=64 bytes of [A-Za-z0-9_-]"
                ))
            })?;
            let pose = pose.map(|p| ObjectPoseHand {
                position_mm: [p[0], p[1], p[2]],
                rotation_wxyz: [p[3], p[4], p[5], p[6]],
            });
            let request = PlanRequest {
                object,
                pose,
                full_pose,
            };
            let mut round_trips_ms = Vec::new();
            let mut last = None;
            for _ in 0..repeat {
                let asked = std::time::Instant::now();
                last = Some(client.plan(&request).map_err(err)?);
                // The request to its answer (the planning, or the cache's or the database's
                // lookup).
                round_trips_ms.push(asked.elapsed().as_secs_f64() * 1e3);
            }
            let mut j = plan_json(&last.expect("repeat is at least 1"));
            j["round_trip_ms"] = round_trips_ms.last().copied().into();
            if repeat > 1 {
                j["round_trips_ms"] = round_trips_ms.into();
            }
            print_json(&j)
        }
        ClientCommand::Grasp { plan_id } => {
            ensure_lease(&client)?;
            let r = client.grasp(plan_id).map_err(err)?;
            print_json(&serde_json::json!({"plan_id": r.plan_id, "accepted": true}))
        }
        ClientCommand::Release => {
            ensure_lease(&client)?;
            client.release().map_err(err)?;
            print_json(&serde_json::json!({"released": true}))
        }
        ClientCommand::Abort => {
            client.abort().map_err(err)?;
            print_json(&serde_json::json!({"aborted": true}))
        }
        ClientCommand::Reset => {
            ensure_lease(&client)?;
            client.reset_fault().map_err(err)?;
            print_json(&serde_json::json!({"reset": true}))
        }
        ClientCommand::Orientation { gravity } => {
            ensure_lease(&client)?;
            client
                .set_orientation([gravity[0], gravity[1], gravity[2]])
                .map_err(err)?;
            print_json(&serde_json::json!({"gravity_hand": gravity}))
        }
        ClientCommand::Lease => {
            let r = client.acquire_lease().map_err(err)?;
            print_json(&serde_json::json!({"lease_holder": r.lease_holder}))
        }
        ClientCommand::Unlease => {
            let r = client.release_lease().map_err(err)?;
            print_json(&serde_json::json!({"lease_holder": r.lease_holder}))
        }
        ClientCommand::Watch { seconds, rate_hz } => {
            let start = Instant::now();
            let period = Duration::from_secs_f64(1.0 / rate_hz.clamp(0.1, 100.0));
            loop {
                let s = client.wait_state(Duration::from_secs(2)).map_err(err)?;
                let f = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                let forces: Vec<String> = (0..4)
                    .map(|i| {
                        format!(
                            "{:5.1}/{:5.1}",
                            f(s.force_mean_hand[i]),
                            f(s.force_ref_hand[i])
                        )
                    })
                    .collect();
                println!(
                    "{:9.3} s  {:8} {:22}  |f|/|f_ref| N: {}  d_min {:6.2} N  xi {:5.1} N  misses {}",
                    s.stamp_ns as f64 * 1e-9,
                    phase_name(s.phase),
                    reason_name(s.reason),
                    forces.join(" "),
                    if s.margin_min.is_finite() {
                        s.margin_min
                    } else {
                        f64::NAN
                    },
                    s.xi,
                    s.stats.deadline_misses
                );
                if seconds.is_some_and(|t| start.elapsed().as_secs_f64() >= t) {
                    return Ok(());
                }
                std::thread::sleep(period);
            }
        }
    }
}
