//! The recorder thread (the file format is [`crate::record`]'s): the RT thread's ticks into
//! MCAP files that stay bounded. A file reaching `[recording] max_file_mb` is finished and
//! the next one begun with the controller's state, so that each replays on its own; beyond
//! `keep_files` the oldest is removed; below `min_free_mb` of free space (or on a write
//! error, a full disk) the recorder stops, says so once and counts the ticks it drops, while
//! the loop runs on.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use crate::foxglove::{PlanScene, Scene, TruthSource};
use crate::record::{FileFormat, Recording, RequestRecord, StateSnapshot, TickRecord};

use super::{SharedCounters, wall_ns};

/// Ticks written between two looks for plans and the simulator's truth.
const BATCH_TICKS: u64 = 256;

/// Ticks between two looks at the file's size and the free space (0.1 s at 1 kHz).
const CHECK_EVERY_TICKS: u64 = 100;

/// What the files are made of and where they go.
pub(super) struct FileSettings {
    /// The configured path, `{time}` replaced: the file itself, or the base of the rotating
    /// files' names.
    pub base_path: PathBuf,
    /// A file is finished at this size; 0 = one file.
    pub max_file_bytes: u64,
    /// Files of this run kept; 0 = all.
    pub keep_files: usize,
    /// The recorder stops below this much free space in the recording's directory.
    pub min_free_bytes: u64,
    pub format: FileFormat,
    pub config_text: String,
    pub hand_urdf: String,
}

impl FileSettings {
    /// File `k` (from 1) of a rotating recording: `<stem>-<k, 5 digits>-<start s>.mcap`
    /// beside the configured path (names sort in sequence order); without rotation, the path.
    pub fn path_of(&self, k: u64) -> PathBuf {
        if self.max_file_bytes == 0 {
            return self.base_path.clone();
        }
        let stem = self
            .base_path
            .file_stem()
            .map_or_else(|| "ffd".into(), |s| s.to_string_lossy().into_owned());
        let ext = self
            .base_path
            .extension()
            .map_or_else(|| "mcap".into(), |s| s.to_string_lossy().into_owned());
        let t = wall_ns() / 1_000_000_000;
        self.base_path
            .with_file_name(format!("{stem}-{k:05}-{t}.{ext}"))
    }

    pub fn create(&self, path: &Path) -> Result<Recording, crate::record::RecordError> {
        Recording::create(path, &self.format, &self.config_text, &self.hand_urdf)
    }
}

/// What the recorder did, for the daemon's last words.
#[derive(Clone, Debug, Default)]
pub struct RecorderReport {
    /// The files of this run still on disk, oldest first.
    pub files: Vec<PathBuf>,
    /// Files removed beyond `keep_files`.
    pub removed_files: u64,
    /// Ticks not recorded because the recorder had stopped.
    pub dropped_ticks: u64,
    /// Why the recorder stopped before the daemon did, if it did.
    pub stopped: Option<String>,
}

/// A plan for the recording: `/hand/plan` and the 3D view's part.
pub(super) struct PlanLog {
    pub json: serde_json::Value,
    pub scene: Arc<PlanScene>,
}

/// The recorder thread.
pub(super) struct RecorderThread<'a> {
    pub settings: FileSettings,
    /// The first file, created at start-up (so that a bad path fails the start).
    pub first: Recording,
    pub ticks: rtrb::Consumer<TickRecord>,
    pub requests: rtrb::Consumer<RequestRecord>,
    pub snapshots: rtrb::Consumer<StateSnapshot>,
    pub plans: mpsc::Receiver<PlanLog>,
    pub counters: &'a SharedCounters,
    /// The Foxglove channels' builder.
    pub scene: Scene,
    /// The simulator's truth for the part's pose, where one runs.
    pub truth: TruthSource<'a>,
}

struct Files {
    settings: FileSettings,
    scene: Scene,
    current: Option<Recording>,
    /// The next file's number.
    next: u64,
    report: RecorderReport,
    kept: VecDeque<PathBuf>,
    /// A new file was asked of the RT thread and has not begun yet.
    rotation_asked: bool,
}

impl Files {
    /// Stops recording: the file is finished as far as it goes, one message.
    fn stop(&mut self, why: String) {
        if let Some(rec) = self.current.take() {
            let _ = rec.finish();
        }
        eprintln!(
            "ffd: recorder stopped: {why}; the loop runs on, ticks from now on are not recorded"
        );
        self.report.stopped = Some(why);
    }

    /// Finishes the current file and begins the next with `snapshot`.
    fn rotate(&mut self, snapshot: &StateSnapshot) {
        self.rotation_asked = false;
        if let Some(rec) = self.current.take() {
            if let Err(e) = rec.finish() {
                self.stop(e.to_string());
                return;
            }
        }
        let path = self.settings.path_of(self.next);
        self.next += 1;
        match self.settings.create(&path) {
            Ok(rec) => {
                self.current = Some(rec);
                self.begin_file();
            }
            Err(e) => {
                self.stop(e.to_string());
                return;
            }
        }
        self.kept.push_back(path);
        let keep = self.settings.keep_files;
        while keep > 0 && self.kept.len() > keep {
            if let Some(old) = self.kept.pop_front() {
                if std::fs::remove_file(&old).is_ok() {
                    self.report.removed_files += 1;
                }
            }
        }
        self.write_snapshot(snapshot);
    }

    /// A file stands alone in Foxglove too: the URDF and the part again.
    fn begin_file(&mut self) {
        self.scene.resend_latched();
        if let Some(rec) = &mut self.current {
            if let Err(e) = rec.foxglove(wall_ns(), &[self.scene.robot_description()]) {
                self.stop(e.to_string());
            }
        }
    }

    /// Writes a tick, with the Foxglove channels on every few decimated ones.
    fn tick(&mut self, t: &TickRecord, request: Option<&ffctl::Request>) {
        let Some(rec) = &mut self.current else {
            self.report.dropped_ticks += 1;
            return;
        };
        let mut result = Ok(());
        if rec.next_is_foxglove() {
            let messages = self.scene.tick(t.wall_ns, &t.state);
            result = rec.foxglove(t.wall_ns, &messages);
        }
        if let Err(e) = result.and_then(|()| rec.tick(t, request)) {
            self.stop(e.to_string());
        }
    }

    fn write_snapshot(&mut self, snapshot: &StateSnapshot) {
        if let Some(rec) = &mut self.current {
            if let Err(e) = rec.snapshot(wall_ns(), snapshot) {
                self.stop(e.to_string());
            }
        }
    }

    /// The periodic look: free space first, then the file's size.
    fn check(&mut self, counters: &SharedCounters) {
        let Some(rec) = &self.current else {
            return;
        };
        let dir = rec
            .path()
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(Path::new("."))
            .to_path_buf();
        let size = rec.bytes_on_disk();
        if let Some(free) = free_bytes(&dir) {
            if free < self.settings.min_free_bytes {
                self.stop(format!(
                    "{} has {} MB free, below recording.min_free_mb = {}",
                    dir.display(),
                    free / 1_000_000,
                    self.settings.min_free_bytes / 1_000_000
                ));
                return;
            }
        }
        if self.settings.max_file_bytes > 0
            && size >= self.settings.max_file_bytes
            && !self.rotation_asked
        {
            self.rotation_asked = true;
            counters.snapshot_wanted.store(true, Ordering::Release);
        }
    }
}

/// Free bytes for an unprivileged writer in `dir` (statvfs), if it can be asked.
fn free_bytes(dir: &Path) -> Option<u64> {
    use std::os::unix::ffi::OsStrExt;
    let c = std::ffi::CString::new(dir.as_os_str().as_bytes()).ok()?;
    // SAFETY: statvfs(3) writes into the zeroed struct we own; the path is NUL-terminated.
    let mut s: libc::statvfs = unsafe { std::mem::zeroed() };
    if unsafe { libc::statvfs(c.as_ptr(), &mut s) } != 0 {
        return None;
    }
    Some(s.f_bavail as u64 * s.f_frsize as u64)
}

impl RecorderThread<'_> {
    /// Writes until `rt_finished` and the ring is empty, then finishes the file.
    pub fn run(self, rt_finished: &AtomicBool) -> RecorderReport {
        let RecorderThread {
            settings,
            first,
            mut ticks,
            mut requests,
            mut snapshots,
            plans,
            counters,
            scene,
            mut truth,
        } = self;
        let first_path = first.path().to_path_buf();
        let mut files = Files {
            settings,
            scene,
            current: Some(first),
            next: 2,
            report: RecorderReport::default(),
            kept: VecDeque::from([first_path]),
            rotation_asked: false,
        };
        files.begin_file();
        let mut first_snapshot = true;
        let mut since_check = 0;
        loop {
            let mut n = 0;
            // In batches, so that plans and the truth are taken in between even while the
            // ring never empties (a lockstep bus faster than the recorder).
            while n < BATCH_TICKS {
                let Ok(t) = ticks.pop() else {
                    break;
                };
                // A state due before this tick begins a file (the first goes into the first).
                if snapshots.peek().is_ok_and(|s| s.before_cycle <= t.cycle) {
                    if let Ok(s) = snapshots.pop() {
                        if std::mem::take(&mut first_snapshot) {
                            files.write_snapshot(&s);
                        } else if files.current.is_some() {
                            files.rotate(&s);
                        }
                    }
                }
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
                files.tick(&t, request.as_ref());
                n += 1;
                since_check += 1;
                if since_check >= CHECK_EVERY_TICKS {
                    since_check = 0;
                    files.check(counters);
                }
            }
            while let Ok(p) = plans.try_recv() {
                files.scene.add_plan(p.scene);
                if let Some(rec) = &mut files.current {
                    if let Err(e) = rec.plan(wall_ns(), &p.json) {
                        files.stop(e.to_string());
                    }
                }
            }
            if let Some(t) = truth.poll() {
                files.scene.set_truth(t);
            }
            if n == 0 {
                if rt_finished.load(Ordering::Acquire) && ticks.is_empty() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(2));
            }
        }
        if let Some(rec) = files.current.take() {
            if let Err(e) = rec.finish() {
                files.stop(e.to_string());
            }
        }
        files.report.files = files.kept.into_iter().filter(|p| p.exists()).collect();
        files.report
    }
}
