//! The planner thread: ffgrasp's alternating optimisation for PLAN, and the force LP
//! re-solved for the current gravity while a grasp is held (its forces to the RT thread).

use std::collections::VecDeque;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use ffctl::{GraspTarget, MarginRows, Request};
use ffgrasp::{Contact, GraspProblem, GraspSettings, GraspSolver, Planner, PlannerSettings};
use ffipc::{ControlResponse, HandState, response_status};
use ffkin::{HandModel, Vec3};

use super::DaemonConfig;
use super::rt::RtMessage;
use crate::foxglove::PlanScene;

/// Jobs of the planner thread.
pub enum PlannerJob {
    /// PLAN.
    Plan {
        /// Id the plan gets.
        plan_id: u32,
        /// Library object.
        object: String,
        /// Starting pose.
        pose: Option<ffipc::ObjectPoseHand>,
        /// Optimise the full pose.
        full_pose: bool,
    },
    /// The plan being executed (its LP follows gravity), or none.
    Activate(Option<Arc<ExecutablePlan>>),
    /// New gravity in Σh.
    Gravity([f64; 3]),
}

/// A finished plan.
pub struct PlanDone {
    /// Its id.
    pub plan_id: u32,
    /// The plan, or (response status, reason).
    pub result: Result<Arc<ExecutablePlan>, (u32, String)>,
}

/// Plans the planner thread keeps for a PLAN of the same part again, the least recently used
/// dropped beyond.
pub const PLAN_CACHE_ENTRIES: usize = 16;

/// What a plan depends on besides the daemon's settings (fixed while it runs): the part's
/// content digest (`ffgrasp::ObjectModel::content_digest`), the starting pose's bits, and
/// `full_pose`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct PlanKey {
    digest: [u8; 32],
    pose: Option<[u64; 7]>,
    full_pose: bool,
}

impl PlanKey {
    fn new(
        objects: &Path,
        object: &str,
        pose: Option<ffipc::ObjectPoseHand>,
        full_pose: bool,
    ) -> Option<Self> {
        let digest = super::config::object_digest(object, objects).ok()?;
        let pose = pose.map(|p| {
            let mut bits = [0u64; 7];
            for (b, x) in bits
                .iter_mut()
                .zip(p.position_mm.iter().chain(&p.rotation_wxyz))
            {
                *b = x.to_bits();
            }
            bits
        });
        Some(Self {
            digest,
            pose,
            full_pose,
        })
    }
}

/// A plan the daemon can execute.
#[derive(Clone)]
pub struct ExecutablePlan {
    /// Id.
    pub plan_id: u32,
    /// The controller's target.
    pub target: GraspTarget,
    /// The LP's contacts (fixed while the hand turns).
    pub contacts: [Contact; 4],
    /// Object mass, kg.
    pub mass_kg: f64,
    /// Centre of mass in Σh, mm.
    pub com: Vec3,
    /// Cone edges K.
    pub edges: usize,
    /// The response's plan fields.
    pub response: ControlResponse,
    /// For the recording.
    pub json: serde_json::Value,
    /// For the 3D view (the recording's Foxglove channels and the live view).
    pub scene: Arc<PlanScene>,
}

/// Where PLAN's answer came from (the response's message `source: <name>`, the JSON's
/// `source`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlanSource {
    /// Planned for this request.
    Planned,
    /// The plan cache: the same part content, pose and options planned before.
    Cache,
    /// The grasp database loaded at start-up (`[planner] database`).
    Database,
}

impl PlanSource {
    /// Its name on the wire and in the JSON.
    pub fn name(self) -> &'static str {
        match self {
            Self::Planned => "planned",
            Self::Cache => "cache",
            Self::Database => "database",
        }
    }
}

impl ExecutablePlan {
    /// The same plan under the id `plan_id`, answered from `source`.
    fn answered_as(&self, plan_id: u32, source: PlanSource) -> Self {
        let mut p = self.clone();
        p.plan_id = plan_id;
        p.target.plan_id = plan_id;
        p.response.plan_id = plan_id;
        p.response.message = ffipc::fixed_str_lossy(&format!("source: {}", source.name()));
        p.json["plan_id"] = plan_id.into();
        p.json["source"] = source.name().into();
        p.scene = Arc::new(PlanScene {
            plan_id,
            ..(*self.scene).clone()
        });
        p
    }

    /// The plan `e` of `object` (named `name` in PLAN) with the LP it was scored with: no IK
    /// or LP runs again. `extra` adds to the recording's JSON.
    fn new(
        plan_id: u32,
        name: &str,
        object: &ffgrasp::ObjectModel,
        e: &ffgrasp::Evaluation,
        lp: ffgrasp::OptimumLp,
        extra: serde_json::Value,
        source: PlanSource,
    ) -> Self {
        let polyhedra = lp
            .polyhedra
            .map(|p| MarginRows::from_rows((0..p.len()).map(|l| (*p.a(l), p.b(l)))));
        let target = GraspTarget {
            plan_id,
            q_s_mm: e.config.pose.q_s_mm,
            contacts_hand: e.contacts_hand,
            normals_hand: e.normals_hand,
            forces_hand: e.forces,
            polyhedra,
            contact_joints: Some(e.q),
        };
        let (xi, xi_eq) = e.disturbance.map_or((0.0, 0.0), |d| (d.xi, d.xi_eq));
        let q = nalgebra::UnitQuaternion::from_rotation_matrix(&e.config.pose.r_hm);
        let v = |x: &Vec3| [x.x, x.y, x.z];
        let response = ControlResponse {
            plan_id,
            d_min: e.d_min,
            xi,
            xi_eq,
            q_s_mm: e.config.pose.q_s_mm,
            object_position_mm: v(&e.config.pose.p_m),
            object_rotation_wxyz: [q.w, q.i, q.j, q.k],
            contacts_hand_mm: e.contacts_hand.map(|c| v(&c)),
            normals_hand: e.normals_hand.map(|c| v(&c)),
            forces_hand: e.forces.map(|c| v(&c)),
            message: ffipc::fixed_str_lossy(&format!("source: {}", source.name())),
            ..ControlResponse::default()
        };
        let mut json = serde_json::json!({
            "plan_id": plan_id, "object": name, "d_min": e.d_min, "robust_margin": e.robust_margin,
            "xi": xi, "xi_eq": xi_eq, "q_s": e.config.pose.q_s_mm, "p_m": v(&e.config.pose.p_m),
            "contacts_hand": e.contacts_hand.map(|c| v(&c)), "forces_hand": e.forces.map(|c| v(&c)),
            "source": source.name(),
        });
        if let (Some(j), Some(extra)) = (json.as_object_mut(), extra.as_object()) {
            j.extend(extra.clone());
        }
        let scene = Arc::new(PlanScene::new(
            plan_id,
            object,
            &e.config.pose,
            e.contacts_hand.map(|c| v(&c)),
            e.normals_hand.map(|c| v(&c)),
        ));
        Self {
            scene,
            plan_id,
            target,
            contacts: lp.contacts,
            mass_kg: object.mass_kg,
            com: e.config.pose.p_m,
            edges: object.edges,
            response,
            json,
        }
    }
}

/// The grasp database the daemon serves (`[planner] database`, written by `ffd
/// plan-catalogue --db`): each stored part's plan made executable at start-up, by its
/// content digest, or the planner's refusal of it. It answers a PLAN of a part with that
/// content, whatever library its name finds it in, without a pose or `full_pose` (as the
/// catalogue planned it).
#[derive(Default)]
pub struct PlanDatabase {
    plans: std::collections::HashMap<[u8; 32], Result<ExecutablePlan, String>>,
}

impl PlanDatabase {
    /// Reads the database at `path` (refused when planned by another version, hand or
    /// settings: [`crate::grasp_db::read`]) and solves each stored plan again with `hand`
    /// and `settings` (one evaluation per part, the LP the daemon then follows gravity with),
    /// refused when one no longer gives its stored d_min. A part whose file is gone or no
    /// longer has the stored content is left out (PLAN plans it) and named in the second
    /// value, one line each.
    pub fn load(
        path: &Path,
        hand: &HandModel,
        settings: &PlannerSettings,
    ) -> Result<(Self, Vec<String>), crate::grasp_db::DatabaseError> {
        use crate::grasp_db::{DatabaseError, StoredOutcome};
        let mut db = Self::default();
        let mut left_out = Vec::new();
        for part in crate::grasp_db::read(path, hand, settings)? {
            let spec = part.file.to_str().unwrap_or_default();
            let current = ffgrasp::ObjectModel::content_digest(spec, None);
            if current.as_ref().ok() != Some(&part.digest) {
                left_out.push(match current {
                    Err(e) => format!("{}: {e}", part.name),
                    Ok(_) => format!(
                        "{}: {} changed since it was planned",
                        part.name,
                        part.file.display()
                    ),
                });
                continue;
            }
            let answer = match part.outcome {
                StoredOutcome::Refused(reason) => Err(reason),
                StoredOutcome::Planned { config, d_min } => {
                    let disagrees = |here: f64| DatabaseError::Disagrees {
                        path: path.to_path_buf(),
                        part: part.name.clone(),
                        here,
                        stored: d_min,
                    };
                    let object =
                        ffgrasp::ObjectModel::load(&part.file).map_err(|_| disagrees(f64::NAN))?;
                    let (e, lp) = Planner::new(hand, &object, *settings)
                        .solve(&config)
                        .map_err(|_| disagrees(f64::NAN))?;
                    if (e.d_min - d_min).abs() > 1e-9 * d_min.abs().max(1.0) {
                        return Err(disagrees(e.d_min));
                    }
                    Ok(ExecutablePlan::new(
                        0,
                        &part.name,
                        &object,
                        &e,
                        lp,
                        serde_json::Value::Null,
                        PlanSource::Database,
                    ))
                }
            };
            db.plans.insert(part.digest, answer);
        }
        Ok((db, left_out))
    }

    /// Parts stored: (planned, refused).
    pub fn len(&self) -> (usize, usize) {
        let planned = self.plans.values().filter(|p| p.is_ok()).count();
        (planned, self.plans.len() - planned)
    }

    fn get(&self, digest: &[u8; 32]) -> Option<&Result<ExecutablePlan, String>> {
        self.plans.get(digest)
    }
}

pub(super) fn plan_object(
    hand: &HandModel,
    objects: &Path,
    plan_id: u32,
    name: &str,
    pose: Option<ffipc::ObjectPoseHand>,
    full_pose: bool,
    settings: PlannerSettings,
) -> Result<ExecutablePlan, (u32, String)> {
    // $FFHAND_OBJECTS, the `objects` directory, then the shipped parts (in the binary).
    let libraries = super::config::object_libraries(objects);
    let in_a_library = libraries
        .iter()
        .any(|d| d.join(format!("{name}.toml")).is_file());
    if !in_a_library && !ffgrasp::shipped_names().any(|n| n == name) {
        return Err((
            response_status::UNKNOWN_OBJECT,
            format!(
                "no object {name:?} in {} nor among the built-in parts",
                libraries
                    .iter()
                    .map(|d| d.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ));
    }
    let mut object = super::config::resolve_object(name, objects)
        .map_err(|e| (response_status::INTERNAL, e.to_string()))?;
    let mut settings = PlannerSettings {
        full_pose,
        ..settings
    };
    if let Some(p) = pose {
        let [w, x, y, z] = p.rotation_wxyz;
        let r_hm = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z))
            .to_rotation_matrix();
        // The hand-written start, moved to where the part is; the synthesis keeps the part
        // as it lies.
        if let Some(start) = &mut object.initial {
            start.pose.p_m = Vec3::from(p.position_mm);
            start.pose.r_hm = r_hm;
        }
        settings.synthesis.orientation = Some(r_hm);
    }
    let plan = Planner::new(hand, &object, settings)
        .plan()
        .map_err(|e| (response_status::PLAN_FAILED, e.to_string()))?;
    let extra = serde_json::json!({
        "initial_d_min": plan.initial.d_min,
        "iterations": plan.iterations,
        "evaluations": plan.evaluations,
    });
    Ok(ExecutablePlan::new(
        plan_id,
        name,
        &object,
        &plan.optimal,
        plan.optimum_lp,
        extra,
        PlanSource::Planned,
    ))
}

/// The planner thread: ffgrasp's plan for each PLAN, and while a grasp is held the force
/// LP re-solved with its contacts fixed whenever gravity turns — on a real-time bus every
/// `replan_hz` of the wall clock, on a lockstep bus at the bus times the RT thread hands it
/// (`lockstep_due`), the RT thread waiting for the answer: the re-solves then fall on the same
/// cycles every run, however loaded the machine.
pub(super) struct PlannerThread<'a> {
    pub hand: &'a HandModel,
    pub cfg: &'a DaemonConfig,
    /// The grasp database (empty without `[planner] database`).
    pub database: &'a PlanDatabase,
    /// The RT thread's latest state, in process.
    pub status: rtrb::Consumer<HandState>,
    /// Lockstep: the states of the cycles whose re-solve is due (the RT thread waits for
    /// `SharedCounters::resolved_stamp` to pass each one's stamp).
    pub lockstep_due: rtrb::Consumer<HandState>,
    pub counters: &'a super::SharedCounters,
    pub jobs: mpsc::Receiver<PlannerJob>,
    pub done: mpsc::Sender<PlanDone>,
    pub to_rt: rtrb::Producer<RtMessage>,
}

/// How often the planner looks for a lockstep cycle's re-solve once it has seen one.
const LOCKSTEP_POLL: Duration = Duration::from_micros(50);

/// The planner's state between jobs: the plan executed, the gravity it follows, the solver.
struct Follower<'a> {
    hand: &'a HandModel,
    cfg: &'a DaemonConfig,
    done: mpsc::Sender<PlanDone>,
    min_angle: f64,
    gravity: Vec3,
    active: Option<Arc<ExecutablePlan>>,
    solver: Option<(usize, GraspSolver)>,
    solved_for: Option<Vec3>,
    /// Plans made, least recently used first (at most [`PLAN_CACHE_ENTRIES`]).
    cache: VecDeque<(PlanKey, Arc<ExecutablePlan>)>,
    database: &'a PlanDatabase,
}

impl Follower<'_> {
    fn job(&mut self, job: PlannerJob) {
        match job {
            PlannerJob::Plan {
                plan_id,
                object,
                pose,
                full_pose,
            } => {
                // A part already planned with the same content, pose and options is answered
                // from the cache, one the grasp database holds (as the catalogue planned it:
                // no pose, no full_pose) from there; one whose files cannot be read is
                // planned (and refused with the reason there).
                let key = PlanKey::new(&self.cfg.objects, &object, pose, full_pose);
                let hit = key.and_then(|k| self.cache.iter().position(|(c, _)| *c == k));
                let stored = key
                    .filter(|k| k.pose.is_none() && !k.full_pose)
                    .and_then(|k| self.database.get(&k.digest));
                let result = match (hit, stored) {
                    (Some(i), _) => {
                        let entry = self.cache.remove(i).expect("found");
                        let plan = Arc::new(entry.1.answered_as(plan_id, PlanSource::Cache));
                        self.cache.push_back(entry);
                        Ok(plan)
                    }
                    (None, Some(Ok(plan))) => {
                        Ok(Arc::new(plan.answered_as(plan_id, PlanSource::Database)))
                    }
                    (None, Some(Err(reason))) => {
                        Err((response_status::PLAN_FAILED, reason.clone()))
                    }
                    (None, None) => plan_object(
                        self.hand,
                        &self.cfg.objects,
                        plan_id,
                        &object,
                        pose,
                        full_pose,
                        self.cfg.planner.planner_settings(&self.cfg.controller),
                    )
                    .map(Arc::new),
                };
                if let (None, None, Some(k), Ok(plan)) = (hit, stored, key, &result) {
                    if self.cache.len() == PLAN_CACHE_ENTRIES {
                        self.cache.pop_front();
                    }
                    self.cache.push_back((k, plan.clone()));
                }
                let _ = self.done.send(PlanDone { plan_id, result });
            }
            PlannerJob::Activate(p) => {
                self.active = p;
                self.solved_for = None;
            }
            PlannerJob::Gravity(g) => self.gravity = Vec3::from(g),
        }
    }

    /// The force LP at `gravity` for the active plan while `latest` holds it, if gravity
    /// turned since the last solve: its forces and ξ to the RT thread.
    fn follow(&mut self, latest: &HandState, gravity: Vec3, to_rt: &mut rtrb::Producer<RtMessage>) {
        let Some(plan) = &self.active else {
            return;
        };
        let holding = latest.plan_id == plan.plan_id
            && (latest.phase == ffipc::phase::SQUEEZE || latest.phase == ffipc::phase::HOLD);
        let min_angle = self.min_angle;
        let turned = self.solved_for.is_none_or(|g: Vec3| {
            let c = g.dot(&gravity) / (g.norm() * gravity.norm()).max(1e-12);
            c.clamp(-1.0, 1.0).acos() > min_angle
                || (g.norm() - gravity.norm()).abs() > 0.01 * g.norm().max(1e-9)
        });
        if !holding || !turned {
            return;
        }
        let s = match &mut self.solver {
            Some((k, s)) if *k == plan.edges => s,
            _ => {
                let Ok(settings) = GraspSettings::builder().edges(plan.edges).build() else {
                    return;
                };
                &mut self
                    .solver
                    .insert((plan.edges, GraspSolver::new(settings)))
                    .1
            }
        };
        let problem = GraspProblem {
            mass_kg: plan.mass_kg,
            gravity_mps2: gravity,
            com: plan.com,
            contacts: &plan.contacts,
        };
        if let Ok(sol) = s.solve(&problem) {
            if sol.status != ffgrasp::GraspStatus::Infeasible {
                let mut forces = [Vec3::zeros(); 4];
                forces.copy_from_slice(sol.forces());
                let xi = sol.disturbance.map_or(0.0, |d| d.xi);
                if to_rt
                    .push(RtMessage::Request(Request::UpdateForces(forces)))
                    .is_ok()
                {
                    let _ = to_rt.push(RtMessage::Xi(xi));
                    self.solved_for = Some(gravity);
                }
            }
        }
    }
}

impl PlannerThread<'_> {
    /// Plans and follows gravity until `stop`.
    pub fn run(self, stop: &AtomicBool) {
        let PlannerThread {
            hand,
            cfg,
            database,
            mut status,
            mut lockstep_due,
            counters,
            jobs,
            done,
            mut to_rt,
        } = self;
        let period = Duration::from_secs_f64(1.0 / cfg.planner.replan_hz);
        let mut f = Follower {
            hand,
            cfg,
            done,
            min_angle: cfg.planner.replan_min_angle_deg.to_radians(),
            gravity: Vec3::from(cfg.gravity_hand_mps2),
            active: None,
            solver: None,
            solved_for: None,
            cache: VecDeque::new(),
            database,
        };
        let mut latest = HandState::default();
        let mut next = Instant::now();
        let mut lockstep = false;
        while !stop.load(Ordering::Acquire) {
            // Lockstep: each due cycle's re-solve, with every job sent before it (the
            // client's GRASP, a new gravity: they were answered before the bus went on) and
            // the gravity that cycle ran with.
            while let Ok(state) = lockstep_due.pop() {
                lockstep = true;
                while let Ok(job) = jobs.try_recv() {
                    f.job(job);
                }
                f.follow(&state, Vec3::from(state.gravity_hand_mps2), &mut to_rt);
                counters
                    .resolved_stamp
                    .store(state.stamp_ns + 1, Ordering::Release);
            }
            let wait = if lockstep {
                LOCKSTEP_POLL
            } else {
                next.saturating_duration_since(Instant::now())
            };
            match jobs.recv_timeout(wait) {
                Ok(job) => {
                    f.job(job);
                    continue;
                }
                Err(mpsc::RecvTimeoutError::Timeout) => {}
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            }
            if lockstep {
                // Keep the ring of states empty: the due ring carries what counts.
                super::control::newest(&mut status, &mut latest);
                continue;
            }
            next = Instant::now() + period;
            super::control::newest(&mut status, &mut latest);
            let gravity = f.gravity;
            f.follow(&latest, gravity, &mut to_rt);
        }
        // Stopped: no lockstep tick waits for this thread any more.
        counters.resolved_stamp.store(u64::MAX, Ordering::Release);
    }
}
