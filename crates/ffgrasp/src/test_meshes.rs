//! Closed triangle meshes for the unit tests: boxes and rods, outward-wound.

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

/// A rod of `radius_mm` along x from `x0` to `x1` (mm), its axis through the origin, as a
/// closed mesh of `sides` facets around, outward-wound.
pub fn rod_x(radius_mm: f64, x0: f64, x1: f64, sides: usize) -> Vec<Triangle> {
    let at = |k: usize, x: f64| {
        let a = std::f64::consts::TAU * k as f64 / sides as f64;
        [x, radius_mm * a.cos(), radius_mm * a.sin()]
    };
    let mut out = Vec::with_capacity(4 * sides);
    for k in 0..sides {
        let (a0, a1) = (at(k, x0), at(k + 1, x0));
        let (b0, b1) = (at(k, x1), at(k + 1, x1));
        // The side (normal outward: the facets run counter-clockwise about +x) and both caps.
        out.push((a0, a1, b1));
        out.push((a0, b1, b0));
        out.push(([x0, 0.0, 0.0], a1, a0));
        out.push(([x1, 0.0, 0.0], b0, b1));
    }
    out
}

/// The parts as one mesh.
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
