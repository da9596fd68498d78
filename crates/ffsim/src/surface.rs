//! The part's surface near one pad sample: the closest surface point and whether the sample
//! is inside, as parry's projection on the whole mesh gives them, from a short list of the
//! triangles near where the sample last was.
//!
//! A pad sample moves a few micrometres against the part per step, and the door mirror's mesh
//! has 82 000 triangles: a projection that walks the mesh's bounding-volume tree every step was
//! most of the simulator's time. The list is exact, not a guess: if the sample was at `a` with
//! its closest triangle at distance d₀, every triangle within d₀ + 2R of `a` is on the list, and
//! the sample is now within R of `a`, then its closest triangle is on the list (the old closest
//! one is within d₀ + R of it, and any triangle at least as close is within d₀ + 2R of `a`).
//! Only which of two equally close triangles answers can differ from the tree's walk, and both
//! give the same point and side.

use ffkin::Vec3;
use parry3d_f64::math::Vector as PVec;
use parry3d_f64::query::{PointProjection, PointQuery, PointQueryWithLocation};
use parry3d_f64::shape::{TriMesh, TrianglePointLocation};

/// How far a sample may move from where its list was made before the list is made again, mm.
const REACH_MM: f64 = 0.25;

/// The most triangles a list holds; a sample with more nearby (far from the surface, on a
/// finely meshed part) walks the tree every step instead.
const MAX_TRIANGLES: usize = 48;

/// The closest surface point of a sample and its side.
#[derive(Clone, Copy, Debug, PartialEq)]
struct SurfacePoint {
    /// The closest point on the surface, object frame, mm.
    point: Vec3,
    /// The sample is inside the part (behind the outward pseudo-normal of the closest feature).
    inside: bool,
}

/// The triangles near one sample (object frame).
#[derive(Clone, Debug)]
pub(crate) struct NearSurface {
    /// Where the list was made and the surface's distance there, mm; `None`: no list.
    anchor: Option<(Vec3, f64, bool)>,
    triangles: Vec<u32>,
}

impl Default for NearSurface {
    fn default() -> Self {
        Self {
            anchor: None,
            triangles: Vec::with_capacity(MAX_TRIANGLES),
        }
    }
}

impl NearSurface {
    /// The closest surface point of `p` (object frame, mm) on `mesh` if `p` is inside the part
    /// and nearer than `max_dist_mm` to its surface: what
    /// `mesh.project_local_point_with_max_dist(p, false, max_dist_mm)` gives when it says
    /// inside, from the list while `p` stays within [`REACH_MM`] of where it was made. A sample
    /// that was outside, farther than that from the surface, is still outside: it cannot have
    /// crossed the surface. `mesh` must be the same closed, oriented mesh on every call.
    pub(crate) fn inside(&mut self, mesh: &TriMesh, p: Vec3, max_dist_mm: f64) -> Option<Vec3> {
        let pp = PVec::new(p.x, p.y, p.z);
        if let Some((a, d0, was_inside)) = self.anchor
            && (p - a).norm() <= REACH_MM
        {
            if !was_inside && d0 > REACH_MM {
                return None;
            }
            let mut best: Option<(f64, u32, PointProjection, TrianglePointLocation)> = None;
            for &t in &self.triangles {
                let (proj, loc) = mesh
                    .triangle(t)
                    .project_local_point_and_get_location(pp, false);
                let d2 = (proj.point - pp).length_squared();
                if best.as_ref().is_none_or(|(bd2, ..)| d2 < *bd2) {
                    best = Some((d2, t, proj, loc));
                }
            }
            let (d2, t, proj, loc) = best?;
            let s = surface_point(mesh, pp, t, &proj, loc);
            return (d2.sqrt() < max_dist_mm && s.inside).then_some(s.point);
        }
        self.anchor = None;
        let (proj, (t, loc)) =
            mesh.project_local_point_and_get_location_with_max_dist(pp, false, max_dist_mm)?;
        let s = surface_point(mesh, pp, t, &proj, loc);
        self.remake(mesh, p, (proj.point - pp).length(), s.inside);
        s.inside.then_some(s.point)
    }

    /// Lists the triangles within `d0 + 2·REACH_MM` of `p`, whose closest triangle is `d0` away.
    fn remake(&mut self, mesh: &TriMesh, p: Vec3, d0: f64, inside: bool) {
        self.triangles.clear();
        if !inside && d0 > REACH_MM {
            // Outside and far: no triangle is needed to know it stays outside.
            self.anchor = Some((p, d0, inside));
            return;
        }
        let pp = PVec::new(p.x, p.y, p.z);
        let reach = d0 + 2.0 * REACH_MM;
        for t in mesh
            .bvh()
            .leaves(|node| node.aabb().distance_to_local_point(pp, true) <= reach)
        {
            if self.triangles.len() == MAX_TRIANGLES {
                self.triangles.clear();
                return;
            }
            self.triangles.push(t);
        }
        self.anchor = Some((p, d0, inside));
    }
}

/// The projection's point and side by the pseudo-normal of its feature (as parry's TriMesh
/// projection decides it).
fn surface_point(
    mesh: &TriMesh,
    p: PVec,
    triangle: u32,
    proj: &PointProjection,
    loc: TrianglePointLocation,
) -> SurfacePoint {
    let normals = mesh.pseudo_normals_if_oriented();
    let pseudo_normal = match loc {
        TrianglePointLocation::OnFace(..) | TrianglePointLocation::OnSolid => {
            Some(mesh.triangle(triangle).scaled_normal())
        }
        TrianglePointLocation::OnEdge(i, _) => normals
            .and_then(|n| n.edges_pseudo_normal.get(triangle as usize))
            .map(|pn| pn[i as usize]),
        TrianglePointLocation::OnVertex(i) => {
            let v = mesh.indices()[triangle as usize][i as usize];
            normals.and_then(|n| n.vertices_pseudo_normal.get(v as usize).copied())
        }
    };
    let inside = match (normals, pseudo_normal) {
        (Some(_), Some(n)) => (p - proj.point).dot(n) <= 0.0,
        _ => proj.is_inside,
    };
    SurfacePoint {
        point: Vec3::new(proj.point.x, proj.point.y, proj.point.z),
        inside,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d_f64::shape::TriMeshFlags;
    use proptest::prelude::*;

    /// A sphere of radius 30 mm as an icosphere (1280 triangles), outward.
    fn sphere() -> TriMesh {
        let t = (1.0 + 5f64.sqrt()) / 2.0;
        let mut v: Vec<PVec> = [
            (-1.0, t, 0.0),
            (1.0, t, 0.0),
            (-1.0, -t, 0.0),
            (1.0, -t, 0.0),
            (0.0, -1.0, t),
            (0.0, 1.0, t),
            (0.0, -1.0, -t),
            (0.0, 1.0, -t),
            (t, 0.0, -1.0),
            (t, 0.0, 1.0),
            (-t, 0.0, -1.0),
            (-t, 0.0, 1.0),
        ]
        .iter()
        .map(|&(x, y, z)| PVec::new(x, y, z).normalize())
        .collect();
        let mut f: Vec<[u32; 3]> = vec![
            [0, 11, 5],
            [0, 5, 1],
            [0, 1, 7],
            [0, 7, 10],
            [0, 10, 11],
            [1, 5, 9],
            [5, 11, 4],
            [11, 10, 2],
            [10, 7, 6],
            [7, 1, 8],
            [3, 9, 4],
            [3, 4, 2],
            [3, 2, 6],
            [3, 6, 8],
            [3, 8, 9],
            [4, 9, 5],
            [2, 4, 11],
            [6, 2, 10],
            [8, 6, 7],
            [9, 8, 1],
        ];
        for _ in 0..3 {
            let mut mid = std::collections::HashMap::new();
            let mut next = Vec::new();
            for [a, b, c] in f {
                let mut m = |i: u32, j: u32| {
                    *mid.entry((i.min(j), i.max(j))).or_insert_with(|| {
                        v.push(((v[i as usize] + v[j as usize]) * 0.5).normalize());
                        (v.len() - 1) as u32
                    })
                };
                let (ab, bc, ca) = (m(a, b), m(b, c), m(c, a));
                next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
            }
            f = next;
        }
        let v = v.into_iter().map(|p| p * 30.0).collect();
        TriMesh::with_flags(v, f, TriMeshFlags::ORIENTED).unwrap()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// A sample walking in small steps near the surface gets from its list what parry's
        /// projection on the whole mesh gives, step by step.
        #[test]
        fn the_list_answers_as_the_whole_mesh(
            dir in (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0),
            depth in -3.0f64..2.0,
            steps in prop::collection::vec((-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0), 60),
            step_mm in 0.001f64..0.2,
        ) {
            let mesh = sphere();
            let d = Vec3::new(dir.0, dir.1, dir.2);
            prop_assume!(d.norm() > 0.1);
            let mut p = d.normalize() * (30.0 - depth);
            let mut near = NearSurface::default();
            let mut listed = 0;
            for s in steps {
                p += Vec3::new(s.0, s.1, s.2) * step_mm;
                let pp = PVec::new(p.x, p.y, p.z);
                let whole = mesh.project_local_point_with_max_dist(pp, false, 5.0);
                let from_list = near.inside(&mesh, p, 5.0);
                listed += usize::from(near.anchor.is_some());
                match (whole.filter(|w| w.is_inside), from_list) {
                    (None, None) => {}
                    (Some(w), Some(l)) => {
                        let wp = Vec3::new(w.point.x, w.point.y, w.point.z);
                        prop_assert!((wp - l).norm() < 1e-9, "{wp} vs {l}");
                    }
                    (w, l) => prop_assert!(false, "whole mesh {w:?}, list {l:?}"),
                }
            }
            // Near the surface the list serves (it is not the tree's walk every step).
            prop_assert!(depth.abs() > 1.5 || listed > 0);
        }
    }

    /// The door mirror's own mesh (82 000 triangles, where a closest point often lies on an
    /// edge two triangles share): samples walking near its surface, from random surface points.
    #[test]
    fn the_list_answers_as_the_whole_door_mirror() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../config/objects/door_mirror.toml"
        );
        let object = ffgrasp::ObjectModel::load(path).unwrap();
        let m = object.mesh.as_ref().unwrap();
        let mesh = TriMesh::with_flags(
            m.vertices().to_vec(),
            m.indices().to_vec(),
            TriMeshFlags::ORIENTED,
        )
        .unwrap();
        // A fixed xorshift stream: uniform in [lo, hi).
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let mut uniform = |lo: f64, hi: f64| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            lo + (hi - lo) * (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut listed, mut inside) = (0, 0);
        for _ in 0..40 {
            let t = mesh.triangle((uniform(0.0, 1.0) * mesh.indices().len() as f64) as u32);
            let n = t.scaled_normal().normalize();
            let c = (t.a + t.b + t.c) / 3.0;
            let depth = uniform(-1.0, 2.0);
            let mut p = Vec3::new(c.x, c.y, c.z) - Vec3::new(n.x, n.y, n.z) * depth;
            let mut near = NearSurface::default();
            for _ in 0..200 {
                let s = Vec3::new(uniform(-1.0, 1.0), uniform(-1.0, 1.0), uniform(-1.0, 1.0));
                p += s * 0.02;
                let whole =
                    mesh.project_local_point_with_max_dist(PVec::new(p.x, p.y, p.z), false, 5.0);
                let from_list = near.inside(&mesh, p, 5.0);
                listed += usize::from(near.anchor.is_some());
                match (whole.filter(|w| w.is_inside), from_list) {
                    (None, None) => {}
                    (Some(w), Some(l)) => {
                        let wp = Vec3::new(w.point.x, w.point.y, w.point.z);
                        assert!((wp - l).norm() < 1e-9, "{wp} vs {l}");
                        inside += 1;
                    }
                    (w, l) => panic!("at {p}: whole mesh {w:?}, list {l:?}"),
                }
            }
        }
        assert!(
            listed > 4000 && inside > 1000,
            "listed {listed}, inside {inside}"
        );
    }
}
