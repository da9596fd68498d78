//! Connects to a running daemon, pings it and prints its latest state.
//!
//! ```sh
//! cargo run -p ffipc --example status -- [PREFIX]
//! ```
//!
//! With no daemon under the prefix it says so (exit 1).

use std::time::Duration;

use ffipc::Client;

fn main() -> std::process::ExitCode {
    let prefix = std::env::args()
        .nth(1)
        .unwrap_or_else(|| ffipc::DEFAULT_PREFIX.to_string());
    let client = match Client::builder()
        .prefix(&prefix)
        .timeout(Duration::from_secs(2))
        .connect()
    {
        Ok(c) => c,
        Err(e) => {
            eprintln!("status: {e}");
            return std::process::ExitCode::from(1);
        }
    };
    match client.ping() {
        Ok(p) => println!(
            "daemon under {prefix:?}: phase {}, reason {}, lease holder {:#x}",
            p.phase, p.reason, p.lease_holder
        ),
        Err(e) => {
            eprintln!("status: {e}");
            return std::process::ExitCode::from(1);
        }
    }
    match client.wait_state(Duration::from_secs(1)) {
        Ok(s) => {
            println!(
                "cycle {} at {:.3} s bus time, plan {}, least margin {:.2} N",
                s.sequence,
                s.stamp_ns as f64 * 1e-9,
                s.plan_id,
                s.margin_min
            );
            for i in 0..ffipc::FINGERS {
                let [x, y, z] = s.force_mean_hand[i];
                let [rx, ry, rz] = s.force_ref_hand[i];
                println!(
                    "  finger {i}: force ({x:6.2}, {y:6.2}, {z:6.2}) N, reference ({rx:6.2}, {ry:6.2}, {rz:6.2}) N, margin {:.2} N",
                    s.margin[i]
                );
            }
            println!(
                "  loop: {} cycles, {} deadline misses, {} stale, {} bad frames, {} bad requests",
                s.stats.cycles,
                s.stats.deadline_misses,
                s.stats.stale_frames,
                s.stats.bad_frames,
                s.stats.bad_requests
            );
        }
        Err(e) => println!("no state yet: {e}"),
    }
    std::process::ExitCode::SUCCESS
}
