//! `tools/mujoco_hold.py` holds a plan with the daemon's joint PD. Its gains are written there
//! in SI units (Python cannot read ffctl), so this test keeps them equal to
//! `ffctl::Gains::default` (N·mm/rad → N·m/rad for q2..q4, N/mm → N/m for q5).

fn python_list(text: &str, name: &str) -> Vec<f64> {
    let line = text
        .lines()
        .find(|l| l.starts_with(&format!("{name} = [")))
        .unwrap_or_else(|| panic!("no `{name} = [` in tools/mujoco_hold.py"));
    let inside = &line[line.find('[').unwrap() + 1..line.find(']').unwrap()];
    inside
        .split(',')
        .map(|v| v.trim().parse().unwrap())
        .collect()
}

#[test]
fn mujoco_hold_uses_the_daemons_joint_pd_gains() {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tools/mujoco_hold.py"))
            .unwrap();
    let gains = ffctl::Gains::default();
    // Revolute joints q2..q4: per mm → per m is ×1e-3; the prismatic q5: N/mm → N/m is ×1e3.
    let si = [1e-3, 1e-3, 1e-3, 1e3];
    for (name, ours) in [("JOINT_KP", gains.kp), ("JOINT_KV", gains.kv)] {
        let theirs = python_list(&text, name);
        assert_eq!(theirs.len(), 4, "{name}");
        for k in 0..4 {
            let want = ours[k] * si[k];
            assert!(
                (theirs[k] - want).abs() <= 1e-12 * want.abs(),
                "{name}[{k}] (q{}) = {} in mujoco_hold.py, but ffctl has {want} (SI)",
                k + 2,
                theirs[k]
            );
        }
    }
}
