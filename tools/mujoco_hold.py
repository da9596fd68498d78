#!/usr/bin/env python3
"""Holds a planned grasp in MuJoCo: physics this project did not write.

    tools/mujoco_hold.py --ffd target/debug/ffd --object config/objects/door_mirror.toml
    tools/mujoco_hold.py --ffd FFD --object PART.toml --plan PLAN.json   # a saved `ffd plan --json`
    tools/mujoco_hold.py ... --mu 0.3              # a slippery part: held false
    tools/mujoco_hold.py ... --force-scale 0.3     # 30 % of the forces: forces_agree false

It builds a MuJoCo model from the hand URDF (its <collision> shapes: MuJoCo drops <visual>) and
the part's mesh: a free body with the part's mass, centre of mass and the inertia of its mesh
as a uniform solid. The fingers are set to the plan's joint values and held with the plan's
joint torques, tau = bias + J^T f, where J is MuJoCo's own Jacobian of the pad's face centre
(mj_jac) and bias MuJoCo's gravity and velocity terms of the finger links, plus the daemon's
joint PD about the plan's q (constant torques alone let the part turn away with the pads:
`--pd-scale 0`); the ball-screw base joints q1 are held in position as the drives hold them.
The arm's fixture holds the part while the forces come on (0.3 s). It then

 1. simulates 2 s under gravity in the plan's direction (the hold), and
 2. plays the arm's motion of the demo scenario (config/scenarios/pick_rotate_bank.toml: lift,
    rotate 45 deg, bank 30 deg, back, down) as gravity turning in the hand frame, with the
    contact forces re-solved for the gravity of the moment by `ffd forces` (the same LP the
    daemon re-solves), at every 0.1 s and interpolated between.

It prints one JSON object: `held`, `max_slip_mm`, `max_displacement_mm`, `max_rotation_deg`
(of the 2 s hold), `contact_forces` per finger from MuJoCo's contact solver (the mean over
the hold's last 0.5 s, N, hand frame), their `angle_deg` and `magnitude_ratio` to the plan's
forces, `net_force_n` (|sum of the pads' forces + m g|: equilibrium), the least friction
margin (mu f_n - |f_t| about the part's surface normal, N), and the same measures over the
scenario; `forces_agree` when every pad's force is within 20 deg and 0.7-1.6x of the plan's.
Exit 0 only when the part is held through both; 1 when it is not; 2 for bad input.

The contact model (docs/mujoco.md says why):
  * Friction mu on every pad-part pair (the part's geoms have priority, so their friction is
    the pair's), an elliptic cone (condim 3: no torsional friction; a flat pad on a surface is
    several contact points, whose tangential forces resist the spin), impratio 10 and 30
    noslip iterations, so that a sticking contact does not creep as MuJoCo's soft friction
    would.
  * solref (0.004, 1): a contact time constant of 4 ms (8 steps of 0.5 ms), critically
    damped; solimp (0.95, 0.99, 0.001).
  * MuJoCo collides meshes by their convex hulls, and a part need not be convex (the door
    mirror is 7.4 mm off its hull in places). So the part collides through one convex patch
    per planned contact: the hull of the mesh's vertices within 15 mm of the contact and of
    the same vertices 2 mm towards the centre of mass (a flat face's are coplanar) (reported
    as `patch_concavity_mm`, the largest gap between a patch's vertices and its hull). Finger
    links therefore meet the part only near the contacts.
  * Joint dynamics from config/ffsim.toml (one source with the simulator): the drives'
    reflected inertia as armature, viscous friction as damping, Coulomb friction as
    frictionloss; the q1 position servo's gains.
"""
import argparse
import json
import math
import os
import struct
import subprocess
import sys
import tomllib

import mujoco
import numpy as np
from scipy.spatial import ConvexHull

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MM = 1e-3
TIMESTEP_S = 0.0005
HOLD_S = 2.0
# Before the hold, the plan's forces and gravity come on together over this long (a
# smoothstep): the simulation starts with the pads just touching and no force anywhere.
RAMP_S = 0.3
PATCH_RADIUS_MM = 15.0
PATCH_SHELL_MM = 2.0
RESOLVE_EVERY_S = 0.1
# The 2 s hold (the bounds): the part within 2 mm / 2 deg of its planned pose, no pad
# slipping 1 mm on it, all four pads touching.
HOLD_MAX_DISPLACEMENT_MM = 2.0
HOLD_MAX_ROTATION_DEG = 2.0
HOLD_MAX_SLIP_MM = 1.0
# MuJoCo's contact forces against the plan's, per pad (`forces_agree`; docs/mujoco.md: a flat pad
# tilted by up to theta_bar touches at its edge, the joint PD and the fourth joint share the
# load, and four contacts are statically indeterminate: the forces MuJoCo picks differ from the
# plan's by an internal force only, which the stiffnesses choose; the door mirror's optimal
# plan has its pads 2 and 3 carry 1.46 and 1.55 times the plan's there, with 43 N of friction
# margin left).
FORCE_ANGLE_TOL_DEG = 20.0
FORCE_RATIO_TOL = (0.7, 1.6)
# The arm's motion: held means all four pads touching and no pad slipping more than 3 mm;
# the part's pose is reported (the grasp is compliant, and gravity turns through 45 deg).
SCENARIO_MAX_SLIP_MM = 3.0
# The joint stiffness about the plan's q: the daemon's joint PID (ffctl::Gains::default,
# K_p and K_v, no integral; tests/mujoco_gains.rs keeps them equal) in SI units, q2..q5: N m/rad and N m s/rad (q2..q4), N/m and
# N s/m (q5). Constant torques alone hold no grasp: nothing resists the part turning with the
# pads (docs/mujoco.md, `--pd-scale 0`).
JOINT_KP = [30.0, 30.0, 30.0, 12000.0]
JOINT_KV = [0.110, 0.500, 0.225, 225.0]


class InputError(Exception):
    pass


def fail(msg):
    print(f"mujoco_hold: {msg}", file=sys.stderr)
    sys.exit(2)


# ---------------------------------------------------------------- inputs

def read_mesh(path):
    """Vertices (mm, n x 3) and triangles (m x 3) of an OBJ or STL file."""
    ext = os.path.splitext(path)[1].lower()
    if ext == ".obj":
        verts, faces = [], []
        with open(path) as f:
            for line in f:
                s = line.split()
                if not s:
                    continue
                if s[0] == "v":
                    verts.append([float(x) for x in s[1:4]])
                elif s[0] == "f":
                    idx = [int(x.split("/")[0]) for x in s[1:]]
                    idx = [i - 1 if i > 0 else len(verts) + i for i in idx]
                    faces += [[idx[0], idx[k], idx[k + 1]] for k in range(1, len(idx) - 1)]
        return np.array(verts), np.array(faces)
    if ext == ".stl":
        data = open(path, "rb").read()
        if data[:5] == b"solid" and b"facet" in data[:300]:
            pts = [[float(x) for x in l.split()[1:4]] for l in data.decode().splitlines()
                   if l.strip().startswith("vertex")]
        else:
            n = struct.unpack_from("<I", data, 80)[0]
            pts = [struct.unpack_from("<3f", data, 84 + 50 * k + 12 + 12 * v)
                   for k in range(n) for v in range(3)]
        verts = np.array(pts, dtype=float)
        return verts, np.arange(len(verts)).reshape(-1, 3)
    raise InputError(f"{path}: a mesh must be .obj or .stl")


def solid_inertia(verts, faces, mass):
    """Inertia tensor (kg m^2) about the origin of a closed mesh (m) as a uniform solid of
    `mass`: the sum of signed tetrahedra from the origin."""
    a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    vol = np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0
    s = a + b + c
    cov = (np.einsum("i,ij,ik->jk", vol, a, a) + np.einsum("i,ij,ik->jk", vol, b, b)
           + np.einsum("i,ij,ik->jk", vol, c, c) + np.einsum("i,ij,ik->jk", vol, s, s)) / 20.0
    total = vol.sum()
    if not total > 0:
        raise InputError("the mesh encloses no volume (is it closed and outward-facing?)")
    cov *= mass / total
    return np.trace(cov) * np.eye(3) - cov


def kabsch(p_obj, p_hand):
    """R, t with p_hand = R p_obj + t (least squares) and the largest residual."""
    co, ch = p_obj.mean(0), p_hand.mean(0)
    u, _, vt = np.linalg.svd((p_obj - co).T @ (p_hand - ch))
    d = np.sign(np.linalg.det(vt.T @ u.T))
    r = vt.T @ np.diag([1, 1, d]) @ u.T
    t = ch - r @ co
    return r, t, np.abs(p_obj @ r.T + t - p_hand).max()


def run_ffd(ffd, args, stdin=None):
    out = subprocess.run([ffd] + args, input=stdin, capture_output=True, text=True)
    if out.returncode != 0:
        raise InputError(f"ffd {' '.join(args)}: {out.stderr.strip() or out.returncode}")
    return json.loads(out.stdout)


def scenario_gravity(path):
    """g(t) in the hand frame (m/s^2) as ffsim blends the keyframes: directions linearly and
    normalised, a smoothstep in time; the hand's acceleration subtracted."""
    sc = tomllib.load(open(path, "rb"))
    g0 = sc.get("gravity_mps2", 9.81)
    keys = [(k["t_s"], np.array(k["gravity_hand"], float), np.array(k.get("accel_hand_mps2", [0, 0, 0]), float))
            for k in sc["keyframe"]]

    def at(t):
        if t <= keys[0][0]:
            return keys[0][1] / np.linalg.norm(keys[0][1]) * g0 - keys[0][2]
        for (ta, da, aa), (tb, db, ab) in zip(keys, keys[1:]):
            if t < tb:
                x = (t - ta) / (tb - ta)
                s = x * x * (3 - 2 * x)
                d = da * (1 - s) + db * s
                return d / np.linalg.norm(d) * g0 - (aa * (1 - s) + ab * s)
        return keys[-1][1] / np.linalg.norm(keys[-1][1]) * g0 - keys[-1][2]

    return at, keys[-1][0]


# ---------------------------------------------------------------- the model

def build_model(urdf, sim_cfg, part, plan, mu, verts_obj_mm, faces):
    spec = mujoco.MjSpec.from_file(urdf)
    spec.option.timestep = TIMESTEP_S
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0
    spec.option.noslip_iterations = 30
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.gravity = np.array(plan["gravity_hand"], float)
    drives = sim_cfg.get("drives", {})
    armature = drives.get("reflected_inertia", [10.0, 150.0, 600.0, 300.0, 0.2])
    viscous = drives.get("viscous_friction", [0.01, 2.0, 4.0, 2.0, 0.001])
    coulomb = drives.get("coulomb_friction", [1.5, 3.0, 6.0, 3.0, 0.1])
    # ffsim's units: kg or kg mm^2; N s/mm or N mm s/rad; N or N mm.
    si = [(1.0, 1e3, 1.0), (1e-6, 1e-3, 1e-3), (1e-6, 1e-3, 1e-3), (1e-6, 1e-3, 1e-3), (1.0, 1e3, 1.0)]
    for j in spec.joints:
        k = int(j.name.rsplit("_q", 1)[1]) - 1
        j.armature = armature[k] * si[k][0]
        j.damping = [viscous[k] * si[k][1], 0.0, 0.0]  # MuJoCo 4: polynomial damping, linear term
        j.frictionloss = coulomb[k] * si[k][2]
    for g in spec.geoms:  # the hand: touches the part, never itself
        g.contype, g.conaffinity = 1, 0
        g.condim = 3
        g.solref = [0.004, 1.0]
        g.solimp = [0.95, 0.99, 0.001, 0.5, 2.0]

    body = spec.worldbody.add_body(name="part")
    body.add_freejoint(name="part_free")
    verts_m = verts_obj_mm * MM
    body.explicitinertial = True
    body.mass = part["mass_kg"]
    body.ipos = [0, 0, 0]
    body.fullinertia = solid_inertia(verts_m, faces, part["mass_kg"])[[0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]]
    concavity = []
    for i, c in enumerate(np.array(plan["contacts_object"], float)):
        near = verts_obj_mm[np.linalg.norm(verts_obj_mm - c, axis=1) < PATCH_RADIUS_MM]
        if len(near) < 4:
            raise InputError(f"the mesh has fewer than 4 vertices within {PATCH_RADIUS_MM} mm of contact {i}")
        # The same points 2 mm towards the centre of mass too: on a flat face the vertices
        # near a contact are coplanar, a hull with no volume (Qhull: "initial simplex is flat").
        inward = -c / max(np.linalg.norm(c), 1e-9) * PATCH_SHELL_MM
        pts = np.concatenate([near, near + inward])
        hull = ConvexHull(pts)
        concavity.append(float(-(hull.equations[:, :3] @ near.T + hull.equations[:, 3:4]).max(axis=0).min()))
        mesh = spec.add_mesh(name=f"patch{i}")
        mesh.uservert = (pts[hull.vertices] * MM).flatten().tolist()
        geom = body.add_geom(name=f"part_patch{i}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"patch{i}")
        geom.contype, geom.conaffinity = 0, 1
        geom.friction = [mu, 0.0, 0.0]
        geom.priority = 1
        geom.condim = 3
        geom.solref = [0.004, 1.0]
        geom.solimp = [0.95, 0.99, 0.001, 0.5, 2.0]
        geom.rgba = [0.3, 0.5, 0.9, 1.0]
    return spec.compile(), concavity


class Hand:
    """Indices of the fingers' joints, DOFs and pads in the compiled model."""

    def __init__(self, m):
        self.qadr, self.dadr = {}, {}
        for j in range(m.njnt):
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
            if name.startswith("finger"):
                i, k = int(name[6]), int(name.rsplit("_q", 1)[1]) - 1
                self.qadr[(i, k)], self.dadr[(i, k)] = m.jnt_qposadr[j], m.jnt_dofadr[j]
        self.hand_dofs = sorted(self.dadr.values())
        self.pad_geom = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"finger{i}_pad_box") for i in range(4)]
        if min(self.pad_geom) < 0:
            raise InputError("the hand URDF has no finger<i>_pad_box collision on every pad")
        self.pad_body = [m.geom_bodyid[g] for g in self.pad_geom]
        self.part_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "part")
        self.part_qadr = m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "part_free")]
        self.part_geoms = {g for g in range(m.ngeom) if m.geom_bodyid[g] == self.part_body}

    def pad_face(self, m, d, i):
        """Centre of pad i's outer face (m) and its outward normal, world = hand frame."""
        g = self.pad_geom[i]
        r = d.geom_xmat[g].reshape(3, 3)
        return d.geom_xpos[g] + r[:, 2] * m.geom_size[g][2], r[:, 2]


def unit_angle_deg(a, b):
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na < 1e-9 or nb < 1e-9:
        return 180.0
    return math.degrees(math.acos(max(-1.0, min(1.0, float(a @ b) / (na * nb)))))


def rotation_deg(r):
    return math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(r) - 1) / 2))))


# ---------------------------------------------------------------- simulation

def pad_forces(m, d, hand):
    """Force of each pad on the part (N, world) from MuJoCo's contact solver, and the number
    of contacts per pad."""
    forces, counts = np.zeros((4, 3)), [0] * 4
    f6 = np.zeros(6)
    for k in range(d.ncon):
        c = d.contact[k]
        g1, g2 = c.geom1, c.geom2
        for i, pg in enumerate(hand.pad_geom):
            if pg in (g1, g2) and (g1 in hand.part_geoms or g2 in hand.part_geoms):
                mujoco.mj_contactForce(m, d, k, f6)
                frame = c.frame.reshape(3, 3)  # rows: normal (geom1 -> geom2), tangents
                f = frame.T @ f6[:3]  # on geom2
                forces[i] += f if g2 in hand.part_geoms else -f
                counts[i] += 1
    return forces, counts


def simulate(m, plan, hand, forces_at, gravity_at, duration_s, q_plan, q1_gains, mu, stiff, state=None,
             fixture_s=0.0):
    """Runs the hold for `duration_s`; returns a record every 5 ms and the final state. For the
    first `fixture_s` the arm's fixture holds the part still at its start pose (the pads settle
    against it while the forces come on). `stiff` scales the joint PD."""
    d = mujoco.MjData(m)
    if state is None:
        r, t, resid = kabsch(np.array(plan["contacts_object"], float), np.array(plan["contacts_hand"], float))
        if resid > 0.01:
            raise InputError(f"the plan's contacts are not one rigid pose of the part ({resid:.3f} mm off)")
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, r.flatten())
        d.qpos[hand.part_qadr:hand.part_qadr + 3] = t * MM
        d.qpos[hand.part_qadr + 3:hand.part_qadr + 7] = q
        for (i, k), a in hand.qadr.items():
            d.qpos[a] = q_plan[i][k] * (MM if k in (0, 4) else 1.0)
    else:
        mujoco.mj_setState(m, d, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    mujoco.mj_forward(m, d)
    q1_kp, q1_kd = q1_gains
    part_qpos0 = d.qpos[hand.part_qadr:hand.part_qadr + 7].copy()
    # The part's inward surface normals at the contacts, part frame (the friction cones' axes).
    r_start = d.xmat[hand.part_body].reshape(3, 3)
    normals_part = [r_start.T @ np.array(n, float) for n in plan["normals_hand"]]
    part_r0 = d.xmat[hand.part_body].reshape(3, 3).copy()
    part_p0 = d.xpos[hand.part_body].copy()
    # Each pad's face centre in the part's frame at the start: slip is how far it moves on the part.
    def pad_anchors():
        r, p0 = d.xmat[hand.part_body].reshape(3, 3), d.xpos[hand.part_body]
        return [r.T @ (hand.pad_face(m, d, i)[0] - p0) for i in range(4)]

    anchors = pad_anchors()
    jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    part_dofs = slice(m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "part_free")], None)
    steps = int(round(duration_s / TIMESTEP_S))
    recs = []
    t0 = d.time
    for n in range(steps):
        t = d.time - t0
        m.opt.gravity[:] = gravity_at(t)
        f_plan = forces_at(t)
        tau = np.zeros(m.nv)
        tau[hand.hand_dofs] = d.qfrc_bias[hand.hand_dofs]
        for i in range(4):
            p, _ = hand.pad_face(m, d, i)
            mujoco.mj_jac(m, d, jacp, jacr, p, hand.pad_body[i])
            tau += jacp.T @ f_plan[i]
        tau_pd = np.zeros(m.nv)
        for (i, k), a in hand.qadr.items():  # q2..q5: the joint PD about the plan's q
            if k > 0:
                v = hand.dadr[(i, k)]
                q_ref = q_plan[i][k] * (MM if k == 4 else 1.0)
                tau_pd[v] = stiff * (JOINT_KP[k - 1] * (q_ref - d.qpos[a]) - JOINT_KV[k - 1] * d.qvel[v])
        tau += tau_pd
        for i in (0, 1):  # q1: the ball screw, held in position by its drive
            a, v = hand.qadr[(i, 0)], hand.dadr[(i, 0)]
            tau[v] += q1_kp * (q_plan[i][0] * MM - d.qpos[a]) - q1_kd * d.qvel[v]
        tau[part_dofs] = 0.0
        d.qfrc_applied[:] = tau
        mujoco.mj_step(m, d)
        if t < fixture_s:
            d.qpos[hand.part_qadr:hand.part_qadr + 7] = part_qpos0
            d.qvel[part_dofs] = 0.0
            mujoco.mj_forward(m, d)
            anchors = pad_anchors()  # slip counts from the fixture's release
        if n % 10 == 9:
            r = d.xmat[hand.part_body].reshape(3, 3)
            p = d.xpos[hand.part_body]
            slip, margin, faces = [], [], []
            fc, counts = pad_forces(m, d, hand)
            for i in range(4):
                face, _ = hand.pad_face(m, d, i)
                faces.append(face / MM)
                rel = r.T @ (face - p) - anchors[i]
                n_part = normals_part[i]
                slip.append(float(np.linalg.norm(rel - (rel @ n_part) * n_part)) / MM)
                n_world = r @ n_part
                fn = float(fc[i] @ n_world)
                ft = float(np.linalg.norm(fc[i] - fn * n_world))
                margin.append(mu * fn - ft)
            recs.append({
                "t": t, "forces": fc, "counts": counts, "slip": slip, "margin": margin,
                "f_plan": np.array(f_plan),
                "pad_faces_mm": np.array(faces),
                "position_mm": p / MM,
                "rotation_wxyz": d.xquat[hand.part_body].copy(),
                "gravity": m.opt.gravity.copy(),
                "displacement_mm": float(np.linalg.norm(p - part_p0)) / MM,
                "rotation_deg": rotation_deg(r @ part_r0.T),
            })
            if np.linalg.norm(p - part_p0) > 0.05:  # dropped: 50 mm gone
                break
    state = np.zeros(mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(m, d, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    return recs, state


def summarise(recs, duration_s):
    complete = bool(recs) and recs[-1]["t"] >= duration_s - 0.01
    return {
        "simulated_s": round(recs[-1]["t"] if recs else 0.0, 3),
        "all_pads_touching": complete and all(min(r["counts"]) > 0 for r in recs),
        "max_slip_mm": max(max(r["slip"]) for r in recs),
        "max_displacement_mm": max(r["displacement_mm"] for r in recs),
        "max_rotation_deg": max(r["rotation_deg"] for r in recs),
        "least_friction_margin_n": min(min(r["margin"]) for r in recs),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="See docs/mujoco.md for the contact model and the output.")
    ap.add_argument("--ffd", required=True, help="the ffd binary (plans and re-solves the forces)")
    ap.add_argument("--object", required=True, help="the part's TOML (config/objects/*.toml)")
    ap.add_argument("--plan", help="a saved `ffd plan --json` (default: run ffd plan)")
    ap.add_argument("--urdf", default=os.path.join(ROOT, "config/hand.urdf"),
                    help="the hand (default config/hand.urdf; it must be the plan's hand)")
    ap.add_argument("--sim-config", default=os.path.join(ROOT, "config/ffsim.toml"),
                    help="joint dynamics and the q1 servo (default config/ffsim.toml)")
    ap.add_argument("--scenario", default=os.path.join(ROOT, "config/scenarios/pick_rotate_bank.toml"),
                    help="the arm's motion after the hold (default: the demo's)")
    ap.add_argument("--no-scenario", action="store_true", help="only the 2 s hold")
    ap.add_argument("--force-scale", type=float, default=1.0, help="scale the plan's forces (a bad plan)")
    ap.add_argument("--series", metavar="PATH",
                    help="write the scenario as JSON lines, every 10 ms (the fields of `ffd demo --truth`)")
    ap.add_argument("--pd-scale", type=float, default=1.0,
                    help="scale the joint PD's gains (default 1: the daemon's; 0: the plan's torques alone)")
    ap.add_argument("--mu", type=float, help="friction coefficient in MuJoCo (default: the part's)")
    args = ap.parse_args()
    try:
        part = tomllib.load(open(args.object, "rb"))
        sim_cfg = tomllib.load(open(args.sim_config, "rb"))
        plan = json.load(open(args.plan)) if args.plan else run_ffd(args.ffd, ["plan", "--object", args.object, "--json"])
        opt = plan["optimal"]
        opt["gravity_hand"] = plan["gravity_hand"]
        mu = args.mu if args.mu is not None else part["mu"]
        if not mu > 0:
            raise InputError("--mu must be positive")
        mesh_path = os.path.join(os.path.dirname(os.path.abspath(args.object)), part["mesh"])
        verts, faces = read_mesh(mesh_path)
        com = np.array(part.get("com_mm", [0, 0, 0]), float)
        m, concavity = build_model(args.urdf, sim_cfg, part, opt, mu, verts - com, faces)
        drives = sim_cfg.get("drives", {})
        q1_gains = (drives.get("position_kp", [2000.0])[0] * 1e3,  # N/mm -> N/m
                    drives.get("position_kd", [9.0])[0] * 1e3)     # N s/mm -> N s/m
    except (OSError, KeyError, ValueError, InputError, tomllib.TOMLDecodeError) as e:
        fail(f"{type(e).__name__}: {e}" if not isinstance(e, InputError) else str(e))

    hand = Hand(m)
    pd_scale = args.pd_scale
    q_plan = opt["q"]
    f_plan = np.array(opt["forces"], float) * args.force_scale
    d = mujoco.MjData(m)
    for (i, k), a in hand.qadr.items():
        d.qpos[a] = q_plan[i][k] * (MM if k in (0, 4) else 1.0)
    mujoco.mj_forward(m, d)
    face_offset = []
    for i in range(4):
        p, _ = hand.pad_face(m, d, i)
        face_offset.append(float(np.linalg.norm(p / MM - np.array(opt["contacts_hand"][i]))))
    if max(face_offset) > 0.5:
        fail(f"the URDF's pad faces miss the planned contacts by {max(face_offset):.3f} mm in MuJoCo")

    g_plan = np.array(plan["gravity_hand"], float)

    def ramp(t):
        x = min(max(t / RAMP_S, 0.0), 1.0)
        return x * x * (3 - 2 * x)

    hold, state = simulate(m, opt, hand, lambda t: f_plan * ramp(t), lambda t: g_plan * ramp(t),
                              RAMP_S + HOLD_S, q_plan, q1_gains, mu, pd_scale,
                              fixture_s=RAMP_S)
    hold = [r for r in hold if r["t"] >= RAMP_S]
    for r in hold:
        r["t"] -= RAMP_S
    h = summarise(hold, HOLD_S)
    tail = [r for r in hold if r["t"] >= HOLD_S - 0.5] or hold[-1:]
    f_mj = np.mean([r["forces"] for r in tail], axis=0)
    hold_ok = (h["all_pads_touching"] and h["max_slip_mm"] < HOLD_MAX_SLIP_MM
               and h["max_displacement_mm"] <= HOLD_MAX_DISPLACEMENT_MM
               and h["max_rotation_deg"] <= HOLD_MAX_ROTATION_DEG)
    out = {
        "part": part.get("name", os.path.basename(args.object)),
        "mu": mu,
        "force_scale": args.force_scale,
        "pad_face_offset_mm": [round(x, 6) for x in face_offset],
        "patch_concavity_mm": [round(x, 3) for x in concavity],
        "held": bool(hold_ok),
        **{k: (round(v, 4) if isinstance(v, float) else v) for k, v in h.items()},
        "contact_forces": [[round(x, 3) for x in f] for f in f_mj],
        "plan_forces": [[round(x, 3) for x in f] for f in f_plan],
        "angle_deg": [round(unit_angle_deg(f_mj[i], f_plan[i]), 2) for i in range(4)],
        # Where each pad's face centre ended, from its planned contact (the pad backs off by
        # the depth of its edge where it is tilted against the surface, eq. 2).
        "pad_moved_mm": [round(float(np.linalg.norm(hold[-1]["pad_faces_mm"][i] - opt["contacts_hand"][i])), 3)
                         for i in range(4)],
        # Equilibrium: the pads' forces and the part's weight sum to zero (a physics check).
        "net_force_n": round(float(np.linalg.norm(f_mj.sum(axis=0) + part["mass_kg"] * g_plan)), 4),
        "magnitude_ratio": [round(float(np.linalg.norm(f_mj[i]) / max(np.linalg.norm(f_plan[i]), 1e-9)), 3) for i in range(4)],
    }
    out["forces_agree"] = bool(max(out["angle_deg"]) <= FORCE_ANGLE_TOL_DEG
                               and all(FORCE_RATIO_TOL[0] <= x <= FORCE_RATIO_TOL[1] for x in out["magnitude_ratio"]))
    if not args.no_scenario and hold_ok:
        gravity_at, end_s = scenario_gravity(args.scenario)
        contacts = [{"normal": opt["normals_hand"][i], "limit": {"finger": i, "q": q_plan[i]}} for i in range(4)]
        times = np.arange(0.0, end_s + RESOLVE_EVERY_S, RESOLVE_EVERY_S)
        table = []
        try:
            for t in times:
                problem = {"mass_kg": part["mass_kg"], "gravity": gravity_at(t).tolist(), "com": opt["p_m"],
                           "mu": part["mu"], "edges": part.get("edges", 8), "contacts": contacts}
                sol = run_ffd(args.ffd, ["forces", "-"], json.dumps(problem))
                if sol["status"] != "optimal":
                    raise InputError(f"no grasp forces for the gravity at t = {t:.1f} s: {sol['status']}")
                table.append(np.array(sol["forces"], float) * args.force_scale)
        except InputError as e:
            fail(str(e))
        table = np.array(table)

        def forces_at(t):
            x = min(max(t / RESOLVE_EVERY_S, 0.0), len(table) - 1.0)
            k = min(int(x), len(table) - 2)
            return table[k] + (table[k + 1] - table[k]) * (x - k)

        recs, _ = simulate(m, opt, hand, forces_at, gravity_at, end_s, q_plan, q1_gains, mu, pd_scale, state)
        if args.series:
            with open(args.series, "w") as f:
                for r in recs[1::2]:
                    f.write(json.dumps({
                        "scenario_s": round(r["t"], 4),
                        "object_position_mm": r["position_mm"].tolist(),
                        "object_rotation_wxyz": r["rotation_wxyz"].tolist(),
                        "contact_force_hand": r["forces"].tolist(),
                        "force_ref_hand": r["f_plan"].tolist(),
                        "slip_mm": r["slip"],
                        "gravity_hand_mps2": r["gravity"].tolist(),
                        "contacts": r["counts"],
                    }) + "\n")
        s = summarise(recs, end_s)
        s["held"] = bool(s["all_pads_touching"] and s["max_slip_mm"] < SCENARIO_MAX_SLIP_MM)
        s["resolves"] = len(table)
        out["scenario"] = {k: (round(v, 4) if isinstance(v, float) else v) for k, v in s.items()}
        out["held"] = bool(hold_ok and s["held"])
    print(json.dumps(out))
    sys.exit(0 if out["held"] else 1)


if __name__ == "__main__":
    main()
