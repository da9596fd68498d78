//! `ffd polyhedron`: the constraint polyhedron of one contact (§3.2, Fig. 11–12), as JSON and
//! optionally as an SVG drawn next to its friction cone (the paper's Example 2).

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use clap::Args;
use ffgrasp::{ConstraintPolyhedron, EdgeLimit, FacetKind, FrictionCone, GraspSettings};
use ffkin::{FingerJoints, Joint, Vec3, joints_2_to_5};
use serde_json::json;

use crate::CliError;
use crate::args::{parse_finite, parse_joints, parse_vec3};
use crate::svg::{Svg, View};

#[derive(Debug, Args)]
pub struct PolyhedronArgs {
    /// Inward contact normal NX,NY,NZ (the pushing direction), hand frame; normalised here.
    #[arg(long, value_name = "NX,NY,NZ", value_parser = parse_vec3, allow_hyphen_values = true)]
    normal: [f64; 3],
    /// Friction coefficient μ.
    #[arg(long, value_parser = parse_finite)]
    mu: f64,
    /// Number of cone edges K (3..=32).
    #[arg(long, default_value_t = 8)]
    edges: usize,
    /// Tangent t_x [default: the coordinate axis with the smallest |n_j|].
    #[arg(long, value_name = "TX,TY,TZ", value_parser = parse_vec3, allow_hyphen_values = true)]
    tangent: Option<[f64; 3]>,
    /// The finger whose joint limits cap the edges (Theorem 3), with --q.
    #[arg(long, value_parser = clap::value_parser!(u8).range(0..=3), requires = "q", conflicts_with = "fmax")]
    finger: Option<u8>,
    /// Joints q1..q5 of --finger (mm, rad, rad, rad, mm).
    #[arg(long, value_name = "Q1,Q2,Q3,Q4,Q5", value_parser = parse_joints, allow_hyphen_values = true, requires = "finger")]
    q: Option<[f64; 5]>,
    /// The same force cap on every edge, N (instead of --finger).
    #[arg(long, value_parser = parse_finite)]
    fmax: Option<f64>,
    /// Hand model URDF for --finger [default: the embedded config/hand.urdf].
    #[arg(long, value_name = "PATH")]
    hand: Option<PathBuf>,
    /// Also draw the polyhedron and its friction cone to this SVG file.
    #[arg(long, value_name = "OUT.svg")]
    svg: Option<PathBuf>,
}

pub fn run(args: PolyhedronArgs) -> Result<(), CliError> {
    let normal = Vec3::from(args.normal);
    if normal.norm() < 1e-9 {
        return Err(CliError::input("--normal: the normal is zero"));
    }
    let tangent = args.tangent.map(Vec3::from);
    let cone = FrictionCone::new(&normal, tangent.as_ref(), args.mu, args.edges)
        .map_err(|e| CliError::input(format!("cone: {e}")))?;
    let (limit, what) = match (args.finger, args.q, args.fmax) {
        (Some(i), Some(q), None) => {
            let hand = crate::kin::load_hand(args.hand.as_deref())?;
            let f = hand.finger(i.into());
            let q = FingerJoints::from_array(q);
            let jacobian = f.base_rotation() * joints_2_to_5(&f.jacobian(&q));
            (
                EdgeLimit::Joints {
                    jacobian,
                    tau_max: f.tau_max(),
                },
                format!(
                    "finger {i}, q = ({:.3}, {:.3}, {:.3}, {:.3}, {:.3})",
                    q.q1, q.q2, q.q3, q.q4, q.q5
                ),
            )
        }
        (None, None, Some(c)) => (EdgeLimit::Cap(c), format!("cap {c} N on every edge")),
        _ => {
            return Err(CliError::input(
                "give either --finger I --q Q1,..,Q5 or --fmax F",
            ));
        }
    };
    let poly = ConstraintPolyhedron::new(&cone, &limit, GraspSettings::default().max_edge_force_n)
        .map_err(|e| CliError::input(format!("limit: {e}")))?;
    if let Some(path) = &args.svg {
        let title = format!(
            "n = ({:.2}, {:.2}, {:.2}), mu = {}, K = {}, {what}",
            cone.normal.x,
            cone.normal.y,
            cone.normal.z,
            cone.mu,
            cone.edges()
        );
        write_svg(path, &draw(&cone, &poly, &title))?;
    }
    let v3 = |v: &Vec3| [v.x, v.y, v.z];
    let rows = 0..poly.len();
    crate::print_json(&json!({
        "a": rows.clone().map(|l| v3(poly.a(l))).collect::<Vec<_>>(),
        "b": rows.clone().map(|l| poly.b(l)).collect::<Vec<_>>(),
        "kinds": rows.map(|l| match poly.kind(l) { FacetKind::Friction { .. } => "friction", FacetKind::Limit => "limit" }).collect::<Vec<_>>(),
        "edges": cone.directions().iter().map(v3).collect::<Vec<_>>(),
        "apexes": poly.apexes().iter().map(v3).collect::<Vec<_>>(),
        "f_max": poly.f_max(),
        "edge_joints": poly.limiting_joints().iter().map(|j| j.map(Joint::name)).collect::<Vec<_>>(),
        "volume": poly.volume(),
    }))
}

pub fn write_svg(path: &Path, svg: &str) -> Result<(), CliError> {
    std::fs::write(path, svg)
        .map_err(|e| CliError::input(format!("cannot write {}: {e}", path.display())))
}

/// The polyhedron (faces shaded, caps orange, sides blue) inside its Coulomb friction cone
/// (grey rim and generators), with the apexes labelled by f_max and the limiting joint.
pub fn draw(cone: &FrictionCone, poly: &ConstraintPolyhedron, title: &str) -> String {
    let (w, h) = (760.0, 640.0);
    let mut svg = Svg::new(w, h);
    let height = poly
        .apexes()
        .iter()
        .map(|a| a.dot(&cone.normal))
        .fold(0.0, f64::max);
    let rim: Vec<Vec3> = (0..=72)
        .map(|k| {
            let t = 2.0 * PI * f64::from(k) / 72.0;
            (cone.normal + (cone.tangent_x * t.cos() + cone.tangent_y * t.sin()) * cone.mu) * height
        })
        .collect();
    let mut all: Vec<Vec3> = rim.clone();
    all.push(Vec3::zeros());
    all.extend_from_slice(poly.apexes());
    // The cone's axis points up the page; seen from 35° above the plane normal to it.
    let view = View::fit(
        &all,
        &cone.normal,
        &cone.tangent_x,
        (-60.0, 35.0),
        (w * 0.5, h * 0.52),
        520.0,
    );
    let o = view.px(&Vec3::zeros());
    // Friction cone: generators and rim, behind everything.
    for p in rim.iter().step_by(6) {
        svg.line(o, view.px(p), "#b0b0b0", 0.8, true);
    }
    let rim_px: Vec<(f64, f64)> = rim.iter().map(|p| view.px(p)).collect();
    svg.polyline(&rim_px, "#808080", 1.2, false);
    // Facets, far to near.
    let mut faces: Vec<(f64, Vec<Vec3>, bool)> = (0..poly.len())
        .map(|l| {
            let mut verts = Vec::new();
            if matches!(poly.kind(l), FacetKind::Friction { .. }) {
                verts.push(Vec3::zeros());
            }
            for (k, a) in poly.apexes().iter().enumerate() {
                if poly.apexes_on(l) & (1 << k) != 0 {
                    verts.push(*a);
                }
            }
            let depth = verts.iter().map(|v| view.depth(v)).sum::<f64>() / verts.len() as f64;
            (depth, verts, poly.kind(l) == FacetKind::Limit)
        })
        .collect();
    faces.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (_, verts, cap) in &faces {
        let pts: Vec<(f64, f64)> = verts.iter().map(|v| view.px(v)).collect();
        let (fill, op) = if *cap {
            ("#f28e2b", 0.45)
        } else {
            ("#4e79a7", 0.25)
        };
        svg.polygon(&pts, fill, op, "#303030");
    }
    // Apexes with f_max and the limiting joint.
    for ((a, f), j) in poly
        .apexes()
        .iter()
        .zip(poly.f_max())
        .zip(poly.limiting_joints())
    {
        let p = view.px(a);
        svg.circle(p, 3.0, "#c0392b", "none");
        let label = format!(
            "{f:.1} N{}",
            j.map(|j| format!(" ({j})")).unwrap_or_default()
        );
        // Labels outward from the cone axis.
        let axis = view.px(&(cone.normal * a.dot(&cone.normal)));
        let (dx, dy) = (p.0 - axis.0, p.1 - axis.1);
        let len = (dx * dx + dy * dy).sqrt().max(1e-9);
        let at = (p.0 + 14.0 * dx / len, p.1 + 14.0 * dy / len + 4.0);
        svg.text(
            at,
            11.0,
            if dx >= 0.0 { "start" } else { "end" },
            "#202020",
            &label,
        );
    }
    // Normal and hand axes.
    svg.arrow(o, view.px(&(cone.normal * height * 0.6)), "#2a9d2a", 2.0);
    svg.text(
        view.px(&(cone.normal * height * 0.64)),
        12.0,
        "middle",
        "#2a9d2a",
        "n",
    );
    // Hand-frame axes in the corner, 40 px for the longest.
    let corner = (70.0, h - 80.0);
    let axes = [
        (Vec3::x(), "X", "#d62728"),
        (Vec3::y(), "Y", "#2ca02c"),
        (Vec3::z(), "Z", "#1f77b4"),
    ];
    let d: Vec<(f64, f64)> = axes
        .iter()
        .map(|(a, _, _)| {
            let t = view.px(a);
            (t.0 - o.0, t.1 - o.1)
        })
        .collect();
    let longest = d.iter().map(|(x, y)| x.hypot(*y)).fold(1e-9, f64::max);
    for ((_, name, color), (dx, dy)) in axes.iter().zip(&d) {
        let tip = (
            corner.0 + 40.0 * dx / longest,
            corner.1 + 40.0 * dy / longest,
        );
        svg.arrow(corner, tip, color, 1.5);
        svg.text((tip.0 + 3.0, tip.1 - 3.0), 11.0, "start", color, name);
    }
    svg.text(
        (w * 0.5, 28.0),
        16.0,
        "middle",
        "#000",
        "Constraint polyhedron and friction cone",
    );
    svg.text((w * 0.5, 48.0), 12.0, "middle", "#333", title);
    svg.text(
        (w * 0.5, h - 18.0),
        11.0,
        "middle",
        "#555",
        &format!(
            "{} facets: {} friction (blue), {} limit caps (orange); grey: the Coulomb cone; forces in N",
            poly.len(),
            cone.edges(),
            poly.len() - cone.edges()
        ),
    );
    svg.finish()
}
