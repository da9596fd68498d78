#!/usr/bin/env python3
"""Generates the object meshes in config/objects/ (pure Python, no dependencies).

door_mirror.obj: a door-mirror housing, about 156 x 100 x 90 mm. A superellipsoid fitted to
the contact points of the paper's Examples 1 and 3, with a tangent-plane patch blended in at
every contact point, so that the surface passes through each point with the printed normal
there (the printed normals are mutually inconsistent with one smooth convex surface, see
PAPER-NOTES 18). bracket.obj: a rounded box bracket. cylinder.obj: a capped cylinder.

Run from the repository root: python3 tools/make_objects.py
"""
import math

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


if __name__ == "__main__":
    print("door mirror fit:", door_mirror())
    bracket()
    cylinder()
