//! Closed triangle meshes for the unit tests: boxes, outward-wound.

use parry3d_f64::math::Vector as PVec;
use parry3d_f64::shape::TriMesh;

/// A triangle's corners, mm.
pub type Triangle = ([f64; 3], [f64; 3], [f64; 3]);

/// An axis-aligned box from `lo` to `hi` (mm) as a closed mesh, outward-wound.
pub fn cuboid(lo: [f64; 3], hi: [f64; 3]) -> Vec<Triangle> {
    let c = |i: usize| {
        [
            if i & 1 == 0 { lo[0] } else { hi[0] },
            if i & 2 == 0 { lo[1] } else { hi[1] },
            if i & 4 == 0 { lo[2] } else { hi[2] },
        ]
    };
    // Each face as two triangles, corners by index bits (x = 1, y = 2, z = 4).
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    quads
        .iter()
        .flat_map(|q| [(c(q[0]), c(q[1]), c(q[2])), (c(q[0]), c(q[2]), c(q[3]))])
        .collect()
}

pub fn mesh(parts: &[Vec<Triangle>]) -> TriMesh {
    let mut vertices = Vec::new();
    let mut indices = Vec::new();
    for t in parts.iter().flatten() {
        let k = vertices.len() as u32;
        for v in [t.0, t.1, t.2] {
            vertices.push(PVec::new(v[0], v[1], v[2]));
        }
        indices.push([k, k + 1, k + 2]);
    }
    TriMesh::new(vertices, indices).unwrap()
}
