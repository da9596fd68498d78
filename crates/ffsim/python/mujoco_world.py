"""The world of ffsim's MuJoCo physics (`ffsim --physics mujoco`, docs/mujoco.md).

ffsim starts this script as a child process (embedded in its binary: `python -c` reads it from
the first bytes of stdin, after a line with its length) and speaks to it over stdin and stdout; everything else (the bus, its validation, encoders, effort
noise, faults, the scenario, the seat error) stays in ffsim. Messages, little-endian:

  ffsim -> here   b"I" u32 length, JSON     build the model (once, first)
                  b"S" 85 f64               one bus cycle: gravity in the hand frame (3, m/s^2),
                                            seat offset (mm), cycle length (s), then per finger
                                            0..3 and joint q1..q5 mode, position, effort, dead
                  b"P" 8 f64                seat the part: origin (mm), hand <- part (w, x, y, z),
                                            1 = in the hand, 0 = parked out of reach
  here -> ffsim   b"J" u32 length, JSON     answer to b"I" (then a state block)
                  b"K" 119 f64              the state after each message (layout: `state()`)
                  b"E" u32 length, text     a failure, then this process ends

Units on the pipe are ffsim's (mm, rad, N, N mm); MuJoCo's are SI. The process ignores
SIGINT and SIGTERM (its parent decides when the run ends) and ends when stdin closes.
"""
import json
import math
import signal
import struct
import sys

signal.signal(signal.SIGINT, signal.SIG_IGN)
signal.signal(signal.SIGTERM, signal.SIG_IGN)

OUT = sys.stdout.buffer
IN = sys.stdin.buffer


def send(tag, payload):
    OUT.write(tag + struct.pack("<I", len(payload)) + payload)
    OUT.flush()


def die(msg):
    send(b"E", msg.encode())
    sys.exit(1)


try:
    import mujoco
    import numpy as np
except ImportError as e:
    die(f"{sys.executable} cannot import {e.name}: MuJoCo physics needs the Python packages "
        "mujoco and numpy (pip install -r tools/requirements.txt; FFHAND_PYTHON names the "
        "interpreter)")

MM = 1e-3
# Prismatic joints (q1 ball screw, q5 rack) are in mm on the pipe and m in MuJoCo.
PRISMATIC = np.array([True, False, False, False, True])
TORQUE_MODE = 2  # ffipc::axis_mode::TORQUE
POSITION_MODE = 1  # ffipc::axis_mode::POSITION


def cross(a, b):
    """a x b of two 3-vectors (numpy's cross costs tens of microseconds)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def read_exact(n):
    buf = b""
    while len(buf) < n:
        chunk = IN.read(n - len(buf))
        if not chunk:
            sys.exit(0)  # ffsim is gone
        buf += chunk
    return buf


# ------------------------------------------------------------------ the part's collision shape

def surface_points(verts, tris, spacing):
    """Points on every triangle no farther than `spacing` apart, with the triangle's normal."""
    a, b, c = verts[tris[:, 0]], verts[tris[:, 1]], verts[tris[:, 2]]
    n = np.cross(b - a, c - a)
    norm = np.linalg.norm(n, axis=1)
    keep = norm > 1e-12
    a, b, c, n, norm = a[keep], b[keep], c[keep], n[keep], norm[keep]
    n = n / norm[:, None]
    longest = np.maximum(np.linalg.norm(b - a, axis=1),
                         np.maximum(np.linalg.norm(c - b, axis=1), np.linalg.norm(a - c, axis=1)))
    steps = np.maximum(1, np.ceil(longest / spacing)).astype(int)
    pts, nrm = [], []
    for k in np.unique(steps):
        sel = steps == k
        ij = np.array([(i, j) for i in range(k + 1) for j in range(k + 1 - i)], float) / k
        u, v = ij[:, 0], ij[:, 1]
        p = (a[sel, None, :] * (1 - u - v)[None, :, None] + b[sel, None, :] * u[None, :, None]
             + c[sel, None, :] * v[None, :, None])
        pts.append(p.reshape(-1, 3))
        nrm.append(np.repeat(n[sel], len(ij), axis=0))
    return np.concatenate(pts), np.concatenate(nrm)


def surface_patches(verts, tris, cell, shell):
    """Convex patches that follow any closed mesh (mm, part frame): its surface points grouped
    by a grid of `cell`-sized cubes (each cube's points and those within a sample spacing of
    it, so neighbours overlap), each patch the hull of its points and of the same points
    `shell` inside the surface. A flat face's points alone are coplanar, a hull with no
    volume; with their inward copies every patch is a slab `shell` thick."""
    spacing = cell / 4.0
    pts, nrm = surface_points(verts, tris, spacing)
    key = np.floor(pts / cell).astype(np.int64)
    cells = {}
    for idx, k in enumerate(map(tuple, key)):
        cells.setdefault(k, []).append(idx)
    patches = []
    for k in cells:
        lo = np.array(k, float) * cell - spacing
        hi = lo + cell + 2 * spacing
        cand = [i for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)
                for i in cells.get((k[0] + dx, k[1] + dy, k[2] + dz), ())]
        cand = np.array(cand)
        p = pts[cand]
        inside = np.all((p >= lo) & (p <= hi), axis=1)
        p, n = p[inside], nrm[cand[inside]]
        if len(p) < 3:
            continue
        hull_pts = np.unique(np.round(np.concatenate([p, p - shell * n]), 6), axis=0)
        centred = hull_pts - hull_pts.mean(0)
        if len(hull_pts) < 4 or np.linalg.svd(centred, compute_uv=False)[-1] < 1e-3:
            continue  # no volume (a sliver of a degenerate mesh)
        patches.append(hull_pts)
    return patches


# ------------------------------------------------------------------ the model

class World:
    def __init__(self, cfg):
        spec = mujoco.MjSpec.from_string(cfg["urdf"])
        mj = cfg["mujoco"]
        spec.option.timestep = mj["timestep_s"]
        spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        spec.option.impratio = mj["impratio"]
        spec.option.noslip_iterations = mj["noslip_iterations"]
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        spec.memory = mj["memory_mb"] * 1024 * 1024  # the constraint arena (many patches)
        d = cfg["drives"]
        # ffsim's units: kg or kg mm^2; N s/mm or N mm s/rad; N or N mm.
        si = [(1.0, 1e3, 1.0)] + [(1e-6, 1e-3, 1e-3)] * 3 + [(1.0, 1e3, 1.0)]
        self.joints = {}  # (finger, k) -> joint name
        for j in spec.joints:
            if not j.name.startswith("finger") or "_q" not in j.name:
                continue
            i, k = int(j.name[6]), int(j.name.rsplit("_q", 1)[1]) - 1
            j.armature = d["reflected_inertia"][k] * si[k][0]
            j.damping = [d["viscous_friction"][k] * si[k][1], 0.0, 0.0]
            j.frictionloss = d["coulomb_friction"][k] * si[k][2]
            self.joints[(i, k)] = j.name
        for g in spec.geoms:
            # As in ffsim, the pads touch the part and nothing else touches anything: the
            # plan places the pads, not the links (a link in the part is not modelled).
            g.contype = 1 if g.name.endswith("_pad_box") else 0
            g.conaffinity = 0
            g.condim = 3
            g.solref = mj["solref"]
            g.solimp = mj["solimp"]
        # One position servo and one torque motor per drive: the drive's mode picks which acts
        # (the other's gain is zeroed each cycle). Both are bounded by the drive's effort limit.
        self.limit = np.array(d["effort_limit"], float)
        limit_si = self.limit * np.where(PRISMATIC, 1.0, 1e-3)
        kp_si = np.array(d["position_kp"]) * np.where(PRISMATIC, 1e3, 1e-3)
        kd_si = np.array(d["position_kd"]) * np.where(PRISMATIC, 1e3, 1e-3)
        self.kp_si, self.kd_si = kp_si, kd_si
        self.drive_keys = sorted(self.joints)
        for (i, k) in self.drive_keys:
            name = self.joints[(i, k)]
            pos = spec.add_actuator(name=f"{name}_servo", target=name)
            pos.trntype = mujoco.mjtTrn.mjTRN_JOINT
            pos.gaintype = mujoco.mjtGain.mjGAIN_FIXED
            pos.biastype = mujoco.mjtBias.mjBIAS_AFFINE
            pos.gainprm[0] = kp_si[k]
            pos.biasprm[0:3] = [0.0, -kp_si[k], -kd_si[k]]
            pos.forcelimited = True
            pos.forcerange = [-limit_si[k], limit_si[k]]
            mot = spec.add_actuator(name=f"{name}_motor", target=name)
            mot.trntype = mujoco.mjtTrn.mjTRN_JOINT
            mot.gaintype = mujoco.mjtGain.mjGAIN_FIXED
            mot.gainprm[0] = 1.0
            mot.forcelimited = True
            mot.forcerange = [-limit_si[k], limit_si[k]]

        p = cfg["part"]
        verts = np.array(p["vertices_mm"], float).reshape(-1, 3)
        tris = np.array(p["triangles"], np.int64).reshape(-1, 3)
        body = spec.worldbody.add_body(name="part")
        body.add_freejoint(name="part_free")
        body.explicitinertial = True
        body.mass = p["mass_kg"]
        body.ipos = (np.array(p["com_mm"]) * MM).tolist()
        inertia = np.array(p["inertia_kgmm2"], float).reshape(3, 3) * 1e-6
        body.fullinertia = inertia[[0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]].tolist()
        patches = surface_patches(verts, tris, mj["patch_mm"], mj["shell_mm"])
        if not patches:
            die("the part's mesh gives no collision patch (is it a closed surface?)")
        for n, pts in enumerate(patches):
            mesh = spec.add_mesh(name=f"patch{n}")
            mesh.uservert = (pts * MM).flatten().tolist()
            mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
            geom = body.add_geom(name=f"part_patch{n}", type=mujoco.mjtGeom.mjGEOM_MESH,
                                 meshname=f"patch{n}")
            geom.contype, geom.conaffinity = 0, 1
            geom.friction = [p["mu"], 0.0, 0.0]
            geom.priority = 1
            geom.condim = 3
            geom.solref = mj["solref"]
            geom.solimp = mj["solimp"]
        # The seat: a fixture (mocap body) welded to the part until the arm lifts the hand.
        seat = spec.worldbody.add_body(name="seat", mocap=True)
        weld = spec.add_equality(type=mujoco.mjtEq.mjEQ_WELD, name1="seat", name2="part")
        weld.objtype = mujoco.mjtObj.mjOBJ_BODY
        # anchor 0, relpose: the part at the seat, torquescale 1 (every entry: MjSpec's default
        # data is not all zero)
        weld.data[0:11] = [0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 1]
        weld.solref = mj["seat_solref"]
        del seat
        self.m = spec.compile()
        self.d = mujoco.MjData(self.m)
        m = self.m
        self.patches = len(patches)
        jid = {name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
               for name in self.joints.values()}
        self.qadr = np.array([m.jnt_qposadr[jid[self.joints[key]]] for key in self.drive_keys])
        self.dadr = np.array([m.jnt_dofadr[jid[self.joints[key]]] for key in self.drive_keys])
        self.scale = np.array([MM if PRISMATIC[k] else 1.0 for (_, k) in self.drive_keys])
        self.effort_scale = np.array([1.0 if PRISMATIC[k] else 1e3 for (_, k) in self.drive_keys])
        self.flat = np.array([i * 5 + k for (i, k) in self.drive_keys])
        self.servo = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR,
                                                 self.joints[key] + "_servo")
                               for key in self.drive_keys])
        self.motor = self.servo + 1
        self.kp_drive = np.array([kp_si[k] for (_, k) in self.drive_keys])
        self.kd_drive = np.array([kd_si[k] for (_, k) in self.drive_keys])
        self.pad_geom = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"finger{i}_pad_box")
                         for i in range(4)]
        if min(self.pad_geom) < 0:
            die("the hand URDF has no finger<i>_pad_box collision on every pad")
        self.pad_body = [m.geom_bodyid[g] for g in self.pad_geom]
        self.pad_index = np.full(m.ngeom, -1)  # geom -> pad 0..3, or -1
        self.pad_index[self.pad_geom] = np.arange(4)
        self.part_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "part")
        self.part_qadr = m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "part_free")]
        self.part_dadr = m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "part_free")]
        self.part_geom_lo = min(g for g in range(m.ngeom) if m.geom_bodyid[g] == self.part_body)
        self.weld = 0
        self.slip_mm = np.zeros(4)
        self.slip_speed = mj["slip_speed_mm_s"] * MM
        self.seated = False
        self.lifted = False
        self.out = np.zeros(119)  # the state block (`state`)
        self.servo_on = None  # which servos have their gains (set when the modes change)
        self.sag_per_g = self.weld_sag(np.array(cfg["gravity_hand_mps2"], float))
        q0 = np.array(cfg["initial_joints"], float).reshape(4, 5)
        self.d.qpos[self.qadr] = q0.flatten()[self.flat] * self.scale
        # Drives hold their initial posture until the first command.
        self.inputs = np.zeros((4, 5, 4))
        self.inputs[:, :, 0] = POSITION_MODE
        self.inputs[:, :, 1] = q0
        self.seat(cfg["pose"], cfg["seated"])
        self.m.opt.gravity[:] = cfg["gravity_hand_mps2"]
        mujoco.mj_forward(self.m, self.d)

    def weld_sag(self, gravity):
        """How far the part sags on its weld per m/s^2 of gravity, s^2 (measured on a copy of
        the world with the part far from the hand): the seat is set above the part by it, so
        that the part rests exactly at its pose, as on ffsim's seat."""
        g = np.linalg.norm(gravity)
        if g < 1e-9:
            return 0.0
        d = mujoco.MjData(self.m)
        far = np.array([0.0, 0.0, 10.0])
        d.qpos[self.part_qadr:self.part_qadr + 3] = far
        d.qpos[self.part_qadr + 3:self.part_qadr + 7] = [1, 0, 0, 0]
        d.mocap_pos[0] = far
        d.mocap_quat[0] = [1, 0, 0, 0]
        self.m.opt.gravity[:] = gravity
        mujoco.mj_step(self.m, d, nstep=int(0.3 / self.m.opt.timestep))
        return float((d.qpos[self.part_qadr:self.part_qadr + 3] - far) @ gravity) / (g * g)

    def seat(self, pose, seated):
        """The part at rest at `pose` (origin mm, w x y z), welded to the seat."""
        d = self.d
        pos = np.array(pose[:3], float) * MM
        quat = np.array(pose[3:7], float)
        d.qpos[self.part_qadr:self.part_qadr + 3] = pos
        d.qpos[self.part_qadr + 3:self.part_qadr + 7] = quat
        d.qvel[self.part_dadr:self.part_dadr + 6] = 0.0
        d.mocap_pos[0] = pos - self.sag_per_g * self.m.opt.gravity
        d.mocap_quat[0] = quat
        d.eq_active[self.weld] = 1
        self.lifted = False
        self.slip_mm[:] = 0.0
        self.seated = seated
        mujoco.mj_forward(self.m, d)

    def cycle(self, gravity, seat_offset_mm, dt, inputs):
        m, d = self.m, self.d
        m.opt.gravity[:] = gravity
        if seat_offset_mm > 0.0 and not self.lifted:
            d.eq_active[self.weld] = 0  # the arm lifts the hand off the fixture
            self.lifted = True
        flat = inputs.reshape(20, 4)[self.flat]
        mode, target, effort, dead = flat[:, 0], flat[:, 1], flat[:, 2], flat[:, 3] > 0.5
        servo = (mode == POSITION_MODE) & ~dead
        motor = (mode == TORQUE_MODE) & ~dead
        if self.servo_on is None or not np.array_equal(servo, self.servo_on):
            m.actuator_gainprm[self.servo, 0] = np.where(servo, self.kp_drive, 0.0)
            m.actuator_biasprm[self.servo, 1] = np.where(servo, -self.kp_drive, 0.0)
            m.actuator_biasprm[self.servo, 2] = np.where(servo, -self.kd_drive, 0.0)
            self.servo_on = servo
        d.ctrl[self.servo] = target * self.scale
        d.ctrl[self.motor] = np.where(motor, effort / self.effort_scale, 0.0)
        steps = max(1, int(round(dt / m.opt.timestep)))
        bad = d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number
        mujoco.mj_step(m, d, nstep=steps)
        if d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number != bad:
            die(f"MuJoCo diverged at {d.time:.3f} s (bad accelerations): the model is unstable")
        self.track_slip(dt)

    def pad_contacts(self):
        """Per pad: the force on the part (N, hand frame), the sum of its contact points (m),
        the number of contacts, the centre of their normal forces (m; the mean point where
        they carry none) and their moment about the part's origin (N m). The cones are elliptic, so a contact's force in its frame is
        its rows of efc_force: normal, then the two tangents."""
        d = self.d
        force, point, count = np.zeros((4, 3)), np.zeros((4, 3)), np.zeros(4)
        centre, moment = np.zeros((4, 3)), np.zeros((4, 3))
        if d.ncon == 0:
            return force, point, count, centre, moment
        con = d.contact
        geom = con.geom
        adr = con.efc_address
        part1 = geom[:, 0] >= self.part_geom_lo
        part2 = geom[:, 1] >= self.part_geom_lo
        pad = np.where(part2, geom[:, 0], geom[:, 1])
        which = self.pad_index[np.minimum(pad, len(self.pad_index) - 1)]
        keep = (part1 != part2) & (which >= 0) & (adr >= 0)
        if not keep.any():
            return force, point, count, centre, moment
        adr, which, sign = adr[keep], which[keep], np.where(part2[keep], 1.0, -1.0)
        frame = con.frame[keep].reshape(-1, 3, 3)  # rows: normal (geom1 -> geom2), tangents
        local = np.stack([d.efc_force[adr], d.efc_force[adr + 1], d.efc_force[adr + 2]], axis=1)
        f = np.einsum("nij,ni->nj", frame, local) * sign[:, None]  # on the part
        np.add.at(force, which, f)
        np.add.at(point, which, con.pos[keep])
        np.add.at(count, which, 1.0)
        np.add.at(moment, which, np.cross(con.pos[keep] - d.xpos[self.part_body], f))
        normal = np.maximum(local[:, 0], 0.0)
        pressed = np.zeros(4)
        np.add.at(pressed, which, normal)
        np.add.at(centre, which, con.pos[keep] * normal[:, None])
        for i in range(4):
            if pressed[i] > 0.0:
                centre[i] /= pressed[i]
            elif count[i] > 0:
                centre[i] = point[i] / count[i]
        return force, point, count, centre, moment

    def track_slip(self, dt):
        """Slip: how far a pad's contact slides on the part, from the relative tangential
        velocity at its mean contact point, counted while it exceeds `slip_speed_mm_s`
        (MuJoCo's soft friction creeps below that)."""
        m, d = self.m, self.d
        force, point, count, centre, moment = self.pad_contacts()
        self.force, self.count, self.centre, self.moment = force, count, centre, moment
        self.slipping = np.zeros(4, bool)
        if not count.any():
            self.slip_mm[:] = 0.0
            return
        v = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, self.part_body, v, 0)
        w_part, v_part0, c_part = v[:3].copy(), v[3:].copy(), d.xipos[self.part_body]
        for i in range(4):
            if count[i] == 0:
                self.slip_mm[i] = 0.0
                continue
            p = point[i] / count[i]
            b = self.pad_body[i]
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, b, v, 0)
            rel = (v[3:] + cross(v[:3], p - d.xipos[b])) - (v_part0 + cross(w_part, p - c_part))
            n = force[i] / max(math.sqrt(force[i] @ force[i]), 1e-12)
            t = rel - (rel @ n) * n
            vt = math.sqrt(t @ t)
            if vt > self.slip_speed:
                self.slipping[i] = True
                self.slip_mm[i] += vt * dt / MM

    def seat_force_n(self):
        """The fixture's force on the part, N (0 once lifted)."""
        d = self.d
        if not d.eq_active[self.weld]:
            return 0.0
        rows = np.flatnonzero((d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY)
                              & (d.efc_id == self.weld))
        return float(np.linalg.norm(d.efc_force[rows[:3]])) if len(rows) else 0.0

    def state(self):
        d = self.d
        out = self.out
        out[self.flat] = d.qpos[self.qadr] / self.scale
        out[20 + self.flat] = d.qvel[self.dadr] / self.scale
        force = d.actuator_force
        out[40 + self.flat] = (force[self.servo] + force[self.motor]) * self.effort_scale
        if not hasattr(self, "force"):
            self.track_slip(0.0)
        out[60:64] = self.count > 0
        out[64:68] = self.slipping
        out[68:80] = self.force.ravel()
        out[80:84] = self.slip_mm
        out[84:87] = d.xpos[self.part_body] / MM
        out[87:91] = d.xquat[self.part_body]
        out[91:95] = self.seat_force_n(), float(self.seated), float(self.patches), d.time
        out[95:107] = (self.centre / MM).ravel()
        out[107:119] = (self.moment / MM).ravel()
        return out


def main():
    try:
        serve()
    except SystemExit:
        raise
    except Exception as e:  # a bug here: say where, not just a broken pipe
        import traceback
        die(f"{type(e).__name__}: {e} ({traceback.format_exc(limit=-1).strip().splitlines()[-2].strip()})")


def serve():
    tag = read_exact(1)
    if tag != b"I":
        die(f"expected the model first, got {tag!r}")
    (n,) = struct.unpack("<I", read_exact(4))
    cfg = json.loads(read_exact(n))
    try:
        world = World(cfg)
    except Exception as e:  # MuJoCo's compiler errors, a bad mesh
        die(f"cannot build the MuJoCo model: {e}")
    m = world.m
    send(b"J", json.dumps({"patches": world.patches, "geoms": int(m.ngeom),
                           "mujoco": mujoco.__version__}).encode())
    OUT.write(b"K" + world.state().astype("<f8").tobytes())
    OUT.flush()
    while True:
        tag = read_exact(1)
        if tag == b"S":
            v = np.frombuffer(read_exact(85 * 8), "<f8")
            world.cycle(v[0:3], v[3], v[4], v[5:].reshape(4, 5, 4))
        elif tag == b"P":
            v = np.frombuffer(read_exact(8 * 8), "<f8")
            world.seat(v[:7], v[7] > 0.5)
        else:
            die(f"unknown message {tag!r}")
        OUT.write(b"K" + world.state().astype("<f8").tobytes())
        OUT.flush()


if __name__ == "__main__":
    main()
