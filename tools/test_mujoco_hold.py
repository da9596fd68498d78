#!/usr/bin/env python3
"""Every shipped plan held in MuJoCo (CI runs this; see docs/mujoco.md).

    tools/test_mujoco_hold.py FFD

For each part in config/objects/ and a plain box (crates/ffd/tests/fixtures): `ffd plan` makes the plan, tools/mujoco_hold.py holds it for
2 s and through the demo's arm motion. Judged: the pad faces of the URDF meet the planned
contacts in MuJoCo within 0.5 mm; the part held, within 2 mm and 2 deg of its planned pose,
no pad slipping 1 mm; MuJoCo's contact forces in equilibrium with the weight and within the
stated tolerance of the plan's (`forces_agree`). And the check can fail: the door mirror on a
slippery part (mu 0.3) is `held: false`, exit 1; at 30 % of its forces, `forces_agree: false`;
a missing part is exit 2.
"""
import glob
import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPT = os.path.join(ROOT, "tools/mujoco_hold.py")
# The pads' forces and the weight, summed over the hold's last 0.5 s: the part is still.
NET_FORCE_TOL_N = 0.1


def run(ffd, *args):
    # From `/`: the script and ffd find everything they need without the working directory.
    out = subprocess.run([sys.executable, SCRIPT, "--ffd", ffd, *args], capture_output=True, text=True,
                         cwd="/")
    result = json.loads(out.stdout) if out.stdout.strip() else None
    return out.returncode, result, out.stderr


def check_part(ffd, toml):
    name = os.path.splitext(os.path.basename(toml))[0]
    code, r, err = run(ffd, "--object", toml)
    assert r is not None, f"{name}: no JSON (exit {code}): {err}"
    summary = {k: r[k] for k in ("held", "max_slip_mm", "max_displacement_mm", "max_rotation_deg",
                                 "angle_deg", "magnitude_ratio", "net_force_n", "least_friction_margin_n")}
    print(f"{name}: {json.dumps(summary)} scenario {json.dumps(r.get('scenario'))}")
    assert code == 0 and r["held"] is True, f"{name}: not held: {json.dumps(r)}"
    assert max(r["pad_face_offset_mm"]) <= 0.5, f"{name}: pad faces off the contacts {r['pad_face_offset_mm']}"
    assert r["max_slip_mm"] < 1.0, name
    assert r["max_displacement_mm"] <= 2.0 and r["max_rotation_deg"] <= 2.0, name
    assert r["all_pads_touching"], name
    assert r["net_force_n"] < NET_FORCE_TOL_N, f"{name}: not in equilibrium: {r['net_force_n']} N"
    assert r["forces_agree"], f"{name}: angles {r['angle_deg']}, magnitudes {r['magnitude_ratio']}"
    assert r["least_friction_margin_n"] > 0.0, f"{name}: a pad slides: {r['least_friction_margin_n']}"
    s = r["scenario"]
    assert s["held"] and s["all_pads_touching"] and s["resolves"] > 100, f"{name}: {s}"


def check_urdf_in_mujoco():
    """MuJoCo loads the hand URDF with a collision shape on every moving link."""
    import mujoco

    m = mujoco.MjModel.from_xml_path(os.path.join(ROOT, "config/hand.urdf"))
    moving = [b for b in range(1, m.nbody) if m.body_jntnum[b] > 0]
    assert len(moving) == 18, f"{len(moving)} moving links"
    for b in moving:
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b)
        geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == b]
        assert geoms, f"{name} has no collision geometry in MuJoCo"
        assert all(m.geom_contype[g] or m.geom_conaffinity[g] for g in geoms), name
    print(f"MuJoCo: {len(moving)} moving links, each with a collision shape; {m.ngeom} geoms")


def main():
    ffd = os.path.abspath(sys.argv[1])
    check_urdf_in_mujoco()
    parts = sorted(glob.glob(os.path.join(ROOT, "config/objects/*.toml")))
    assert len(parts) >= 3, parts
    # A plain box meshed at 5 mm: flat faces, whose points near a contact are coplanar.
    parts.append(os.path.join(ROOT, "crates/ffd/tests/fixtures/box_100x70x50.toml"))
    for toml in parts:
        check_part(ffd, toml)

    mirror = os.path.join(ROOT, "config/objects/door_mirror.toml")
    code, r, err = run(ffd, "--object", mirror, "--mu", "0.3", "--no-scenario")
    print(f"door_mirror at mu 0.3: held {r and r['held']}, exit {code}")
    assert code == 1 and r is not None and r["held"] is False, (code, r, err)
    # 30 % of the forces: the daemon's joint PD still holds the part up (along the fingers),
    # but MuJoCo's contact forces then differ from the plan's.
    code, r, err = run(ffd, "--object", mirror, "--force-scale", "0.3", "--no-scenario")
    print(f"door_mirror at 30 % of its forces: held {r and r['held']}, forces agree {r and r['forces_agree']}")
    assert r is not None and r["forces_agree"] is False, (code, r, err)

    with tempfile.TemporaryDirectory() as tmp:
        code, r, err = run(ffd, "--object", os.path.join(tmp, "missing.toml"))
        assert code == 2 and r is None and "missing.toml" in err and len(err.strip().splitlines()) == 1, (code, err)
    print("mujoco_hold: every shipped plan held; the slippery mirror dropped; bad input refused")


if __name__ == "__main__":
    main()
