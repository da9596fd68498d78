//! The grasp for people, in Foxglove's well-known messages: the hand's links as
//! `foxglove.FrameTransforms` (ffkin's URDF, the bus's joint values), the part as a model in its
//! own frame (the simulator's truth where there is one, the plan's pose otherwise), each
//! finger's estimated and reference force as arrows, the planned contacts with their friction
//! cones, and the URDF itself on `/robot_description`.
//!
//! Encoding: JSON, checked against the official JSON schemas of `@foxglove/schemas`, which ffd
//! embeds (`crates/ffd/schemas/`, written by `tools/foxglove/export-schemas.mjs`). The
//! recording ([`crate::record`]) and the live view ([`live`]) send the same messages, built
//! here, outside the RT thread.
//!
//! | topic | schema | when |
//! |---|---|---|
//! | `/tf` | `foxglove.FrameTransforms` | every 4th decimated tick (25 Hz at 1 kHz): every URDF joint, and `hand` → `part` |
//! | `/hand/scene` | `foxglove.SceneUpdate` | with `/tf`: entity `forces` (arrows), entity `contacts` (planned contacts, friction cones) |
//! | `/part/scene` | `foxglove.SceneUpdate` | when the part's plan changes and at a file's start: entity `part`, the mesh as a binary STL model in frame `part` |
//! | `/robot_description` | `std_msgs/String` | at a file's start (and once per live viewer): the hand URDF, for Foxglove's URDF layer |
//! | `/hand/plot` | `ffhand.Plot` | with `/tf`: the numbers worth a plot — each finger's force error ‖f̂ − f_ref‖ (N) and their sum relative to Σ‖f_ref‖ (%), the live margins d (N, eq. 46; null where no polyhedron), their least, ξ |

pub mod live;
mod tree;

use std::collections::HashMap;
use std::sync::Arc;

use base64::Engine as _;
use ffipc::{FINGERS, HandState, SimTruth};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use serde_json::{Value, json};

pub use tree::{HandTree, M_PER_MM};

/// `foxglove.FrameTransforms`.
pub const TOPIC_TF: &str = "/tf";
/// `foxglove.SceneUpdate`: forces, planned contacts, friction cones.
pub const TOPIC_HAND_SCENE: &str = "/hand/scene";
/// `foxglove.SceneUpdate`: the part's mesh.
pub const TOPIC_PART_SCENE: &str = "/part/scene";
/// `std_msgs/String`: the hand URDF.
pub const TOPIC_ROBOT_DESCRIPTION: &str = "/robot_description";
/// `ffhand.Plot`: force errors and margins as plain numbers.
pub const TOPIC_PLOT: &str = "/hand/plot";

/// The frame of the hand (the URDF's root link).
pub const HAND_FRAME: &str = "hand";
/// The part's frame: origin at its centre of mass (ffgrasp's Σm).
pub const PART_FRAME: &str = "part";

/// Length of a force arrow per newton, m/N (4 mm/N: 10 N reads as 40 mm beside a 150 mm
/// finger).
pub const ARROW_M_PER_N: f64 = 0.004;
/// Slant length of a drawn friction cone, m (its height is this · cos atan μ: a cone of
/// the paper's μ = 2.86 is 5 mm high and 14 mm wide).
pub const CONE_SLANT_M: f64 = 0.015;
/// Forces below this are not drawn, N.
const MIN_DRAWN_FORCE_N: f64 = 0.05;

/// The simulator's truth for the part's pose, where a simulator runs on the daemon's prefix:
/// opened when it appears (looked for once a second), read for people only — the controller
/// never sees it.
pub struct TruthSource<'a> {
    node: &'a ffipc::IpcNode,
    names: &'a ffipc::ServiceNames,
    subscriber: Option<ffipc::TruthSubscriber>,
    next_look: std::time::Instant,
    bad: u64,
}

impl<'a> TruthSource<'a> {
    /// Looks for `<prefix>/sim/truth` on `node`.
    pub fn new(node: &'a ffipc::IpcNode, names: &'a ffipc::ServiceNames) -> Self {
        Self {
            node,
            names,
            subscriber: None,
            next_look: std::time::Instant::now(),
            bad: 0,
        }
    }

    /// The newest truth since the last call, if a simulator publishes one.
    pub fn poll(&mut self) -> Option<SimTruth> {
        if self.subscriber.is_none() {
            let now = std::time::Instant::now();
            if now < self.next_look {
                return None;
            }
            self.next_look = now + std::time::Duration::from_secs(1);
            self.subscriber = ffipc::TruthSubscriber::existing(self.node, self.names).ok();
        }
        self.subscriber
            .as_ref()?
            .latest(&mut self.bad)
            .ok()
            .flatten()
    }
}

/// The official JSON schema of `foxglove.FrameTransforms` (@foxglove/schemas).
pub const FRAME_TRANSFORMS_SCHEMA: &str =
    include_str!("../../schemas/foxglove.FrameTransforms.json");
/// The official JSON schema of `foxglove.SceneUpdate` (@foxglove/schemas).
pub const SCENE_UPDATE_SCHEMA: &str = include_str!("../../schemas/foxglove.SceneUpdate.json");
/// `std_msgs/String` as a JSON schema (the name Foxglove's URDF layer subscribes to).
pub const STRING_SCHEMA: &str = r#"{"title":"std_msgs/String","type":"object","properties":{"data":{"type":"string"}},"required":["data"]}"#;

/// `ffhand.Plot`.
pub const PLOT_SCHEMA: &str = r#"{"title":"ffhand.Plot","type":"object","properties":{"force_error_n":{"type":"array","items":{"type":["number","null"]}},"force_error_pct":{"type":["number","null"]},"margin_n":{"type":"array","items":{"type":["number","null"]}},"margin_min_n":{"type":["number","null"]},"xi_n":{"type":["number","null"]}}}"#;

/// A channel of Foxglove messages: topic, schema name, JSON schema.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ChannelSpec {
    /// Topic.
    pub topic: &'static str,
    /// Schema name.
    pub schema_name: &'static str,
    /// JSON schema text.
    pub schema: &'static str,
}

/// Every Foxglove channel, in the order of the table above.
pub const CHANNELS: [ChannelSpec; 5] = [
    ChannelSpec {
        topic: TOPIC_TF,
        schema_name: "foxglove.FrameTransforms",
        schema: FRAME_TRANSFORMS_SCHEMA,
    },
    ChannelSpec {
        topic: TOPIC_HAND_SCENE,
        schema_name: "foxglove.SceneUpdate",
        schema: SCENE_UPDATE_SCHEMA,
    },
    ChannelSpec {
        topic: TOPIC_PART_SCENE,
        schema_name: "foxglove.SceneUpdate",
        schema: SCENE_UPDATE_SCHEMA,
    },
    ChannelSpec {
        topic: TOPIC_ROBOT_DESCRIPTION,
        schema_name: "std_msgs/String",
        schema: STRING_SCHEMA,
    },
    ChannelSpec {
        topic: TOPIC_PLOT,
        schema_name: "ffhand.Plot",
        schema: PLOT_SCHEMA,
    },
];

/// Index of a topic in [`CHANNELS`].
pub fn channel_index(topic: &str) -> Option<usize> {
    CHANNELS.iter().position(|c| c.topic == topic)
}

/// What the 3D view shows of a plan, made once per plan by the planner thread.
#[derive(Clone, Debug)]
pub struct PlanScene {
    /// The plan.
    pub plan_id: u32,
    /// The part's name.
    pub object: String,
    /// Friction coefficient of the plan's contacts.
    pub mu: f64,
    /// The part's centre of mass in the hand frame, mm.
    pub object_position_mm: [f64; 3],
    /// Its orientation, hand ← part.
    pub object_rotation: UnitQuaternion<f64>,
    /// Planned contacts, hand frame, mm.
    pub contacts_hand_mm: [[f64; 3]; FINGERS],
    /// Inward contact normals, hand frame.
    pub normals_hand: [[f64; 3]; FINGERS],
    /// The part's mesh as a binary STL in metres, part frame, base64; `None` for a part
    /// without a mesh. Shared: a plan answered again (cache, database) copies megabytes of a
    /// large mesh otherwise.
    pub mesh_stl_base64: Option<std::sync::Arc<str>>,
}

impl PlanScene {
    /// The scene of a plan of `object` at `pose`.
    pub fn new(
        plan_id: u32,
        object: &ffgrasp::ObjectModel,
        pose: &ffgrasp::ObjectPose,
        contacts_hand_mm: [[f64; 3]; FINGERS],
        normals_hand: [[f64; 3]; FINGERS],
    ) -> Self {
        let p = pose.p_m;
        Self {
            plan_id,
            object: object.name.clone(),
            mu: object.mu,
            object_position_mm: [p.x, p.y, p.z],
            object_rotation: UnitQuaternion::from_rotation_matrix(&pose.r_hm),
            contacts_hand_mm,
            normals_hand,
            mesh_stl_base64: object.mesh.as_ref().map(|m| {
                base64::engine::general_purpose::STANDARD
                    .encode(binary_stl_m(m))
                    .into()
            }),
        }
    }
}

/// Triangles of the part's drawn model at most: the door mirror's 80 000 would be 5.5 MB in
/// every recording file; 6000 are 0.4 MB and look the same at a viewer's distance.
pub const MAX_DRAWN_TRIANGLES: usize = 6000;

/// A mesh for drawing: vertex clustering on a grid (each cell's vertices merged into their
/// mean, triangles that collapse dropped), the cell doubled from 0.5 mm until at most
/// [`MAX_DRAWN_TRIANGLES`] remain. Vertices in mm.
fn drawn_mesh(mesh: &parry3d_f64::shape::TriMesh) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let vertices: Vec<[f64; 3]> = mesh.vertices().iter().map(|v| [v.x, v.y, v.z]).collect();
    let triangles: Vec<[u32; 3]> = mesh.indices().to_vec();
    if triangles.len() <= MAX_DRAWN_TRIANGLES {
        return (vertices, triangles);
    }
    let mut cell_mm = 0.5;
    loop {
        let mut cells: HashMap<[i64; 3], u32> = HashMap::new();
        let mut sums: Vec<([f64; 3], f64)> = Vec::new();
        let index: Vec<u32> = vertices
            .iter()
            .map(|v| {
                let key = v.map(|x| (x / cell_mm).floor() as i64);
                let k = *cells.entry(key).or_insert_with(|| {
                    sums.push(([0.0; 3], 0.0));
                    sums.len() as u32 - 1
                });
                let s = &mut sums[k as usize];
                (0..3).for_each(|i| s.0[i] += v[i]);
                s.1 += 1.0;
                k
            })
            .collect();
        let mut seen = std::collections::HashSet::new();
        let kept: Vec<[u32; 3]> = triangles
            .iter()
            .map(|t| t.map(|i| index[i as usize]))
            .filter(|[a, b, c]| a != b && b != c && a != c)
            .filter(|t| {
                let mut key = *t;
                key.sort_unstable();
                seen.insert(key)
            })
            .collect();
        if kept.len() <= MAX_DRAWN_TRIANGLES {
            let merged = sums.iter().map(|(s, n)| s.map(|x| x / n)).collect();
            return (merged, kept);
        }
        cell_mm *= 2.0;
    }
}

/// A parry mesh (mm), as drawn ([`drawn_mesh`]), as binary STL in metres: 80-byte header,
/// u32 count, per triangle the normal and three vertices (f32) and a u16 0.
fn binary_stl_m(mesh: &parry3d_f64::shape::TriMesh) -> Vec<u8> {
    let (vertices, triangles) = drawn_mesh(mesh);
    let mut out = Vec::with_capacity(84 + 50 * triangles.len());
    let mut header = [0u8; 80];
    header[..13].copy_from_slice(b"ffhand part m");
    out.extend_from_slice(&header);
    out.extend_from_slice(&(triangles.len() as u32).to_le_bytes());
    for t in triangles {
        let [a, b, c] = t.map(|i| Vector3::from(vertices[i as usize]) * M_PER_MM);
        let n = (b - a)
            .cross(&(c - a))
            .try_normalize(0.0)
            .unwrap_or_default();
        for v in [n, a, b, c] {
            for x in [v.x, v.y, v.z] {
                out.extend_from_slice(&(x as f32).to_le_bytes());
            }
        }
        out.extend_from_slice(&0u16.to_le_bytes());
    }
    out
}

/// `{sec, nsec}` of ns since the epoch.
fn stamp(ns: u64) -> Value {
    json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000})
}

fn vec3(v: &Vector3<f64>) -> Value {
    json!({"x": v.x, "y": v.y, "z": v.z})
}

fn quat(q: &UnitQuaternion<f64>) -> Value {
    json!({"x": q.i, "y": q.j, "z": q.k, "w": q.w})
}

fn pose(p: &Isometry3<f64>) -> Value {
    json!({"position": vec3(&p.translation.vector), "orientation": quat(&p.rotation)})
}

fn color(r: f64, g: f64, b: f64, a: f64) -> Value {
    json!({"r": r, "g": g, "b": b, "a": a})
}

/// A rotation taking +x (or +z for `from_z`) onto `d`.
fn turn_onto(d: &Vector3<f64>, from: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(from, d).unwrap_or_else(|| {
        // Antiparallel: half a turn about any axis normal to `from`.
        let normal = if from.x.abs() < 0.9 {
            Vector3::x_axis()
        } else {
            Vector3::y_axis()
        };
        UnitQuaternion::from_axis_angle(&normal, std::f64::consts::PI)
    })
}

/// A `foxglove.SceneEntity` with the given primitives (every list the schema requires).
fn entity(ns: u64, frame: &str, id: &str, primitives: &[(&str, Vec<Value>)]) -> Value {
    let mut e = json!({
        "timestamp": stamp(ns), "frame_id": frame, "id": id,
        "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": true, "metadata": [],
        "arrows": [], "cubes": [], "spheres": [], "cylinders": [], "lines": [],
        "triangles": [], "texts": [], "models": [],
    });
    for (kind, list) in primitives {
        e[*kind] = Value::Array(list.clone());
    }
    e
}

/// An arrow from `tail_m` along `force_n`, scaled by [`ARROW_M_PER_N`].
fn force_arrow(tail_m: &Vector3<f64>, force_n: &Vector3<f64>, rgba: Value) -> Value {
    let length = force_n.norm() * ARROW_M_PER_N;
    let head = (0.3 * length).min(0.008);
    let q = turn_onto(force_n, &Vector3::x());
    json!({
        "pose": pose(&Isometry3::from_parts(Translation3::from(*tail_m), q)),
        "shaft_length": length - head, "shaft_diameter": 0.002,
        "head_length": head, "head_diameter": 0.005, "color": rgba,
    })
}

/// The part's pose, hand ← part, metres.
pub fn part_pose_m(position_mm: &[f64; 3], rotation: &UnitQuaternion<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(Vector3::from(*position_mm) * M_PER_MM),
        *rotation,
    )
}

/// One message for a Foxglove channel.
#[derive(Clone, Debug, PartialEq)]
pub struct Message {
    /// Index into [`CHANNELS`].
    pub channel: usize,
    /// JSON bytes.
    pub data: Vec<u8>,
}

impl Message {
    fn new(topic: &str, value: &Value) -> Self {
        debug_assert!(channel_index(topic).is_some(), "{topic} is not in CHANNELS");
        Self {
            channel: channel_index(topic).unwrap_or(0),
            data: value.to_string().into_bytes(),
        }
    }
}

/// Builds the Foxglove messages of a run: owns the hand's tree, the plans made so far and the
/// simulator's newest truth.
pub struct Scene {
    tree: HandTree,
    urdf: String,
    plans: HashMap<u32, Arc<PlanScene>>,
    /// The newest plan (drawn until a grasp names one).
    newest_plan: Option<u32>,
    /// The plan whose part was last sent on `/part/scene`.
    part_sent: Option<u32>,
    /// The simulator's newest truth, if a simulator publishes one.
    truth: Option<SimTruth>,
}

impl Scene {
    /// The scene of the hand in `urdf` (the daemon's hand, checked by ffkin).
    pub fn new(urdf: &str) -> Result<Self, String> {
        Ok(Self {
            tree: HandTree::from_urdf(urdf)?,
            urdf: urdf.to_string(),
            plans: HashMap::new(),
            newest_plan: None,
            part_sent: None,
            truth: None,
        })
    }

    /// A plan was made.
    pub fn add_plan(&mut self, plan: Arc<PlanScene>) {
        self.newest_plan = Some(plan.plan_id);
        self.plans.insert(plan.plan_id, plan);
    }

    /// The simulator's newest truth.
    pub fn set_truth(&mut self, truth: SimTruth) {
        self.truth = Some(truth);
    }

    /// Sends the part and the URDF again (a new file, a new viewer).
    pub fn resend_latched(&mut self) {
        self.part_sent = None;
    }

    /// The plan the view draws: the grasp's, else the newest.
    fn plan(&self, state: &HandState) -> Option<&Arc<PlanScene>> {
        let id = if state.plan_id != 0 {
            state.plan_id
        } else {
            self.newest_plan?
        };
        self.plans.get(&id)
    }

    /// `/robot_description`.
    pub fn robot_description(&self) -> Message {
        Message::new(TOPIC_ROBOT_DESCRIPTION, &json!({"data": self.urdf}))
    }

    /// The messages of one tick at `ns` (ns since the epoch): `/tf`, `/hand/scene`, and
    /// `/part/scene` when the drawn part changed since it was last sent.
    pub fn tick(&mut self, ns: u64, state: &HandState) -> Vec<Message> {
        let mut out = Vec::with_capacity(4);
        let plan = self.plan(state).cloned();
        out.push(Message::new(
            TOPIC_TF,
            &self.frame_transforms(ns, state, plan.as_deref()),
        ));
        out.push(Message::new(
            TOPIC_HAND_SCENE,
            &self.hand_scene(ns, state, plan.as_deref()),
        ));
        out.push(Message::new(TOPIC_PLOT, &plot(state)));
        if let Some(p) = plan.filter(|p| self.part_sent != Some(p.plan_id)) {
            self.part_sent = Some(p.plan_id);
            out.push(Message::new(TOPIC_PART_SCENE, &part_scene(ns, &p)));
        }
        out
    }

    /// Every link's transform from its parent, and the part's from the hand.
    pub fn frame_transforms(&self, ns: u64, state: &HandState, plan: Option<&PlanScene>) -> Value {
        let t = stamp(ns);
        let transform = |parent: &str, child: &str, p: &Isometry3<f64>| {
            json!({"timestamp": t, "parent_frame_id": parent, "child_frame_id": child,
                   "translation": vec3(&p.translation.vector), "rotation": quat(&p.rotation)})
        };
        let mut transforms: Vec<Value> = self
            .tree
            .transforms(&state.positions)
            .map(|l| transform(l.parent, l.child, &l.pose))
            .collect();
        let part = match (&self.truth, plan) {
            (Some(tr), _) => {
                let [w, x, y, z] = tr.object_rotation_wxyz;
                let q = UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z));
                Some(part_pose_m(&tr.object_position_mm, &q))
            }
            (None, Some(p)) => Some(part_pose_m(&p.object_position_mm, &p.object_rotation)),
            (None, None) => None,
        };
        if let Some(p) = part {
            transforms.push(transform(HAND_FRAME, PART_FRAME, &p));
        }
        json!({ "transforms": transforms })
    }

    /// `forces`: each finger's estimated (blue) and reference (orange) force on the part at its
    /// pad; `contacts`: the plan's contacts (green) and friction cones of half-angle atan μ.
    fn hand_scene(&self, ns: u64, state: &HandState, plan: Option<&PlanScene>) -> Value {
        let pads = self.tree.link_poses(&state.positions);
        let mut arrows = Vec::new();
        for i in 0..FINGERS {
            let Some(pad) = pads.get(&format!("finger{i}_pad")) else {
                continue;
            };
            let tail = pad.translation.vector;
            for (f, rgba) in [
                (state.force_mean_hand[i], color(0.15, 0.45, 1.0, 1.0)),
                (state.force_ref_hand[i], color(1.0, 0.55, 0.1, 0.8)),
            ] {
                let f = Vector3::from(f);
                if f.iter().all(|x| x.is_finite()) && f.norm() >= MIN_DRAWN_FORCE_N {
                    arrows.push(force_arrow(&tail, &f, rgba));
                }
            }
        }
        let mut spheres = Vec::new();
        let mut cones = Vec::new();
        if let Some(p) = plan {
            for (c, n) in p.contacts_hand_mm.iter().zip(&p.normals_hand) {
                let c = Vector3::from(*c) * M_PER_MM;
                let n = Vector3::from(*n);
                spheres.push(json!({
                    "pose": pose(&Isometry3::from_parts(Translation3::from(c), UnitQuaternion::identity())),
                    "size": vec3(&Vector3::repeat(0.005)), "color": color(0.1, 0.8, 0.2, 1.0),
                }));
                // A cylinder with a point for its bottom face: apex at the contact, axis along
                // the inward normal, radius μ·h at height h (the friction cone ‖f_t‖ ≤ μ f_n).
                let h = CONE_SLANT_M / (1.0 + p.mu * p.mu).sqrt();
                let r = p.mu * h;
                let centre = c + n * (h / 2.0);
                cones.push(json!({
                    "pose": pose(&Isometry3::from_parts(Translation3::from(centre), turn_onto(&n, &Vector3::z()))),
                    "size": vec3(&Vector3::new(2.0 * r, 2.0 * r, h)),
                    "bottom_scale": 0.0, "top_scale": 1.0, "color": color(0.2, 0.9, 0.3, 0.25),
                }));
            }
        }
        json!({"deletions": [], "entities": [
            entity(ns, HAND_FRAME, "forces", &[("arrows", arrows)]),
            entity(ns, HAND_FRAME, "contacts", &[("spheres", spheres), ("cylinders", cones)]),
        ]})
    }
}

/// A number, or null where it is not finite (JSON has no ∞ nor NaN).
fn finite(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

/// `/hand/plot`: the force errors (the demo's measure: Σ‖f̂ − f_ref‖ / Σ‖f_ref‖) and margins.
fn plot(state: &HandState) -> Value {
    let error: Vec<f64> = (0..FINGERS)
        .map(|i| {
            (Vector3::from(state.force_mean_hand[i]) - Vector3::from(state.force_ref_hand[i]))
                .norm()
        })
        .collect();
    let reference: f64 = (0..FINGERS)
        .map(|i| Vector3::from(state.force_ref_hand[i]).norm())
        .sum();
    let pct = if reference > 0.0 {
        100.0 * error.iter().sum::<f64>() / reference
    } else {
        f64::NAN
    };
    json!({
        "force_error_n": error.iter().map(|e| finite(*e)).collect::<Vec<_>>(),
        "force_error_pct": finite(pct),
        "margin_n": state.margin.iter().map(|m| finite(*m)).collect::<Vec<_>>(),
        "margin_min_n": finite(state.margin_min),
        "xi_n": finite(state.xi),
    })
}

/// `/part/scene`: the part's mesh in its frame (a sphere at its centre of mass without a mesh).
fn part_scene(ns: u64, plan: &PlanScene) -> Value {
    let grey = color(0.75, 0.75, 0.78, 0.55);
    let at_origin = pose(&Isometry3::identity());
    let primitives = match &plan.mesh_stl_base64 {
        Some(stl) => vec![(
            "models",
            vec![json!({
                "pose": at_origin, "scale": vec3(&Vector3::repeat(1.0)), "color": grey,
                "override_color": true, "url": "", "media_type": "model/stl", "data": &**stl,
            })],
        )],
        None => vec![(
            "spheres",
            vec![json!({"pose": at_origin, "size": vec3(&Vector3::repeat(0.01)), "color": grey})],
        )],
    };
    let mut e = entity(ns, PART_FRAME, "part", &primitives);
    e["metadata"] = json!([{"key": "object", "value": plan.object}, {"key": "plan_id", "value": plan.plan_id.to_string()}]);
    json!({"deletions": [], "entities": [e]})
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_binary_stl_has_its_count_and_size() {
        let object = ffgrasp::ObjectModel::shipped("cylinder").unwrap().unwrap();
        let mesh = object.mesh.as_ref().unwrap();
        let stl = binary_stl_m(mesh);
        let n = u32::from_le_bytes(stl[80..84].try_into().unwrap()) as usize;
        assert_eq!(n, mesh.indices().len(), "a small mesh is drawn as it is");
        assert_eq!(stl.len(), 84 + 50 * n);
        // The first vertex in metres.
        let x = f32::from_le_bytes(stl[96..100].try_into().unwrap()) as f64;
        let v = mesh.vertices()[mesh.indices()[0][0] as usize];
        assert!((x - v.x * 1e-3).abs() < 1e-6);
    }

    #[test]
    fn a_large_mesh_is_drawn_with_fewer_triangles_on_the_same_surface() {
        let object = ffgrasp::ObjectModel::shipped("door_mirror")
            .unwrap()
            .unwrap();
        let mesh = object.mesh.as_ref().unwrap();
        assert!(mesh.indices().len() > MAX_DRAWN_TRIANGLES);
        let (vertices, triangles) = drawn_mesh(mesh);
        assert!(
            triangles.len() <= MAX_DRAWN_TRIANGLES && triangles.len() > MAX_DRAWN_TRIANGLES / 4
        );
        // Every merged vertex lies near the original surface (within a cell's diagonal).
        let worst = vertices
            .iter()
            .map(|v| object.distance_to_surface(&ffkin::Vec3::from(*v)).unwrap())
            .fold(0.0f64, f64::max);
        assert!(worst < 8.0, "a drawn vertex {worst} mm off the mesh");
        eprintln!(
            "door mirror: {} → {} triangles, worst {worst:.2} mm off",
            mesh.indices().len(),
            triangles.len()
        );
    }

    #[test]
    fn an_arrow_points_along_its_force_and_a_cone_along_its_normal() {
        for d in [
            Vector3::new(0.0, 0.0, -3.0),
            Vector3::new(-2.0, 0.0, 0.0),
            Vector3::new(1.0, 2.0, 3.0),
        ] {
            let q = turn_onto(&d, &Vector3::x());
            assert!((q * Vector3::x() - d.normalize()).norm() < 1e-12);
            let q = turn_onto(&d, &Vector3::z());
            assert!((q * Vector3::z() - d.normalize()).norm() < 1e-12);
        }
        let a = force_arrow(
            &Vector3::zeros(),
            &Vector3::new(0.0, 10.0, 0.0),
            color(1.0, 1.0, 1.0, 1.0),
        );
        let total = a["shaft_length"].as_f64().unwrap() + a["head_length"].as_f64().unwrap();
        assert!((total - 10.0 * ARROW_M_PER_N).abs() < 1e-12);
    }
}
