//! What the demo keeps while it runs: its steps with their outcome and least margin, and the
//! figures the verdict is made of.

use ffipc::reason::name as reason_name;
use ffipc::{HandState, SimTruth};

/// One step of the demo with its bus times.
#[derive(Clone, Debug)]
pub(super) struct Step {
    pub(super) name: String,
    pub(super) start_s: f64,
    pub(super) end_s: f64,
    pub(super) outcome: String,
    /// Least live margin d seen in this step while it counted (Hold, settled), N.
    pub(super) min_margin: f64,
    /// Why the step did not end ok: the controller's reason and the loop's figures then.
    pub(super) fault: Option<serde_json::Value>,
}

impl Step {
    pub(super) fn json(&self) -> serde_json::Value {
        let mut j = serde_json::json!({"name": self.name, "start": self.start_s, "end": self.end_s, "outcome": self.outcome});
        if self.min_margin.is_finite() {
            j["min_margin"] = serde_json::json!(self.min_margin);
        }
        if let Some(f) = &self.fault {
            j["fault"] = f.clone();
        }
        j
    }
}

/// The fault of a state: its reason and the loop figures at that moment.
pub(super) fn fault_json(s: &HandState) -> serde_json::Value {
    let st = &s.stats;
    serde_json::json!({
        "reason": reason_name(s.reason),
        "cycles": st.cycles,
        "deadline_misses": st.deadline_misses,
        "stale_frames": st.stale_frames,
        "duplicate_frames": st.duplicate_frames,
        "sequence_gaps": st.sequence_gaps,
        "max_cycle_us": st.max_cycle_ns as f64 * 1e-3,
        "max_period_error_us": st.max_jitter_ns as f64 * 1e-3,
        "publish_failures": st.publish_failures,
    })
}

pub(super) struct Progress {
    pub(super) steps: Vec<Step>,
    pub(super) json: bool,
}

impl Progress {
    pub(super) fn begin(&mut self, name: &str, t: f64) {
        if let Some(last) = self.steps.last_mut() {
            if last.outcome == "running" {
                last.end_s = t;
                last.outcome = "ok".into();
            }
        }
        if !self.json {
            println!("  {t:8.3} s  {name}");
        } else {
            eprintln!("ffd demo: {t:8.3} s  {name}");
        }
        self.steps.push(Step {
            name: name.into(),
            start_s: t,
            end_s: t,
            outcome: "running".into(),
            min_margin: f64::INFINITY,
            fault: None,
        });
    }

    /// The running step ends in a fault of `s`.
    pub(super) fn fault(&mut self, s: &HandState) {
        if let Some(last) = self.steps.last_mut() {
            if last.outcome == "running" {
                last.end_s = stamp_s(s);
                last.outcome = "fault".into();
                last.fault = Some(fault_json(s));
            }
        }
    }

    /// A margin sample of the running step.
    pub(super) fn margin(&mut self, d: f64) {
        if let Some(last) = self.steps.last_mut() {
            last.min_margin = last.min_margin.min(d);
        }
    }

    pub(super) fn end(&mut self, t: f64, outcome: &str) {
        if let Some(last) = self.steps.last_mut() {
            if last.outcome == "running" {
                last.end_s = t;
                last.outcome = outcome.into();
            }
        }
    }
}

/// What the run measured.
#[derive(Default)]
pub(super) struct Figures {
    pub(super) hold_samples: u64,
    pub(super) force_error_sum: f64,
    /// Σ over Hold of the whole estimate's error (internal and net parts), relative.
    pub(super) estimate_error_sum: f64,
    /// Σ over Hold of the true (simulator's) forces' error, relative, over `truth_samples`.
    pub(super) true_force_error_sum: f64,
    /// The Hold samples that had the simulator's truth.
    pub(super) truth_samples: u64,
    /// Per finger, Σ over those samples of |f_true − f_ref|, |f_true − f̂| and |f_ref|, N.
    pub(super) finger_true_error_sum: [f64; 4],
    pub(super) finger_estimate_vs_true_sum: [f64; 4],
    pub(super) finger_ref_sum: [f64; 4],
    pub(super) min_margin: f64,
    /// Least margin once the part is back on its seat (not judged), N.
    pub(super) put_down_min_margin: f64,
    pub(super) max_slip_mm: f64,
    pub(super) contact_slip_mm: f64,
    pub(super) max_drift_mm: f64,
    /// The held part's largest rotation in the hand from where it settled, degrees.
    pub(super) max_rotation_deg: f64,
    pub(super) lifted: bool,
    pub(super) last_state: Option<HandState>,
    pub(super) last_truth: Option<SimTruth>,
}

pub(super) fn stamp_s(s: &HandState) -> f64 {
    s.stamp_ns as f64 * 1e-9
}

pub(super) fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}
