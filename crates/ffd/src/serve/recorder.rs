//! The recorder thread (the file format is [`crate::record`]'s).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use crate::record::{RecordError, Recording, RequestRecord, TickRecord};

use super::wall_ns;

/// The recorder thread: the RT thread's ticks (and the requests and plans) into the MCAP
/// file, until the RT thread has finished and its ring is empty.
pub(super) struct RecorderThread {
    pub recording: Recording,
    pub ticks: rtrb::Consumer<TickRecord>,
    pub requests: rtrb::Consumer<RequestRecord>,
    pub plans: mpsc::Receiver<serde_json::Value>,
}

impl RecorderThread {
    /// Writes until `rt_finished` and the ring is empty, then finishes the file.
    pub fn run(self, rt_finished: &AtomicBool) -> Result<(), RecordError> {
        let RecorderThread {
            recording: mut rec,
            mut ticks,
            mut requests,
            plans,
        } = self;
        loop {
            let mut n = 0;
            while let Ok(t) = ticks.pop() {
                // Requests travel in tick order; one whose tick was dropped from the ring is
                // dropped with it.
                let mut request = None;
                if t.has_request {
                    while let Ok(r) = requests.pop() {
                        if r.sequence >= t.feedback.sequence {
                            request = Some(r.request);
                            break;
                        }
                    }
                }
                rec.tick(&t, request.as_ref())?;
                n += 1;
            }
            while let Ok(p) = plans.try_recv() {
                rec.plan(wall_ns(), &p)?;
            }
            if n == 0 {
                if rt_finished.load(Ordering::Acquire) && ticks.is_empty() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(2));
            }
        }
        rec.finish()
    }
}
