//! Object models: mass, centre of mass, friction, surface (a mesh or a point cloud with
//! normals) and the initial grasp, read from a TOML file (`config/objects/*.toml`).
//!
//! The object frame Σm has its origin at the centre of mass (§3.1, Example 1): the file's
//! `com_mm` is where the centre of mass lies in the coordinates of the mesh, and every point
//! here (surface samples, contacts) is stored relative to it.

use std::path::{Path, PathBuf};

use ffkin::Vec3;
use nalgebra::{Rotation3, UnitQuaternion};
use parry3d_f64::math::Vector as PVec;
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::TriMesh;
use serde::Deserialize;

/// A point of the object's surface with the inward normal there (object frame, mm).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfacePoint {
    /// Position, mm.
    pub point: Vec3,
    /// Unit inward normal (the direction a finger pushes).
    pub normal: Vec3,
}

/// One contact of the initial grasp.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InitialContact {
    /// The finger (0..3) that makes it.
    pub finger: usize,
    /// Contact point, object frame (relative to the centre of mass), mm.
    pub point: Vec3,
    /// Unit inward normal, object frame.
    pub normal: Vec3,
    /// Radius r_c of its search area (eq. 33), mm.
    pub search_radius_mm: f64,
}

/// The object's pose in the hand frame and the base joints: the planner's configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjectPose {
    /// Centre of mass in the hand frame, mm: (p_m,x, p_m,y, p_m,z).
    pub p_m: Vec3,
    /// Orientation R_hm of the object frame in the hand frame.
    pub r_hm: Rotation3<f64>,
    /// q_s = [q01, q11], the base joints of fingers 0 and 1, mm (PAPER-NOTES 16).
    pub q_s_mm: [f64; 2],
}

/// A start of the alternating optimisation: the pose, the base joints and one contact per
/// finger — hand-written in an object's `[initial]` table, or found by
/// [`crate::synthesis`] from the mesh alone.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InitialGrasp {
    /// The object's pose and q_s.
    pub pose: ObjectPose,
    /// The contact of finger i (index i), object frame.
    pub contacts: [InitialContact; 4],
}

/// Bounds of the beyond-the-paper search over p_m,y and the orientation (`--full-pose`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FullPoseBounds {
    /// p_m,y may move this far either way from the initial value, mm.
    pub y_range_mm: f64,
    /// The orientation may turn this far about each hand axis from the initial one, rad.
    pub angle_range_rad: f64,
}

/// A part the hand can grasp.
pub struct ObjectModel {
    /// Name (from the file).
    pub name: String,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Friction coefficient μ between the urethane pads and the part.
    pub mu: f64,
    /// Gravity in the hand frame for which the initial grasp is planned, m/s².
    pub gravity_hand_mps2: Vec3,
    /// Contact-orientation tolerance θ̄ of eq. (2), rad.
    pub theta_bar: f64,
    /// Cone edges K.
    pub edges: usize,
    /// The hand-written initial grasp (`[initial]`), if the file has one; without it the
    /// planner synthesises its starts from the surface ([`crate::synthesis`]).
    pub initial: Option<InitialGrasp>,
    /// Bounds of `--full-pose`.
    pub full_pose: FullPoseBounds,
    /// Surface samples with inward normals, object frame: the paper's "discrete data".
    pub samples: Vec<SurfacePoint>,
    /// The surface as a parry mesh (object frame), when the model has a mesh.
    pub mesh: Option<TriMesh>,
    /// The file the model was read from.
    pub path: PathBuf,
}

/// Why an object model cannot be loaded; each names the file and the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{path}: {what}")]
pub struct ObjectError {
    /// The file.
    pub path: String,
    /// What is wrong (naming the field).
    pub what: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ObjectFile {
    name: String,
    mass_kg: f64,
    #[serde(default)]
    com_mm: [f64; 3],
    mu: f64,
    mesh: Option<String>,
    points: Option<String>,
    #[serde(default = "default_theta_bar")]
    theta_bar_deg: f64,
    #[serde(default = "default_edges")]
    edges: usize,
    #[serde(default = "default_gravity")]
    gravity_hand_mps2: [f64; 3],
    initial: Option<InitialFile>,
    full_pose: Option<FullPoseFile>,
}

fn default_theta_bar() -> f64 {
    ffkin::DEFAULT_THETA_BAR_RAD.to_degrees()
}

fn default_edges() -> usize {
    8
}

/// The hand above the part: gravity along +Y_h, m/s².
pub const DEFAULT_GRAVITY_HAND_MPS2: [f64; 3] = [0.0, 9.81, 0.0];

fn default_gravity() -> [f64; 3] {
    DEFAULT_GRAVITY_HAND_MPS2
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct InitialFile {
    q_s_mm: [f64; 2],
    p_m_xz_mm: [f64; 2],
    p_m_y_mm: f64,
    #[serde(default)]
    orientation_rpy_deg: [f64; 3],
    contacts: Vec<ContactFile>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ContactFile {
    finger: usize,
    point_mm: [f64; 3],
    normal: [f64; 3],
    search_radius_mm: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FullPoseFile {
    y_range_mm: f64,
    angle_range_deg: f64,
}

/// One part of the shipped library (`config/objects`), embedded in the binaries so that a
/// name works from any working directory.
struct ShippedObject {
    name: &'static str,
    toml: &'static str,
    /// The surface file the TOML names, and its bytes.
    surface: (&'static str, &'static [u8]),
}

macro_rules! shipped {
    ($name:literal, $surface:literal) => {
        ShippedObject {
            name: $name,
            toml: include_str!(concat!("../../../config/objects/", $name, ".toml")),
            surface: (
                $surface,
                include_bytes!(concat!("../../../config/objects/", $surface)),
            ),
        }
    };
}

const SHIPPED: [ShippedObject; 3] = [
    shipped!("door_mirror", "door_mirror.obj"),
    shipped!("bracket", "bracket.obj"),
    shipped!("cylinder", "cylinder.obj"),
];

/// The names of the shipped library's parts.
pub fn shipped_names() -> impl Iterator<Item = &'static str> {
    SHIPPED.iter().map(|o| o.name)
}

/// Where a spec's model comes from ([`ObjectModel::resolve`]).
enum Located {
    /// An object file.
    File(PathBuf),
    /// A part of the shipped library, by name.
    Shipped(&'static str),
}

/// Gives the bytes of the surface file (mesh or points) an object file names.
type SurfaceReader = Box<dyn Fn(&str) -> Result<Vec<u8>, String>>;

impl Located {
    /// The object's TOML text, its origin (the path, or `<shipped>/<name>.toml`) and the
    /// reader of the surface file it names (relative to the TOML file).
    fn source(self) -> Result<(String, PathBuf, SurfaceReader), ObjectError> {
        match self {
            Located::File(path) => {
                let text = std::fs::read_to_string(&path).map_err(|e| ObjectError {
                    path: path.display().to_string(),
                    what: format!("cannot read: {e}"),
                })?;
                let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
                let read = move |f: &str| std::fs::read(dir.join(f)).map_err(|e| e.to_string());
                Ok((text, path, Box::new(read)))
            }
            Located::Shipped(name) => {
                let o = SHIPPED
                    .iter()
                    .find(|o| o.name == name)
                    .ok_or_else(|| ObjectError {
                        path: name.to_string(),
                        what: "no such shipped part".into(),
                    })?;
                let (surface_name, surface_bytes): (&'static str, &'static [u8]) = o.surface;
                let read = move |f: &str| {
                    if f == surface_name {
                        Ok(surface_bytes.to_vec())
                    } else {
                        Err(format!("the shipped library has no {f}"))
                    }
                };
                let origin = PathBuf::from(format!("<shipped>/{name}.toml"));
                Ok((o.toml.to_string(), origin, Box::new(read)))
            }
        }
    }
}

/// True when `spec` names a part (letters, digits, `_`, `-`) rather than a file.
fn is_name(spec: &str) -> bool {
    !spec.is_empty()
        && spec
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

impl ObjectModel {
    /// Loads a model from its TOML file; the mesh or point file is relative to it.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ObjectError> {
        let (text, origin, read) = Located::File(path.as_ref().to_path_buf()).source()?;
        Self::parse(&text, &origin, &read)
    }

    /// A part of the shipped library (`config/objects`, embedded in the binary) by name.
    pub fn shipped(name: &str) -> Option<Result<Self, ObjectError>> {
        let o = SHIPPED.iter().find(|o| o.name == name)?;
        let (text, origin, read) = Located::Shipped(o.name).source().ok()?;
        Some(Self::parse(&text, &origin, &read))
    }

    /// A model by name or by path. A path (anything that is not a bare name) is loaded as it
    /// is; a name is looked up as `<library>/<name>.toml` when `library` is given and has it,
    /// then in the shipped library.
    pub fn resolve(spec: &str, library: Option<&Path>) -> Result<Self, ObjectError> {
        match Self::locate(spec, library)? {
            Located::File(path) => Self::load(path),
            Located::Shipped(name) => Self::shipped(name).expect("located among the shipped"),
        }
    }

    /// Where [`ObjectModel::resolve`] finds `spec`.
    fn locate(spec: &str, library: Option<&Path>) -> Result<Located, ObjectError> {
        if !is_name(spec) {
            return Ok(Located::File(PathBuf::from(spec)));
        }
        if let Some(dir) = library {
            let path = dir.join(format!("{spec}.toml"));
            if path.is_file() {
                return Ok(Located::File(path));
            }
        }
        match SHIPPED.iter().find(|o| o.name == spec) {
            Some(o) => Ok(Located::Shipped(o.name)),
            None => Err(ObjectError {
                path: spec.to_string(),
                what: format!(
                    "no such object{} nor in the shipped library ({})",
                    library.map_or(String::new(), |d| format!(" in {}", d.display())),
                    shipped_names().collect::<Vec<_>>().join(", ")
                ),
            }),
        }
    }

    /// SHA-256 of what the model [`ObjectModel::resolve`] gives for `spec` is made of: its
    /// TOML text and the bytes of the mesh or point file it names, each preceded by its
    /// length. Two specs with the same digest give the same model, whatever their paths; a
    /// changed byte of either file changes it. Reads the files, builds nothing.
    pub fn content_digest(spec: &str, library: Option<&Path>) -> Result<[u8; 32], ObjectError> {
        use sha2::Digest;
        let (text, origin, surface) = Self::locate(spec, library)?.source()?;
        let origin = origin.display().to_string();
        let file: ObjectFile = toml::from_str(&text).map_err(|e| ObjectError {
            path: origin.clone(),
            what: e.to_string().replace('\n', " "),
        })?;
        let mut hash = sha2::Sha256::new();
        hash.update((text.len() as u64).to_le_bytes());
        hash.update(text.as_bytes());
        for name in [&file.mesh, &file.points].into_iter().flatten() {
            let bytes = surface(name).map_err(|what| ObjectError {
                path: origin.clone(),
                what: format!("{name}: {what}"),
            })?;
            hash.update((bytes.len() as u64).to_le_bytes());
            hash.update(&bytes);
        }
        Ok(hash.finalize().into())
    }

    /// A model from its TOML text; `read` gives the bytes of the surface file it names.
    fn parse(
        text: &str,
        path: &Path,
        read: &dyn Fn(&str) -> Result<Vec<u8>, String>,
    ) -> Result<Self, ObjectError> {
        let file: ObjectFile = toml::from_str(text).map_err(|e| ObjectError {
            path: path.display().to_string(),
            what: e.to_string().replace('\n', " "),
        })?;
        Self::build(file, path, read)
    }

    /// A part from its mesh alone (OBJ or STL, mm) with its mass, centre of mass (mesh
    /// coordinates, mm; `None`: the centroid of the mesh's volume, a part of uniform density)
    /// and friction coefficient: θ̄, K and the planning gravity take their defaults, and there
    /// is no initial grasp (the planner synthesises one).
    pub fn from_mesh(
        mesh: impl AsRef<Path>,
        mass_kg: f64,
        com_mm: Option<[f64; 3]>,
        mu: f64,
    ) -> Result<Self, ObjectError> {
        let mesh = mesh.as_ref();
        let com_mm = match com_mm {
            Some(c) => c,
            None => {
                let bytes = std::fs::read(mesh).map_err(|e| ObjectError {
                    path: mesh.display().to_string(),
                    what: format!("cannot read: {e}"),
                })?;
                let name = mesh.display().to_string();
                let trimesh =
                    load_mesh(&name, &bytes, &Vec3::zeros()).map_err(|what| ObjectError {
                        path: name.clone(),
                        what,
                    })?;
                volume_centroid(&trimesh).ok_or_else(|| ObjectError {
                    path: name,
                    what: "the mesh encloses no volume: give the centre of mass".into(),
                })?
            }
        };
        let file_name = mesh
            .file_name()
            .and_then(|n| n.to_str())
            .ok_or_else(|| ObjectError {
                path: mesh.display().to_string(),
                what: "not a file name".into(),
            })?
            .to_string();
        let name = mesh
            .file_stem()
            .and_then(|n| n.to_str())
            .unwrap_or("part")
            .to_string();
        let file = ObjectFile {
            name,
            mass_kg,
            com_mm,
            mu,
            mesh: Some(file_name),
            points: None,
            theta_bar_deg: default_theta_bar(),
            edges: default_edges(),
            gravity_hand_mps2: default_gravity(),
            initial: None,
            full_pose: None,
        };
        Self::build(file, mesh, &|_: &str| {
            std::fs::read(mesh).map_err(|e| e.to_string())
        })
    }

    /// The model of a parsed file; `read` gives the bytes of the surface file it names.
    fn build(
        file: ObjectFile,
        path: &Path,
        read: &dyn Fn(&str) -> Result<Vec<u8>, String>,
    ) -> Result<Self, ObjectError> {
        let err = |what: String| ObjectError {
            path: path.display().to_string(),
            what,
        };
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if !(file.mass_kg.is_finite() && file.mass_kg > 0.0) {
            return Err(err(format!("mass_kg = {} must be positive", file.mass_kg)));
        }
        if !(file.mu.is_finite() && file.mu > 0.0) {
            return Err(err(format!("mu = {} must be positive", file.mu)));
        }
        if !(0.0..90.0).contains(&file.theta_bar_deg) {
            return Err(err(format!(
                "theta_bar_deg = {} is outside [0, 90)",
                file.theta_bar_deg
            )));
        }
        if !(3..=crate::MAX_EDGES).contains(&file.edges) {
            return Err(err(format!("edges = {} is outside 3..=32", file.edges)));
        }
        if !finite(&file.com_mm) || !finite(&file.gravity_hand_mps2) {
            return Err(err("com_mm and gravity_hand_mps2 must be finite".into()));
        }
        let com = Vec3::from(file.com_mm);
        let (samples, mesh) = match (&file.mesh, &file.points) {
            (Some(m), None) => {
                let mesh = read(m)
                    .and_then(|bytes| load_mesh(m, &bytes, &com))
                    .map_err(|e| err(format!("mesh {m}: {e}")))?;
                (mesh_samples(&mesh), Some(mesh))
            }
            (None, Some(p)) => {
                let pts = read(p)
                    .and_then(|bytes| load_points(&bytes, &com))
                    .map_err(|e| err(format!("points {p}: {e}")))?;
                (pts, None)
            }
            _ => {
                return Err(err(
                    "give exactly one of mesh (OBJ or STL) and points (.xyzn)".into(),
                ));
            }
        };
        let initial = match &file.initial {
            Some(ini) => Some(initial_grasp(ini, &com).map_err(err)?),
            None => None,
        };
        let full = file.full_pose.map_or(
            FullPoseBounds {
                y_range_mm: 20.0,
                angle_range_rad: 10f64.to_radians(),
            },
            |f| FullPoseBounds {
                y_range_mm: f.y_range_mm,
                angle_range_rad: f.angle_range_deg.to_radians(),
            },
        );
        Ok(ObjectModel {
            name: file.name,
            mass_kg: file.mass_kg,
            mu: file.mu,
            gravity_hand_mps2: Vec3::from(file.gravity_hand_mps2),
            theta_bar: file.theta_bar_deg.to_radians(),
            edges: file.edges,
            initial,
            full_pose: full,
            samples,
            mesh,
            path: path.to_path_buf(),
        })
    }

    /// The surface samples within `radius` of `point` (object frame): the search area
    /// 𝒫_c of eq. (33), nearest first (ties by index, so the order is deterministic).
    pub fn search_area(&self, point: &Vec3, radius: f64) -> Vec<SurfacePoint> {
        let mut found: Vec<(f64, usize)> = self
            .samples
            .iter()
            .enumerate()
            .filter_map(|(i, s)| {
                let d = (s.point - point).norm();
                (d <= radius).then_some((d, i))
            })
            .collect();
        found.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        found.into_iter().map(|(_, i)| self.samples[i]).collect()
    }

    /// Distance of a point (object frame) from the mesh surface, mm (`None` without a mesh).
    pub fn distance_to_surface(&self, point: &Vec3) -> Option<f64> {
        self.mesh
            .as_ref()
            .map(|m| m.distance_to_local_point(PVec::new(point.x, point.y, point.z), false))
    }
}

/// The `[initial]` table, checked: one contact per finger, finite points and non-zero
/// normals, q_s within the base joints' range. Points become relative to the centre of mass.
fn initial_grasp(ini: &InitialFile, com: &Vec3) -> Result<InitialGrasp, String> {
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    if ini.contacts.len() != 4 {
        return Err(format!(
            "initial.contacts has {} entries, expected one per finger (4)",
            ini.contacts.len()
        ));
    }
    let mut contacts = [InitialContact {
        finger: 0,
        point: Vec3::zeros(),
        normal: Vec3::z(),
        search_radius_mm: 0.0,
    }; 4];
    for (k, c) in ini.contacts.iter().enumerate() {
        let n = Vec3::from(c.normal);
        if c.finger > 3 || contacts[..k].iter().any(|o| o.finger == c.finger) {
            return Err(format!(
                "initial.contacts[{k}].finger = {}: each finger 0..3 once",
                c.finger
            ));
        }
        if !(finite(&c.point_mm) && n.norm() > 1e-9 && n.norm().is_finite()) {
            return Err(format!(
                "initial.contacts[{k}]: point and a non-zero normal must be finite"
            ));
        }
        if !(c.search_radius_mm.is_finite() && c.search_radius_mm >= 0.0) {
            return Err(format!(
                "initial.contacts[{k}].search_radius_mm must be >= 0"
            ));
        }
        contacts[k] = InitialContact {
            finger: c.finger,
            point: Vec3::from(c.point_mm) - com,
            normal: n.normalize(),
            search_radius_mm: c.search_radius_mm,
        };
    }
    contacts.sort_by_key(|c| c.finger);
    if !(0.0..=110.0).contains(&ini.q_s_mm[0]) || !(0.0..=110.0).contains(&ini.q_s_mm[1]) {
        return Err("initial.q_s_mm must lie in 0..=110".into());
    }
    if !(finite(&ini.p_m_xz_mm) && ini.p_m_y_mm.is_finite() && finite(&ini.orientation_rpy_deg)) {
        return Err("initial: p_m_xz_mm, p_m_y_mm and orientation_rpy_deg must be finite".into());
    }
    let [r, p, y] = ini.orientation_rpy_deg.map(f64::to_radians);
    Ok(InitialGrasp {
        pose: ObjectPose {
            p_m: Vec3::new(ini.p_m_xz_mm[0], ini.p_m_y_mm, ini.p_m_xz_mm[1]),
            r_hm: UnitQuaternion::from_euler_angles(r, p, y).to_rotation_matrix(),
            q_s_mm: ini.q_s_mm,
        },
        contacts,
    })
}

/// A mesh from the bytes of an OBJ or STL file (the format by `file`'s extension).
fn load_mesh(file: &str, bytes: &[u8], com: &Vec3) -> Result<TriMesh, String> {
    let ext = Path::new(file)
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let (mut verts, mut tris): (Vec<PVec>, Vec<[u32; 3]>) = (Vec::new(), Vec::new());
    match ext.as_str() {
        "obj" => {
            let opts = tobj::LoadOptions {
                triangulate: true,
                single_index: true,
                ..Default::default()
            };
            // Materials are not needed: every `mtllib` resolves to nothing.
            let (models, _) = tobj::load_obj_buf(&mut std::io::Cursor::new(bytes), &opts, |_| {
                Err(tobj::LoadError::OpenFileFailed)
            })
            .map_err(|e| e.to_string())?;
            for m in models {
                let base = verts.len() as u32;
                for p in m.mesh.positions.chunks_exact(3) {
                    verts.push(PVec::new(p[0] - com.x, p[1] - com.y, p[2] - com.z));
                }
                for t in m.mesh.indices.chunks_exact(3) {
                    tris.push([base + t[0], base + t[1], base + t[2]]);
                }
            }
        }
        "stl" => {
            let stl =
                stl_io::read_stl(&mut std::io::Cursor::new(bytes)).map_err(|e| e.to_string())?;
            for v in &stl.vertices {
                verts.push(PVec::new(
                    f64::from(v[0]) - com.x,
                    f64::from(v[1]) - com.y,
                    f64::from(v[2]) - com.z,
                ));
            }
            for t in &stl.faces {
                tris.push([
                    t.vertices[0] as u32,
                    t.vertices[1] as u32,
                    t.vertices[2] as u32,
                ]);
            }
        }
        other => return Err(format!("unknown mesh format '.{other}' (OBJ or STL)")),
    }
    if tris.is_empty() {
        return Err("the mesh has no triangles".into());
    }
    if verts
        .iter()
        .any(|v| !(v.x.is_finite() && v.y.is_finite() && v.z.is_finite()))
    {
        return Err("the mesh has a vertex that is not finite".into());
    }
    // Orient the triangles outward (positive signed volume).
    let volume: f64 = tris
        .iter()
        .map(|t| verts[t[0] as usize].dot(verts[t[1] as usize].cross(verts[t[2] as usize])))
        .sum();
    if volume < 0.0 {
        for t in &mut tris {
            t.swap(1, 2);
        }
    }
    TriMesh::new(verts, tris).map_err(|e| format!("{e:?}"))
}

/// The centroid of the volume a closed, outward-wound mesh encloses (divergence theorem),
/// mm; `None` when the volume is not positive.
pub fn volume_centroid(mesh: &TriMesh) -> Option<[f64; 3]> {
    let v = mesh.vertices();
    let (mut volume6, mut c) = (0.0, Vec3::zeros());
    for t in mesh.indices() {
        let [a, b, d] = t.map(|k| {
            let p = v[k as usize];
            Vec3::new(p.x, p.y, p.z)
        });
        let v6 = a.dot(&b.cross(&d));
        volume6 += v6;
        c += (a + b + d) * v6;
    }
    (volume6 > 0.0).then(|| {
        let c = c / (4.0 * volume6);
        [c.x, c.y, c.z]
    })
}

/// Mesh vertices with their area-weighted inward normals.
fn mesh_samples(mesh: &TriMesh) -> Vec<SurfacePoint> {
    let verts = mesh.vertices();
    let mut normals = vec![PVec::ZERO; verts.len()];
    for t in mesh.indices() {
        let (a, b, c) = (
            verts[t[0] as usize],
            verts[t[1] as usize],
            verts[t[2] as usize],
        );
        let n = (b - a).cross(c - a); // outward, |n| = twice the area
        for k in t {
            normals[*k as usize] += n;
        }
    }
    verts
        .iter()
        .zip(&normals)
        .filter(|(_, n)| n.length() > 0.0)
        .map(|(p, n)| SurfacePoint {
            point: Vec3::new(p.x, p.y, p.z),
            normal: -Vec3::new(n.x, n.y, n.z).normalize(),
        })
        .collect()
}

/// A point cloud: one `x y z nx ny nz` line per point (mm; outward normals, as scanners give
/// them), `#` comments.
fn load_points(bytes: &[u8], com: &Vec3) -> Result<Vec<SurfacePoint>, String> {
    let text = std::str::from_utf8(bytes).map_err(|e| e.to_string())?;
    let mut out = Vec::new();
    for (k, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let v: Vec<f64> = line
            .split(|c: char| c.is_whitespace() || c == ',')
            .filter(|s| !s.is_empty())
            .map(|s| s.parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| format!("line {}: {e}", k + 1))?;
        let n = Vec3::new(
            v.get(3).copied().unwrap_or(0.0),
            v.get(4).copied().unwrap_or(0.0),
            v.get(5).copied().unwrap_or(0.0),
        );
        if v.len() != 6 || !v.iter().all(|x| x.is_finite()) || n.norm() < 1e-9 {
            return Err(format!(
                "line {}: expected six finite numbers x y z nx ny nz with a non-zero normal",
                k + 1
            ));
        }
        out.push(SurfacePoint {
            point: Vec3::new(v[0], v[1], v[2]) - com,
            normal: -n.normalize(),
        });
    }
    if out.is_empty() {
        return Err("no points".into());
    }
    Ok(out)
}
