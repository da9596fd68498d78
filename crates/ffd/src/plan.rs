//! `ffd plan --object FILE`: the alternating optimisation of §3.4 from the object's initial
//! grasp; text, `--json`, and `--svg` (the equivalent of Fig. 14).

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use ffgrasp::{Evaluation, ObjectModel, Plan, Planner, PlannerSettings};
use ffkin::{ConvexPolygon, HandModel, Vec2, Vec3};
use nalgebra::{Quaternion, UnitQuaternion};
use serde_json::{Value, json};

use crate::CliError;
use crate::args::parse_numbers;
use crate::svg::{Svg, View};

#[derive(Debug, Args)]
pub struct PlanArgs {
    /// The part: a name (door_mirror: $FFHAND_OBJECTS/<name>.toml, /etc/ffhand/objects, then
    /// the parts built into the binary) or a TOML file, e.g. config/objects/door_mirror.toml.
    /// A file without an [initial] table gets its start synthesised from the mesh.
    #[arg(
        long,
        value_name = "NAME|FILE",
        required_unless_present = "mesh",
        conflicts_with = "mesh"
    )]
    object: Option<PathBuf>,
    /// A part from its mesh alone (STL or OBJ, mm): the start is synthesised from the
    /// surface. Needs --mass-kg.
    #[arg(long, value_name = "PART.stl", requires = "mass_kg")]
    mesh: Option<PathBuf>,
    /// With --mesh: the part's mass, kg.
    #[arg(long, value_name = "KG", requires = "mesh")]
    mass_kg: Option<f64>,
    /// With --mesh: the centre of mass in the mesh's coordinates, mm [default: the centroid of
    /// the mesh's volume, a part of uniform density].
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_numbers::<3>, allow_hyphen_values = true, requires = "mesh")]
    com_mm: Option<[f64; 3]>,
    /// With --mesh: the friction coefficient between the urethane pads and the part.
    #[arg(long, value_name = "MU", default_value_t = DEFAULT_MESH_MU, requires = "mesh")]
    mu: f64,
    /// Print one JSON object instead of the text report.
    #[arg(long)]
    json: bool,
    /// Draw the plan (reachable and object areas, contacts, cones and forces) to this SVG.
    #[arg(long, value_name = "OUT.svg")]
    svg: Option<PathBuf>,
    /// Also optimise p_m,y and the object orientation within the file's [full_pose] bounds
    /// (beyond the paper, which fixes both).
    #[arg(long)]
    full_pose: bool,
    /// The object's pose in the arm's base frame as a vision system reports it: position (mm)
    /// and unit quaternion. Adds `hand_pose_world`, where the arm must put the hand (eq. 51).
    #[arg(long, value_name = "X,Y,Z,QW,QX,QY,QZ", value_parser = parse_numbers::<7>, allow_hyphen_values = true)]
    object_pose_world: Option<[f64; 7]>,
    /// Hand model URDF [default: the embedded config/hand.urdf].
    #[arg(long, value_name = "PATH")]
    hand: Option<PathBuf>,
    /// A pad goes only where the part's surface lies under its 20 × 12 mm face within this
    /// distance of the contact's tangent plane, mm (docs/architecture.md, "Where a pad fits";
    /// 3 is the measured choice); 0: the paper's point contacts, any surface sample the pad
    /// can face.
    #[arg(long, value_name = "MM", default_value_t = crate::serve::config::PlannerSection::default().pad_flatness_mm)]
    pad_flatness_mm: f64,
    /// With the pad-fit check: the part's surface under the pad turns away from the contact
    /// normal by at most this, degrees (docs/architecture.md, "Where a pad fits": θ̄, so that a
    /// tube narrower than the pad is refused); 90: not checked.
    #[arg(long, value_name = "DEG", default_value_t = crate::serve::config::PlannerSection::default().pad_max_turn_deg)]
    pad_max_turn_deg: f64,
    /// Maximise the paper's d_min instead of the robust margin (d_min less what the
    /// controller's estimate cannot know; docs/architecture.md, "The robust margin").
    #[arg(long)]
    paper_margin: bool,
    /// Do not check the fingers' approach for collisions of their links with the part
    /// (docs/architecture.md, "A free approach"): the paper's contacts only.
    #[arg(long)]
    no_approach_check: bool,
    /// The starts to plan from: the part's hand-written `[initial]` grasp, the synthesis from
    /// its surface, or both with the higher margin kept.
    #[arg(long, value_enum, default_value_t = crate::serve::config::PlannerSection::default().start)]
    start: crate::serve::config::StartName,
}

/// μ of `--mesh` without `--mu`: urethane on metal, a middling value.
pub const DEFAULT_MESH_MU: f64 = 1.0;

/// The part `--object` or `--mesh` names.
fn load_object(args: &PlanArgs) -> Result<ObjectModel, CliError> {
    let object = match (&args.object, &args.mesh) {
        (Some(spec), _) => crate::serve::config::resolve_object(
            &spec.to_string_lossy(),
            std::path::Path::new(crate::serve::config::ETC_OBJECTS),
        ),
        (None, Some(mesh)) => ObjectModel::from_mesh(
            mesh,
            args.mass_kg.expect("clap requires --mass-kg with --mesh"),
            args.com_mm,
            args.mu,
        ),
        (None, None) => unreachable!("clap requires --object or --mesh"),
    };
    object.map_err(|e| CliError::input(e.to_string()))
}

pub fn run(args: PlanArgs) -> Result<(), CliError> {
    let hand = crate::kin::load_hand(args.hand.as_deref())?;
    let object = load_object(&args)?;
    let world = match args.object_pose_world {
        Some([x, y, z, qw, qx, qy, qz]) => {
            let q = Quaternion::new(qw, qx, qy, qz);
            if (q.norm() - 1.0).abs() > 1e-3 {
                return Err(CliError::input(format!(
                    "--object-pose-world: the quaternion has norm {:.4}, not 1",
                    q.norm()
                )));
            }
            Some((Vec3::new(x, y, z), UnitQuaternion::from_quaternion(q)))
        }
        None => None,
    };
    if !(args.pad_flatness_mm.is_finite() && args.pad_flatness_mm >= 0.0) {
        return Err(CliError::input(format!(
            "--pad-flatness-mm {}: must be ≥ 0 (0: no pad-fit check)",
            args.pad_flatness_mm
        )));
    }
    if !crate::serve::config::PlannerSection::pad_max_turn_ok(args.pad_max_turn_deg) {
        return Err(CliError::input(format!(
            "--pad-max-turn-deg {}: must be in (0, 90] degrees (90: the surface's turn not checked)",
            args.pad_max_turn_deg
        )));
    }
    // The daemon's planner as shipped (config/ffd.toml), with the flags' changes.
    let shipped = crate::serve::config::DaemonConfig::default();
    let section = crate::serve::config::PlannerSection {
        pad_flatness_mm: args.pad_flatness_mm,
        pad_max_turn_deg: args.pad_max_turn_deg,
        robust_margin: !args.paper_margin,
        approach_check: !args.no_approach_check,
        start: args.start,
        ..shipped.planner
    };
    let settings = PlannerSettings {
        full_pose: args.full_pose,
        ..section.planner_settings(&shipped.controller)
    };
    let mut planner = Planner::new(&hand, &object, settings);
    let start = Instant::now();
    let plan = planner
        .plan()
        .map_err(|e| CliError::domain(format!("{}: {e}", object.name)))?;
    let plan_ms = start.elapsed().as_secs_f64() * 1e3;
    if let Some(path) = &args.svg {
        crate::polyhedron::write_svg(path, &draw(&hand, &object, &plan))?;
    }
    let mut out = json!({
        "object": {"name": object.name, "mass_kg": object.mass_kg, "mu": object.mu},
        "gravity_hand": v3(&object.gravity_hand_mps2),
        "theta_bar_deg": object.theta_bar.to_degrees(),
        "edges": object.edges,
        "full_pose": args.full_pose,
        "pad_flatness_mm": args.pad_flatness_mm,
        "pad_max_turn_deg": args.pad_max_turn_deg,
        "margin": if args.paper_margin { "paper" } else { "robust" },
        "approach_check": !args.no_approach_check,
        "start_choice": ffgrasp::StartChoice::from(args.start).name(),
        "start": start_json(&plan),
        "initial": evaluation_json(&plan.initial),
        "optimal": evaluation_json(&plan.optimal),
        "iterations": plan.iterations,
        "evaluations": plan.evaluations,
        "history": plan.history.iter().map(|(s, v)| json!({"step": format!("{s:?}").to_lowercase(), "v": v})).collect::<Vec<_>>(),
        "plan_ms": plan_ms,
    });
    if let Some((p_wm, q_wm)) = world {
        // Eq. (51) with R_wm = R_wh·R_hm (PAPER-NOTES 17): R_wh = R_wm·R_hmᵀ and
        // ʷp_h = ʷp_m − R_wh·ʰp_m.
        let pose = &plan.optimal.config.pose;
        let r_hm = UnitQuaternion::from_rotation_matrix(&pose.r_hm);
        let q_wh = q_wm * r_hm.inverse();
        let p_wh = p_wm - q_wh * pose.p_m;
        out["hand_pose_world"] = json!({
            "position_mm": v3(&p_wh),
            "quaternion_wxyz": [q_wh.w, q_wh.i, q_wh.j, q_wh.k],
        });
    }
    if args.json {
        crate::print_json(&out)
    } else {
        print!("{}", report(&object, &plan, plan_ms, &out));
        Ok(())
    }
}

/// Where the start came from: the object's `[initial]` table, or the synthesis and what it did.
pub fn start_json(plan: &Plan) -> Value {
    let mut j = match &plan.synthesis {
        None => json!({"source": "initial"}),
        Some(r) => json!({
            "source": "synthesised",
            "poses": r.poses,
            "reachable_poses": r.reachable_poses,
            "contact_sets_scored": r.scored,
            "contact_sets_feasible": r.feasible,
            "starts": r.starts.iter().map(|(a, b)| json!({"d_min": a, "planned_d_min": b})).collect::<Vec<_>>(),
        }),
    };
    // `--start best`: each start's optimum V, or why it failed.
    if !plan.compared.is_empty() {
        j["compared"] = plan
            .compared
            .iter()
            .map(|(start, r)| match r {
                Ok(v) => json!({"start": start.name(), "v": v}),
                Err(e) => json!({"start": start.name(), "error": e.to_string()}),
            })
            .collect();
    }
    j
}

fn v3(v: &Vec3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

pub fn evaluation_json(e: &Evaluation) -> Value {
    let d = e.disturbance.expect("a plan's evaluations are feasible");
    let pose = &e.config.pose;
    let rpy = pose.r_hm.euler_angles();
    let q = nalgebra::UnitQuaternion::from_rotation_matrix(&pose.r_hm);
    json!({
        "d_min": e.d_min,
        "robust_margin": e.robust_margin,
        "xi": d.xi,
        "xi_eq": if d.xi_eq.is_finite() { json!(d.xi_eq) } else { Value::Null },
        "sigma": d.sigma,
        "q_s": pose.q_s_mm,
        "p_m": v3(&pose.p_m),
        "orientation_rpy_deg": [rpy.0.to_degrees(), rpy.1.to_degrees(), rpy.2.to_degrees()],
        "rotation_wxyz": [q.w, q.i, q.j, q.k],
        "r_hm": crate::grasp_db::rotation_rows(&pose.r_hm),
        "contacts_object": e.config.contacts.iter().map(|c| v3(&c.point)).collect::<Vec<_>>(),
        "normals_object": e.config.contacts.iter().map(|c| v3(&c.normal)).collect::<Vec<_>>(),
        "contacts_hand": e.contacts_hand.iter().map(v3).collect::<Vec<_>>(),
        "normals_hand": e.normals_hand.iter().map(v3).collect::<Vec<_>>(),
        "q": e.q.iter().map(|q| q.to_array()).collect::<Vec<_>>(),
        "forces": e.forces.iter().map(v3).collect::<Vec<_>>(),
    })
}

fn report(object: &ObjectModel, plan: &Plan, plan_ms: f64, out: &Value) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{}: {:.2} kg, mu = {}, gravity (hand) = ({:.2}, {:.2}, {:.2}) m/s^2, theta-bar = {:.0} deg, K = {}",
        object.name,
        object.mass_kg,
        object.mu,
        object.gravity_hand_mps2.x,
        object.gravity_hand_mps2.y,
        object.gravity_hand_mps2.z,
        object.theta_bar.to_degrees(),
        object.edges
    );
    if let Some(r) = &plan.synthesis {
        let _ = writeln!(
            s,
            "no [initial] table: the start was synthesised from the surface ({} poses tried, {} with all four pads on the part, {} contact sets scored, the best {} planned)",
            r.poses,
            r.reachable_poses,
            r.scored,
            r.starts.len()
        );
    }
    for (label, e) in [("initial", &plan.initial), ("optimal", &plan.optimal)] {
        let d = e.disturbance.expect("feasible");
        let p = &e.config.pose;
        let _ = writeln!(
            s,
            "\n{label}: d_min = {:.3} N{}, xi = {:.2} N, xi_eq = {:.2} N, sigma = ({:.3}, {:.3}, {:.3})",
            e.d_min,
            e.robust_margin
                .map_or(String::new(), |r| format!(", robust margin = {r:.3} N")),
            d.xi,
            d.xi_eq,
            d.sigma[0],
            d.sigma[1],
            d.sigma[2]
        );
        let _ = writeln!(
            s,
            "  p_m = ({:.2}, {:.2}, {:.2}) mm, q_s = ({:.2}, {:.2}) mm",
            p.p_m.x, p.p_m.y, p.p_m.z, p.q_s_mm[0], p.q_s_mm[1]
        );
        let _ = writeln!(
            s,
            "  finger  contact (object, mm)        contact (hand, mm)          normal (hand)          q1..q5                                  force (N)"
        );
        for i in 0..4 {
            let c = &e.config.contacts[i];
            let (ph, nh, q, f) = (e.contacts_hand[i], e.normals_hand[i], e.q[i], e.forces[i]);
            let _ = writeln!(
                s,
                "  {i}  ({:7.2},{:7.2},{:7.2})  ({:7.2},{:7.2},{:7.2})  ({:5.2},{:5.2},{:5.2})  ({:6.2},{:6.3},{:6.3},{:6.3},{:6.2})  ({:6.2},{:6.2},{:6.2})",
                c.point.x,
                c.point.y,
                c.point.z,
                ph.x,
                ph.y,
                ph.z,
                nh.x,
                nh.y,
                nh.z,
                q.q1,
                q.q2,
                q.q3,
                q.q4,
                q.q5,
                f.x,
                f.y,
                f.z
            );
        }
    }
    let _ = writeln!(
        s,
        "\n{} rounds of (44)+(45), {} evaluations of V, {:.1} ms",
        plan.iterations, plan.evaluations, plan_ms
    );
    if let Some(w) = out.get("hand_pose_world") {
        let _ = writeln!(s, "hand pose (world): {w}");
    }
    s
}

const FINGER_COLORS: [&str; 4] = ["#e15759", "#4e79a7", "#59a14f", "#b07aa1"];

/// Fig. 14: left, the (X_h, Z_h) plane — surface points, reachable areas of each finger at the
/// optimum, the object area at the optimal q_s, initial and optimal object positions and
/// contacts; right, a 3-D view of the friction cones, contact normals and optimal forces.
// The four fingers index several parallel arrays (contacts, normals, forces, colours).
#[allow(clippy::needless_range_loop)]
pub fn draw(hand: &HandModel, object: &ObjectModel, plan: &Plan) -> String {
    let (w, h) = (1200.0, 690.0);
    let mut svg = Svg::new(w, h);
    let opt = &plan.optimal;
    let pose = &opt.config.pose;
    let to_hand = |p: &Vec3, e: &Evaluation| e.config.pose.p_m + e.config.pose.r_hm * p;
    // Reachable areas at the optimum (eq. 29–30), per finger, in the hand's (X, Z) plane.
    let areas: Vec<Vec<ConvexPolygon>> = (0..4)
        .map(|i| {
            let f = hand.finger(i);
            let shift = Vec2::new(0.0, if i < 2 { pose.q_s_mm[i] } else { 0.0 });
            f.reachable_area(
                &opt.normals_hand[i],
                opt.contacts_hand[i].y,
                object.theta_bar,
            )
            .iter()
            .map(|p| p.translated(&shift))
            .collect()
        })
        .collect();
    // Panel frame: fit surface points and contacts.
    let xz = |p: &Vec3| Vec2::new(p.x, p.z);
    let pts: Vec<Vec2> = object
        .samples
        .iter()
        .map(|s| xz(&to_hand(&s.point, opt)))
        .collect();
    let mut lo = Vec2::repeat(f64::MAX);
    let mut hi = Vec2::repeat(f64::MIN);
    for p in pts.iter().chain(
        plan.initial
            .contacts_hand
            .iter()
            .map(|c| Vec2::new(c.x, c.z))
            .collect::<Vec<_>>()
            .iter(),
    ) {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    let margin = 30.0;
    let (lo, hi) = (lo - Vec2::repeat(margin), hi + Vec2::repeat(margin));
    let (px0, py0, size) = (40.0, 70.0, 540.0);
    let scale = size / (hi.x - lo.x).max(hi.y - lo.y);
    let to_px = |p: &Vec2| {
        (
            px0 + (p.x - lo.x) * scale,
            py0 + size - (p.y - lo.y) * scale,
        )
    };
    svg.rect(px0, py0, size, size, "none", "#999");
    svg.begin_clip(&format!("xz-panel-{}", object.name), px0, py0, size, size);
    // Object area (eq. 31–32) at the optimal q_s: every finger reaches its contact.
    let offsets: Vec<Vec2> = (0..4)
        .map(|i| xz(&(pose.r_hm * opt.config.contacts[i].point)))
        .collect();
    let cell = 1.0;
    let mut cells = 0;
    let (cx, cz) = (pose.p_m.x, pose.p_m.z);
    for a in -40..=40 {
        for b in -40..=40 {
            let p = Vec2::new(cx + f64::from(a) * cell, cz + f64::from(b) * cell);
            let inside = (0..4).all(|i| {
                areas[i]
                    .iter()
                    .any(|poly| poly.contains(&(p + offsets[i]), 1e-9))
            });
            if inside {
                cells += 1;
                let c = to_px(&p);
                svg.rect(
                    c.0 - 0.5 * cell * scale,
                    c.1 - 0.5 * cell * scale,
                    cell * scale,
                    cell * scale,
                    "#9ecae1",
                    "none",
                );
            }
        }
    }
    // Reachable areas, translucent per finger.
    for (i, polys) in areas.iter().enumerate() {
        for poly in polys {
            let v: Vec<(f64, f64)> = poly.vertices.iter().map(&to_px).collect();
            svg.polygon(&v, FINGER_COLORS[i], 0.18, "none");
        }
    }
    // Surface points and the outline of the object at the optimum.
    for p in pts.iter().step_by((pts.len() / 1500).max(1)) {
        svg.circle(to_px(p), 0.8, "#888", "none");
    }
    if let Some(outline) = ConvexPolygon::hull(&pts) {
        let v: Vec<(f64, f64)> = outline.vertices.iter().map(&to_px).collect();
        svg.polygon(&v, "none", 0.0, "#555");
    }
    // Object positions and contacts: initial black, optimal purple/green.
    let cross = |svg: &mut Svg, p: (f64, f64), color: &str| {
        svg.line(
            (p.0 - 6.0, p.1 - 6.0),
            (p.0 + 6.0, p.1 + 6.0),
            color,
            2.0,
            false,
        );
        svg.line(
            (p.0 - 6.0, p.1 + 6.0),
            (p.0 + 6.0, p.1 - 6.0),
            color,
            2.0,
            false,
        );
    };
    cross(&mut svg, to_px(&xz(&plan.initial.config.pose.p_m)), "#000");
    cross(&mut svg, to_px(&xz(&pose.p_m)), "#7b3294");
    for i in 0..4 {
        svg.circle(
            to_px(&xz(&plan.initial.contacts_hand[i])),
            5.0,
            "none",
            "#000",
        );
        let c = to_px(&xz(&opt.contacts_hand[i]));
        svg.circle(c, 4.0, "#1a9641", "#0b5d1e");
        svg.text(
            (c.0 + 7.0, c.1 - 7.0),
            12.0,
            "start",
            FINGER_COLORS[i],
            &format!("finger {i}"),
        );
    }
    svg.end_clip();
    svg.text(
        (px0 + size * 0.5, py0 - 12.0),
        14.0,
        "middle",
        "#000",
        "(X_h, Z_h) plane: reachable areas, object area, contacts",
    );
    svg.text(
        (px0 + size * 0.5, py0 + size + 22.0),
        12.0,
        "middle",
        "#000",
        "X_h [mm] →",
    );
    svg.text((px0 + 4.0, py0 + 14.0), 12.0, "start", "#000", "Z_h ↑");
    svg.text(
        (px0 + 4.0, py0 + size + 44.0),
        11.0,
        "start",
        "#333",
        &format!(
            "black ×/○: initial object position / contacts; purple ×, green ●: optimal; blue cells: object area at q_s = ({:.1}, {:.1}) mm ({cells} mm²); shaded: reachable areas",
            pose.q_s_mm[0], pose.q_s_mm[1]
        ),
    );
    // Right panel: cones, normals, forces in 3-D (gravity +Y_h points down the page).
    let force_mm_per_n = 2.5;
    let mut all: Vec<Vec3> = opt.contacts_hand.to_vec();
    for i in 0..4 {
        all.push(opt.contacts_hand[i] + opt.forces[i] * force_mm_per_n);
    }
    let view = View::fit(
        &all,
        &(-object.gravity_hand_mps2),
        &Vec3::x(),
        (-70.0, 25.0),
        (880.0, 330.0),
        380.0,
    );
    for i in 0..4 {
        let p = opt.contacts_hand[i];
        let n = opt.normals_hand[i];
        let cone =
            ffgrasp::FrictionCone::new(&n, None, object.mu, object.edges).expect("valid cone");
        let len = 6.0 * force_mm_per_n;
        let rim: Vec<(f64, f64)> = cone
            .directions()
            .iter()
            .chain(std::iter::once(&cone.directions()[0]))
            .map(|v| view.px(&(p + v * (len / v.dot(&n)))))
            .collect();
        for v in cone.directions() {
            svg.line(
                view.px(&p),
                view.px(&(p + v * (len / v.dot(&n)))),
                "#bbb",
                0.8,
                false,
            );
        }
        svg.polyline(&rim, "#999", 1.0, false);
        svg.arrow(view.px(&p), view.px(&(p + n * len)), "#1f77b4", 1.6);
        svg.arrow(
            view.px(&p),
            view.px(&(p + opt.forces[i] * force_mm_per_n)),
            "#d62728",
            2.2,
        );
        let c = view.px(&p);
        svg.circle(c, 3.5, FINGER_COLORS[i], "none");
        svg.text(
            (c.0 + 6.0, c.1 + 14.0),
            11.0,
            "start",
            "#222",
            &format!("{i}: |f| = {:.1} N", opt.forces[i].norm()),
        );
    }
    let d = opt.disturbance.expect("feasible");
    svg.text(
        (880.0, 58.0),
        14.0,
        "middle",
        "#000",
        "friction cones (grey), normals (blue), optimal forces (red)",
    );
    svg.text(
        (880.0, 600.0),
        12.0,
        "middle",
        "#333",
        &format!(
            "{}: d_min {:.2} → {:.2} N, xi {:.1} → {:.1} N, xi_eq {:.1} → {:.1} N ({} rounds)",
            object.name,
            plan.initial.d_min,
            opt.d_min,
            plan.initial.disturbance.expect("feasible").xi,
            d.xi,
            plan.initial.disturbance.expect("feasible").xi_eq,
            d.xi_eq,
            plan.iterations
        ),
    );
    svg.text(
        (880.0, 620.0),
        11.0,
        "middle",
        "#555",
        &format!("forces drawn at {force_mm_per_n} mm per N; gravity points down the page"),
    );
    svg.finish()
}
