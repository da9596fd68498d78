//! Plans a grasp of an object model and prints the figures:
//! `cargo run --release -p ffgrasp --example plan_object -- config/objects/door_mirror.toml`.

use ffgrasp::{ObjectModel, Planner, PlannerSettings};
use ffkin::HandModel;

fn main() {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "config/objects/door_mirror.toml".into());
    let object = ObjectModel::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let hand = HandModel::default_hand();
    let full_pose = std::env::args().any(|a| a == "--full-pose");
    let mut planner = Planner::new(
        &hand,
        &object,
        PlannerSettings {
            full_pose,
            ..PlannerSettings::default()
        },
    );
    let start = std::time::Instant::now();
    let plan = planner.plan().unwrap_or_else(|e| panic!("{e}"));
    let ms = start.elapsed().as_secs_f64() * 1e3;
    for (label, e) in [("initial", &plan.initial), ("optimal", &plan.optimal)] {
        let d = e.disturbance.unwrap();
        println!(
            "{label}: d_min {:.3} N, xi {:.2} N, xi_eq {:.2} N, q_s {:?}, p_m {:?}",
            e.v,
            d.xi,
            d.xi_eq,
            e.config.pose.q_s_mm,
            e.config.pose.p_m.as_slice()
        );
    }
    println!(
        "{} rounds, {} evaluations, {ms:.1} ms, history {:?}",
        plan.iterations, plan.evaluations, plan.history
    );
}
