#!/usr/bin/env python3
"""The same grasp in both simulators: ffsim under the daemon, and MuJoCo.

    tools/compare_sims.py --ffd target/debug/ffd [--object door_mirror]

Three runs of one plan under the demo's arm motion:
  * `ffd demo --lockstep --truth`: the daemon's closed loop on ffsim (plan, grasp, motion);
  * `tools/mujoco_hold.py --series`: the plan held in MuJoCo with the plan's torques and the
    daemon's joint PD about the plan's q, the motion as gravity turning, the forces re-solved
    by `ffd forces`;
  * ffsim's `open_loop_hold` example: the same control as the MuJoCo run, in ffsim.
It prints Markdown tables: each pad's force on the part per phase of the motion, and how far
the part moved and turned. The second and third runs differ in physics only; the first and
second in control only. docs/mujoco.md holds the door mirror's tables and says why they
differ.
"""
import argparse
import json
import math
import os
import subprocess
import sys
import tempfile

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# Windows of scenario time (config/scenarios/pick_rotate_bank.toml) where the arm holds still,
# after the part has left its seat and before it is put down.
PHASES = [("lifted", 2.0, 3.0), ("rotated 45°", 6.0, 7.0), ("banked 30°", 10.0, 12.0)]
REFERENCE_S = 2.0  # the part's pose here (just lifted) is where its motion is counted from


def lines(path):
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]


def quat_angle_deg(a, b):
    return math.degrees(2 * math.acos(min(1.0, abs(float(np.dot(a, b))))))


def angle_deg(a, b):
    c = float(a @ b) / max(np.linalg.norm(a) * np.linalg.norm(b), 1e-12)
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def phase_figures(series, t0, t1):
    """Mean pad forces and references over [t0, t1], and the part's pose change at t1 from its
    pose at REFERENCE_S."""
    inside = [r for r in series if r["scenario_s"] is not None and t0 <= r["scenario_s"] <= t1]
    ref = min((r for r in series if r["scenario_s"] is not None),
              key=lambda r: abs(r["scenario_s"] - REFERENCE_S))
    end = inside[-1]
    f = np.mean([r["contact_force_hand"] for r in inside], axis=0)
    f_ref = np.mean([r["force_ref_hand"] for r in inside], axis=0)
    moved = np.linalg.norm(np.array(end["object_position_mm"]) - ref["object_position_mm"])
    turned = quat_angle_deg(np.array(end["object_rotation_wxyz"]), np.array(ref["object_rotation_wxyz"]))
    slip = max(np.array(end["slip_mm"]) - np.array(ref["slip_mm"]))
    return f, f_ref, moved, turned, slip


def fmt(v):
    return "(" + ", ".join(f"{x:.1f}" for x in v) + ")"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ffd", required=True)
    ap.add_argument("--object", default="door_mirror", help="a shipped part's name")
    args = ap.parse_args()
    obj = os.path.join(ROOT, "config/objects", args.object + ".toml")
    with tempfile.TemporaryDirectory() as tmp:
        truth, series, plan, open_loop = (os.path.join(tmp, n) for n in
                                          ("truth.jsonl", "mujoco.jsonl", "plan.json", "ffsim.jsonl"))
        demo = subprocess.run([args.ffd, "demo", "--lockstep", "--json", "--object", args.object,
                               "--truth", truth], capture_output=True, text=True)
        if demo.returncode != 0:
            sys.exit(f"ffd demo failed: {demo.stderr.strip()[-2000:]}")
        with open(plan, "w") as f:
            f.write(subprocess.run([args.ffd, "plan", "--object", obj, "--json"], check=True,
                                   capture_output=True, text=True).stdout)
        mj = subprocess.run([sys.executable, os.path.join(ROOT, "tools/mujoco_hold.py"), "--ffd", args.ffd,
                             "--object", obj, "--plan", plan, "--series", series],
                            capture_output=True, text=True)
        if mj.returncode not in (0, 1):
            sys.exit(f"mujoco_hold failed: {mj.stderr.strip()}")
        subprocess.run(["cargo", "run", "--quiet", "--release", "-p", "ffsim", "--example", "open_loop_hold",
                        "--", plan, obj, series, open_loop], cwd=ROOT, check=True)
        runs = [("ffsim, the daemon", lines(truth)),
                ("ffsim, the plan's torques + PD", [r for r in lines(open_loop) if r["phase"] == "scenario"]),
                ("MuJoCo, the plan's torques + PD", lines(series))]
    print(f"The {args.object} under the demo's arm motion: each pad's force on the part (N, hand "
          "frame, the mean over the phase) and its angle to that run's reference forces.\n")
    print("| phase | pad | " + " | ".join(name for name, _ in runs) + " | ffsim (PD) to MuJoCo |")
    print("|---|---|" + "---|" * (len(runs) + 1))
    motion = {name: [] for name, _ in runs}
    for phase, t0, t1 in PHASES:
        figs = {name: phase_figures(s, t0, t1) for name, s in runs}
        for i in range(4):
            cells = [f"{fmt(f[i])} {angle_deg(f[i], r[i]):.1f}°" for f, r, *_ in figs.values()]
            fs, fm = figs[runs[1][0]][0][i], figs[runs[2][0]][0][i]
            print(f"| {phase if i == 0 else ''} | {i} | " + " | ".join(cells) +
                  f" | {angle_deg(fs, fm):.1f}°, {np.linalg.norm(fs - fm):.1f} N |")
        for name in motion:
            motion[name].append(figs[name][2:])
    print("\nThe part's motion since it was lifted (scenario time 2 s), at the end of each phase: "
          "how far it moved, how far it turned, and the most any pad slid on it.\n")
    print("| phase | " + " | ".join(name for name, _ in runs) + " |")
    print("|---|" + "---|" * len(runs))
    for k, (phase, _, _) in enumerate(PHASES):
        cells = [f"{m[k][0]:.2f} mm, {m[k][1]:.2f}°, {m[k][2]:.2f} mm" for m in motion.values()]
        print(f"| {phase} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
