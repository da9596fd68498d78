#!/usr/bin/env python3
"""Generates the object meshes in config/objects/ (pure Python, no dependencies).

door_mirror.obj: a door-mirror housing, about 156 x 100 x 90 mm. A superellipsoid fitted to
the contact points of the paper's Examples 1 and 3, with a tangent-plane patch blended in at
every contact point, so that the surface passes through each point with the printed normal
there (the printed normals are mutually inconsistent with one smooth convex surface, see
PAPER-NOTES 18). bracket.obj: a rounded box bracket. cylinder.obj: a capped cylinder.

The parts catalogue (config/catalogue/*.stl, binary STL, mm): parts of the kinds a car-assembly
line hands a robot, each the zero set of a signed distance function (unions and differences of
rounded boxes, cylinders and a torus) meshed by marching tetrahedra; the mesh's frame is the
part's own, its centre of mass is computed from the mesh and written into the TOML next to it.

Run from the repository root: python3 tools/make_objects.py [catalogue]
"""
import math
import struct
import sys

# Example 1 and Example 3 contact points and inward normals, object frame (mm).
CONTACTS = [
    ((69, -21, 27), (-0.94, 0.19, 0.29)), ((-67, -21, 26), (0.95, 0.28, 0.17)),
    ((-69, -21, -33), (0.92, 0.16, 0.37)), ((59, -21, -45), (-0.83, 0.04, 0.55)),
    ((76, -31, 27), (-0.99, 0.02, 0.12)), ((-72, -37, 27), (0.99, 0.06, 0.01)),
    ((-52, -28, -49), (0.44, 0.11, 0.89)), ((53, -24, -49), (-0.75, 0.01, 0.66)),
]


def norm(v):
    n = math.sqrt(sum(x * x for x in v))
    return tuple(x / n for x in v)


def sub(a, b):
    return tuple(x - y for x, y in zip(a, b))


def dot(a, b):
    return sum(x * y for x, y in zip(a, b))


def superellipsoid_radius(u, axes, e):
    """Distance from the centre along unit u to |x/a|^(2/e) + |y/b|^(2/e) + |z/c|^(2/e) = 1."""
    s = sum(abs(uk / ak) ** (2.0 / e) for uk, ak in zip(u, axes))
    return s ** (-e / 2.0)


def fit_cost(params):
    cx, cy, cz, a, b, c, e = params
    if min(a, b, c) < 20 or not 0.2 < e < 1.5:
        return 1e9
    cost = 0.0
    axes = (a, b, c)
    for p, n in CONTACTS:
        d = sub(p, (cx, cy, cz))
        r = math.sqrt(dot(d, d))
        u = norm(d)
        rs = superellipsoid_radius(u, axes, e)
        cost += (r - rs) ** 2
        # The base surface's outward normal at that direction should match the printed one.
        q = tuple(rs * x for x in u)
        g = norm(tuple(math.copysign(abs(qk / ak) ** (2.0 / e - 1.0) / ak, qk) for qk, ak in zip(q, axes)))
        cost += 400.0 * (1.0 + dot(g, norm(n)))
    # The size of a door mirror housing (about 150 x 100 x 90 mm), the centre of mass inside.
    cost += 0.5 * ((a - 78) ** 2 + (b - 50) ** 2 + (c - 45) ** 2)
    cost += 0.05 * (cx * cx + cy * cy + cz * cz)
    return cost


def nelder_mead(f, x0, step, iters=4000):
    n = len(x0)
    pts = [list(x0)] + [[x0[j] + (step[j] if j == i else 0) for j in range(n)] for i in range(n)]
    vals = [f(p) for p in pts]
    for _ in range(iters):
        order = sorted(range(n + 1), key=lambda i: vals[i])
        pts = [pts[i] for i in order]
        vals = [vals[i] for i in order]
        centroid = [sum(p[j] for p in pts[:-1]) / n for j in range(n)]
        refl = [centroid[j] + (centroid[j] - pts[-1][j]) for j in range(n)]
        fr = f(refl)
        if fr < vals[0]:
            exp = [centroid[j] + 2 * (centroid[j] - pts[-1][j]) for j in range(n)]
            fe = f(exp)
            pts[-1], vals[-1] = (exp, fe) if fe < fr else (refl, fr)
        elif fr < vals[-2]:
            pts[-1], vals[-1] = refl, fr
        else:
            con = [centroid[j] + 0.5 * (pts[-1][j] - centroid[j]) for j in range(n)]
            fc = f(con)
            if fc < vals[-1]:
                pts[-1], vals[-1] = con, fc
            else:
                pts = [pts[0]] + [[pts[0][j] + 0.5 * (p[j] - pts[0][j]) for j in range(n)] for p in pts[1:]]
                vals = [vals[0]] + [f(p) for p in pts[1:]]
    return pts[0]


def plateau(t):
    """1 up to t = 0.5 (the patch is exactly its tangent plane there), then a smooth step
    down to 0 at t = 1."""
    if t <= 0.5:
        return 1.0
    if t >= 1.0:
        return 0.0
    s = (t - 0.5) / 0.5
    return 1.0 - s * s * (3.0 - 2.0 * s)


def lat_long_mesh(radius, n_lon, n_lat):
    """Vertices and triangles of a star-shaped surface r(u) around the origin."""
    verts = [(0.0, 0.0, radius((0.0, 0.0, 1.0)))]  # north pole (+Z)
    for i in range(1, n_lat):
        theta = math.pi * i / n_lat
        for j in range(n_lon):
            phi = 2 * math.pi * j / n_lon
            u = (math.sin(theta) * math.cos(phi), math.sin(theta) * math.sin(phi), math.cos(theta))
            r = radius(u)
            verts.append(tuple(r * x for x in u))
    verts.append((0.0, 0.0, -radius((0.0, 0.0, -1.0))))
    south = len(verts) - 1
    tris = []
    ring = lambda i, j: 1 + (i - 1) * n_lon + (j % n_lon)
    for j in range(n_lon):
        tris.append((0, ring(1, j), ring(1, j + 1)))
        tris.append((south, ring(n_lat - 1, j + 1), ring(n_lat - 1, j)))
    for i in range(1, n_lat - 1):
        for j in range(n_lon):
            a, b, c, d = ring(i, j), ring(i, j + 1), ring(i + 1, j), ring(i + 1, j + 1)
            tris.append((a, c, b))
            tris.append((b, c, d))
    return verts, tris


def write_obj(path, verts, tris, offset, header):
    with open(path, "w") as f:
        for line in header:
            f.write(f"# {line}\n")
        for v in verts:
            f.write("v {:.4f} {:.4f} {:.4f}\n".format(*(x + o for x, o in zip(v, offset))))
        for t in tris:
            f.write("f {} {} {}\n".format(*(k + 1 for k in t)))


def door_mirror():
    center_axes = nelder_mead(fit_cost, [0, 5, -7, 78, 50, 45, 0.6], [5, 5, 5, 5, 5, 5, 0.1])
    cx, cy, cz, a, b, c, e = center_axes
    center = (cx, cy, cz)
    patches = []
    for i, (p, n) in enumerate(CONTACTS):
        outward = tuple(-x for x in norm(n))
        d = sub(p, center)
        nearest = min(math.dist(p, q) for j, (q, _) in enumerate(CONTACTS) if j != i)
        # Patch radius: 45 % of the distance to the nearest other contact, at most 14 mm.
        patches.append((norm(d), math.sqrt(dot(d, d)), outward, d, min(0.45 * nearest, 14.0)))

    def radius(u):
        r = superellipsoid_radius(u, (a, b, c), e)
        for (ui, ri, m, d, rad) in patches:
            ang = math.acos(max(-1.0, min(1.0, dot(u, ui))))
            w = plateau(ang * ri / rad)
            mu = dot(m, u)
            if w > 0 and mu > 1e-3:
                r_plane = dot(m, d) / mu  # the ray meets the tangent plane through the contact
                r = (1 - w) * r + w * r_plane
        return r

    verts, tris = lat_long_mesh(radius, 288, 144)
    header = [
        "door_mirror: a door-mirror housing for ffhand (tools/make_objects.py).",
        f"superellipsoid centre ({cx:.2f}, {cy:.2f}, {cz:.2f}) mm, semi-axes ({a:.2f}, {b:.2f}, {c:.2f}) mm, exponent {e:.3f},",
        "with a tangent plane blended in at each contact point of the paper's Examples 1 and 3.",
        "Object frame = centre of mass (mm).",
    ]
    write_obj("config/objects/door_mirror.obj", verts, tris, center, header)
    return center_axes


def bracket():
    axes, e = (75.0, 30.0, 30.0), 0.3
    verts, tris = lat_long_mesh(lambda u: superellipsoid_radius(u, axes, e), 192, 96)
    write_obj("config/objects/bracket.obj", verts, tris, (0, 0, 0),
              ["bracket: a rounded box bracket, 150 x 60 x 60 mm, for ffhand (tools/make_objects.py).",
               "Superellipsoid exponent 0.3; object frame = centre of mass (mm)."])


def cylinder():
    radius, half = 45.0, 60.0  # axis along X
    n = 64
    verts = []
    rings = [-half + 2 * half * k / 20 for k in range(21)]
    for x in rings:
        for j in range(n):
            phi = 2 * math.pi * j / n
            verts.append((x, radius * math.cos(phi), radius * math.sin(phi)))
    tris = []
    for k in range(len(rings) - 1):
        for j in range(n):
            a, b = k * n + j, k * n + (j + 1) % n
            c, d = a + n, b + n
            tris += [(a, b, c), (b, d, c)]
    for cap, x, flip in ((0, -half, True), (len(rings) - 1, half, False)):
        center = len(verts)
        verts.append((x, 0.0, 0.0))
        for j in range(n):
            a, b = cap * n + j, cap * n + (j + 1) % n
            tris.append((center, b, a) if flip else (center, a, b))
    write_obj("config/objects/cylinder.obj", verts, tris, (0, 0, 0),
              ["cylinder: a capped cylinder, radius 45 mm, length 120 mm along X, for ffhand",
               "(tools/make_objects.py). Object frame = centre of mass (mm)."])


# ---- The parts catalogue -------------------------------------------------------------------

def sd_box(p, c, half, r=0.0):
    """Signed distance to a box centred at c with half-extents half, edges rounded by r."""
    q = [abs(p[k] - c[k]) - half[k] + r for k in range(3)]
    outside = math.sqrt(sum(max(x, 0.0) ** 2 for x in q))
    return outside + min(max(q), 0.0) - r


def sd_cylinder(p, c, axis, radius, half_len, r=0.0):
    """Capped cylinder along the coordinate axis `axis` (0, 1, 2), edges rounded by r."""
    d = [p[k] - c[k] for k in range(3)]
    radial = math.sqrt(sum(d[k] ** 2 for k in range(3) if k != axis))
    q = (radial - radius + r, abs(d[axis]) - half_len + r)
    return math.hypot(max(q[0], 0.0), max(q[1], 0.0)) + min(max(q), 0.0) - r


def sd_torus_arc(p, c, major, minor):
    """A torus in the XY plane around c (major radius, tube radius), the half with y >= c_y."""
    d = [p[k] - c[k] for k in range(3)]
    if d[1] < 0:
        # Beyond the arc: distance to the two end discs' circles, as capsules.
        ends = [math.dist((d[0], d[1], d[2]), (s * major, 0.0, 0.0)) - minor for s in (-1, 1)]
        return min(ends)
    ring = math.hypot(d[0], d[1]) - major
    return math.hypot(ring, d[2]) - minor


def march(sdf, lo, hi, h):
    """Marching tetrahedra over the box [lo, hi] at spacing h: triangles of sdf = 0, wound
    outward (counter-clockwise seen from where sdf > 0), vertices shared along grid edges."""
    n = [int(math.ceil((hi[k] - lo[k]) / h)) + 1 for k in range(3)]
    grid = {}
    for i in range(n[0]):
        for j in range(n[1]):
            for k in range(n[2]):
                grid[(i, j, k)] = sdf((lo[0] + i * h, lo[1] + j * h, lo[2] + k * h))
    pos = lambda g: (lo[0] + g[0] * h, lo[1] + g[1] * h, lo[2] + g[2] * h)
    verts, index, tris = [], {}, []

    def vertex(a, b):
        key = (a, b) if a < b else (b, a)
        if key not in index:
            va, vb = grid[a], grid[b]
            t = va / (va - vb)
            pa, pb = pos(a), pos(b)
            index[key] = len(verts)
            verts.append(tuple(pa[m] + t * (pb[m] - pa[m]) for m in range(3)))
        return index[key]

    def emit(tri, outside_dir):
        a, b, c = (verts[t] for t in tri)
        nrm = cross(sub(b, a), sub(c, a))
        tris.append(tri if dot(nrm, outside_dir) > 0 else (tri[0], tri[2], tri[1]))

    # Six tetrahedra around the cube's main diagonal (the same split in every cube).
    corner = lambda i, j, k, m: (i + (m & 1), j + ((m >> 1) & 1), k + ((m >> 2) & 1))
    tets = [(0, 1, 3, 7), (0, 3, 2, 7), (0, 2, 6, 7), (0, 6, 4, 7), (0, 4, 5, 7), (0, 5, 1, 7)]
    for i in range(n[0] - 1):
        for j in range(n[1] - 1):
            for k in range(n[2] - 1):
                cs = [corner(i, j, k, m) for m in range(8)]
                vals = [grid[c] for c in cs]
                if min(vals) >= 0 or max(vals) < 0:
                    continue
                for tet in tets:
                    g = [cs[m] for m in tet]
                    inside = [x for x in g if grid[x] < 0]
                    outside = [x for x in g if grid[x] >= 0]
                    if not inside or not outside:
                        continue
                    ci = [sum(pos(x)[m] for x in inside) / len(inside) for m in range(3)]
                    co = [sum(pos(x)[m] for x in outside) / len(outside) for m in range(3)]
                    out_dir = sub(co, ci)
                    if len(inside) == 1 or len(outside) == 1:
                        lone, rest = (inside[0], outside) if len(inside) == 1 else (outside[0], inside)
                        emit(tuple(vertex(lone, r) for r in rest), out_dir)
                    else:
                        a, b = inside
                        c, d = outside
                        q = [vertex(a, c), vertex(a, d), vertex(b, d), vertex(b, c)]
                        emit((q[0], q[1], q[2]), out_dir)
                        emit((q[0], q[2], q[3]), out_dir)
    return verts, tris


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def volume_and_centroid(verts, tris):
    """Volume (mm³) and centroid of a closed, outward-wound mesh (divergence theorem)."""
    vol, c = 0.0, [0.0, 0.0, 0.0]
    for t in tris:
        a, b, d = (verts[k] for k in t)
        v6 = dot(a, cross(b, d))
        vol += v6
        for m in range(3):
            c[m] += v6 * (a[m] + b[m] + d[m])
    return vol / 6.0, tuple(x / (4.0 * vol) for x in c)


def write_stl(path, verts, tris, header):
    with open(path, "wb") as f:
        f.write(header.encode()[:80].ljust(80, b" "))
        f.write(struct.pack("<I", len(tris)))
        for t in tris:
            a, b, c = (verts[k] for k in t)
            n = cross(sub(b, a), sub(c, a))
            ln = math.sqrt(dot(n, n)) or 1.0
            f.write(struct.pack("<12fH", *(x / ln for x in n), *a, *b, *c, 0))


# name: (description, signed distance, box, mesh spacing, density kg/m³, mu, mu's source)
CATALOGUE = {
    "l_bracket": (
        "a steel L-bracket: two 80 x 60 x 6 mm legs at a right angle, 4 mm fillets",
        lambda p: min(sd_box(p, (0, 3, 0), (40, 3, 30), 1.5), sd_box(p, (-37, 40, 0), (3, 40, 30), 1.5),
                      max(sd_box(p, (-30, 10, 0), (4, 4, 30)), -sd_cylinder(p, (-26, 14, 0), 2, 4, 31))),
        ((-44, -4, -34), (44, 84, 34)), 2.5, 7850, 1.0, "urethane on bare steel",
    ),
    "flanged_ring": (
        "an aluminium flanged ring: a tube 70 mm across, 10 mm wall, 40 mm high, on a 100 mm flange 8 mm thick",
        lambda p: max(min(sd_cylinder(p, (0, 20, 0), 1, 35, 20, 1.0), sd_cylinder(p, (0, 4, 0), 1, 50, 4, 1.0)),
                      -sd_cylinder(p, (0, 20, 0), 1, 25, 22)),
        ((-54, -4, -54), (54, 44, 54)), 3.0, 2700, 1.1, "urethane on machined aluminium",
    ),
    "door_handle": (
        "an exterior door handle (zinc die-cast): a 150 x 24 x 18 mm grip on two posts",
        lambda p: min(sd_box(p, (0, 0, 0), (75, 12, 9), 7.0),
                      sd_box(p, (-55, 0, -20), (9, 9, 14), 3.0), sd_box(p, (55, 0, -20), (9, 9, 14), 3.0)),
        ((-79, -16, -38), (79, 16, 13)), 2.6, 6600 * 0.45, 0.9, "urethane on chromed zinc (a cored casting, 45 % solid)",
    ),
    "clip": (
        "a nylon wiring-harness clip: a 60 mm ring of 7 mm section on a 50 x 20 x 12 mm foot",
        lambda p: min(sd_torus_arc(p, (0, 14, 0), 26, 7), sd_box(p, (0, 4, 0), (33, 6, 10), 2.0)),
        ((-37, -6, -14), (37, 50, 14)), 2.0, 1140, 0.6, "urethane on PA66",
    ),
    "housing_boss": (
        "a cast-aluminium pump housing: a 120 x 80 x 60 mm block, 8 mm edge rounds, a 36 mm boss 25 mm tall on top",
        lambda p: min(sd_box(p, (0, 0, 0), (60, 30, 40), 8.0), sd_cylinder(p, (20, 42, 0), 1, 18, 14, 2.0)),
        ((-64, -34, -44), (64, 60, 44)), 4.0, 2700 * 0.55, 1.0, "urethane on as-cast aluminium (a cored casting, 55 % solid)",
    ),
}


def catalogue():
    import os
    os.makedirs("config/catalogue", exist_ok=True)
    for name, (what, sdf, (lo, hi), h, density, mu, mu_src) in CATALOGUE.items():
        verts, tris = march(sdf, lo, hi, h)
        vol, com = volume_and_centroid(verts, tris)
        mass = density * vol * 1e-9
        write_stl(f"config/catalogue/{name}.stl", verts, tris, f"ffhand catalogue: {name}")
        with open(f"config/catalogue/{name}.toml", "w") as f:
            f.write(f"# {what}.\n")
            f.write(f"# Mesh: tools/make_objects.py catalogue ({len(tris)} triangles, {vol / 1000:.1f} cm³);\n")
            f.write("# no [initial] table: the planner synthesises the grasp from the mesh.\n")
            f.write(f'name = "{name}"\n')
            f.write(f"mass_kg = {mass:.3f}{' ' * 8}# {density:.0f} kg/m³ × the mesh's volume\n")
            f.write("com_mm = [{:.2f}, {:.2f}, {:.2f}]   # the mesh's centroid\n".format(*com))
            f.write(f"mu = {mu}{' ' * 16}# {mu_src} (an estimate)\n")
            f.write(f'mesh = "{name}.stl"\n')
        print(f"{name}: {len(tris)} triangles, {vol / 1000:.1f} cm³, {mass:.3f} kg, com {tuple(round(x, 2) for x in com)}")


if __name__ == "__main__":
    if sys.argv[1:] == ["catalogue"]:
        catalogue()
    else:
        print("door mirror fit:", door_mirror())
        bracket()
        cylinder()
