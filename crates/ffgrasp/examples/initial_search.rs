//! Scans object positions and base joints for a reachable, feasible initial grasp of an object
//! file's contacts (a design aid for new object files):
//! `cargo run --release -p ffgrasp --example initial_search -- config/objects/bracket.toml`.

use ffgrasp::{ObjectModel, Planner, PlannerSettings};
use ffkin::HandModel;

fn main() {
    let path = std::env::args().nth(1).expect("an object file");
    let object = ObjectModel::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let hand = HandModel::default_hand();
    let mut planner = Planner::new(&hand, &object, PlannerSettings::default());
    let base = planner.initial_config();
    let mut best: Option<(f64, [f64; 5])> = None;
    for y in (0..=8).map(|k| base.pose.p_m.y - 40.0 + 10.0 * f64::from(k)) {
        for xi in -20..=20 {
            for zi in 0..=75 {
                for a in 0..=5 {
                    for b in 0..=5 {
                        let mut c = base;
                        c.pose.p_m = ffkin::Vec3::new(2.0 * f64::from(xi), y, 2.0 * f64::from(zi));
                        c.pose.q_s_mm = [22.0 * f64::from(a), 22.0 * f64::from(b)];
                        let v = planner.evaluate(&c).v;
                        if v.is_finite() && best.is_none_or(|(bv, _)| v > bv) {
                            best = Some((
                                v,
                                [
                                    c.pose.p_m.x,
                                    c.pose.p_m.y,
                                    c.pose.p_m.z,
                                    c.pose.q_s_mm[0],
                                    c.pose.q_s_mm[1],
                                ],
                            ));
                        }
                    }
                }
            }
        }
    }
    match best {
        Some((v, x)) => println!(
            "best V = {v:.3} N at p_m = ({}, {}, {}), q_s = ({}, {})",
            x[0], x[1], x[2], x[3], x[4]
        ),
        None => println!("no reachable, feasible configuration found"),
    }
}
