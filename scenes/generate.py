#!/usr/bin/env python3
"""Writes the bundled glTF 2.0 scenes (scenes/) and analytic test scenes (tests/scenes/).

Standard library only, deterministic: running it again rewrites the same bytes.
Units are metres, y is up, glTF cameras/lights look down their local -z. Scenes are
designed in radiometric numbers (DESIGN.md section 3): point/spot intensity in W/sr,
directional in W/m^2, emissiveFactor x KHR_materials_emissive_strength = emitted radiance.
The files hold light intensities as the glTF specification defines them, candela and
lux: the radiometric value x 683 lm/W (what the tools read by default, --light-units
spec); expected.json keeps the radiometric values.

    python3 scenes/generate.py            # (re)write every scene, then verify them
    python3 scenes/generate.py --verify   # only verify the files already on disk
"""

import argparse
import base64
import json
import math
import os
import struct

# --------------------------------------------------------------------------- vectors

def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def scale(a, s):
    return (a[0] * s, a[1] * s, a[2] * s)


def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def length(a):
    return math.sqrt(dot(a, a))


def normalize(a):
    n = length(a)
    return (a[0] / n, a[1] / n, a[2] / n)


# ----------------------------------------------------------------------- quaternions
# glTF order [x, y, z, w]; unit quaternions rotate column vectors.

QUAT_IDENTITY = (0.0, 0.0, 0.0, 1.0)


def quat_axis_angle(axis, angle):
    x, y, z = normalize(axis)
    s = math.sin(angle / 2.0)
    return (x * s, y * s, z * s, math.cos(angle / 2.0))


def quat_mul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)


def quat_normalize(q):
    n = math.sqrt(sum(c * c for c in q))
    return tuple(c / n for c in q)


def quat_rotate(q, v):
    u = q[:3]
    w = q[3]
    t = scale(cross(u, v), 2.0)
    return add(add(v, scale(t, w)), cross(u, t))


def quat_from_basis(x, y, z):
    """Quaternion of the rotation whose matrix has columns x, y, z (orthonormal)."""
    m00, m01, m02 = x[0], y[0], z[0]
    m10, m11, m12 = x[1], y[1], z[1]
    m20, m21, m22 = x[2], y[2], z[2]
    trace = m00 + m11 + m22
    if trace > 0.0:
        s = 0.5 / math.sqrt(trace + 1.0)
        q = ((m21 - m12) * s, (m02 - m20) * s, (m10 - m01) * s, 0.25 / s)
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        q = (0.25 * s, (m01 + m10) / s, (m02 + m20) / s, (m21 - m12) / s)
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        q = ((m01 + m10) / s, 0.25 * s, (m12 + m21) / s, (m02 - m20) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        q = ((m02 + m20) / s, (m12 + m21) / s, 0.25 * s, (m10 - m01) / s)
    q = quat_normalize(q)
    return q if q[3] >= 0.0 else tuple(-c for c in q)


def quat_look_along(forward, up=(0.0, 1.0, 0.0)):
    """Rotation taking local -z to `forward` and local +y as close to `up` as possible."""
    f = normalize(forward)
    z = scale(f, -1.0)
    x = normalize(cross(up, z))
    y = cross(z, x)
    q = quat_from_basis(x, y, z)
    assert length(sub(quat_rotate(q, (0.0, 0.0, -1.0)), f)) < 1e-9
    return q


def quat_yaw(angle):
    """Rotation about +y; angle 0 keeps +z, angle a takes +z to (sin a, 0, cos a)."""
    return quat_axis_angle((0.0, 1.0, 0.0), angle)


# -------------------------------------------------------------------- 4x4 matrices
# Row-major nested tuples, column-vector convention.

def mat_trs(t=None, r=None, s=None):
    t = t or (0.0, 0.0, 0.0)
    r = r or QUAT_IDENTITY
    s = s or (1.0, 1.0, 1.0)
    cols = [scale(quat_rotate(r, e), k) for e, k in
            (((1.0, 0.0, 0.0), s[0]), ((0.0, 1.0, 0.0), s[1]), ((0.0, 0.0, 1.0), s[2]))]
    return tuple(tuple(cols[c][row] for c in range(3)) + (t[row],) for row in range(3)) + \
        ((0.0, 0.0, 0.0, 1.0),)


def mat_mul(a, b):
    return tuple(tuple(sum(a[i][k] * b[k][j] for k in range(4)) for j in range(4))
                 for i in range(4))


def mat_point(m, p):
    return tuple(m[i][0] * p[0] + m[i][1] * p[1] + m[i][2] * p[2] + m[i][3] for i in range(3))


def mat_vector(m, v):
    return tuple(m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2] for i in range(3))


# ---------------------------------------------------------------------------- meshes

DEGENERATE_AREA2 = 1e-16  # |cross|^2 below this (area below 5e-9 m^2) is dropped


class Mesh:
    """Indexed triangles with per-vertex position, unit normal and TEXCOORD_0.

    Triangles are wound counter-clockwise seen from the side their vertex normals point
    to; triangles of zero area (poles and apexes of grids) are never emitted.
    """

    def __init__(self):
        self.positions = []
        self.normals = []
        self.uvs = []
        self.triangles = []

    def vertex(self, p, n, uv):
        self.positions.append(tuple(float(c) for c in p))
        self.normals.append(normalize(n))
        self.uvs.append((float(uv[0]), float(uv[1])))
        return len(self.positions) - 1

    def triangle(self, a, b, c):
        pa, pb, pc = self.positions[a], self.positions[b], self.positions[c]
        g = cross(sub(pb, pa), sub(pc, pa))
        if dot(g, g) < DEGENERATE_AREA2:
            return
        if dot(g, add(add(self.normals[a], self.normals[b]), self.normals[c])) < 0.0:
            b, c = c, b
        self.triangles.append((a, b, c))

    def grid(self, rows):
        """rows[r][c] = (position, normal, uv); two triangles per grid cell."""
        ids = [[self.vertex(*v) for v in row] for row in rows]
        for r in range(len(ids) - 1):
            for c in range(len(ids[r]) - 1):
                v00, v01 = ids[r][c], ids[r][c + 1]
                v10, v11 = ids[r + 1][c], ids[r + 1][c + 1]
                self.triangle(v00, v01, v11)
                self.triangle(v00, v11, v10)
        return self

    def extend(self, *others):
        for other in others:
            base = len(self.positions)
            self.positions += other.positions
            self.normals += other.normals
            self.uvs += other.uvs
            self.triangles += [(a + base, b + base, c + base) for a, b, c in other.triangles]
        return self

    def transformed(self, translation=(0.0, 0.0, 0.0), rotation=QUAT_IDENTITY, uniform_scale=1.0):
        out = Mesh()
        out.positions = [add(quat_rotate(rotation, scale(p, uniform_scale)), translation)
                         for p in self.positions]
        out.normals = [normalize(quat_rotate(rotation, n)) for n in self.normals]
        out.uvs = list(self.uvs)
        out.triangles = list(self.triangles)
        return out

    def compacted(self):
        """Drops vertices no triangle uses (left over at grid poles)."""
        remap = {}
        out = Mesh()
        for tri in self.triangles:
            for v in tri:
                if v not in remap:
                    remap[v] = len(out.positions)
                    out.positions.append(self.positions[v])
                    out.normals.append(self.normals[v])
                    out.uvs.append(self.uvs[v])
        out.triangles = [tuple(remap[v] for v in tri) for tri in self.triangles]
        return out

    def area(self, matrix=None):
        total = 0.0
        for a, b, c in self.triangles:
            pa, pb, pc = (self.positions[v] if matrix is None else mat_point(matrix, self.positions[v])
                          for v in (a, b, c))
            total += 0.5 * length(cross(sub(pb, pa), sub(pc, pa)))
        return total


def merge(*meshes):
    return Mesh().extend(*meshes)


def quad(origin, u, v, nu=1, nv=1):
    """Parallelogram origin + s*u + t*v, s,t in [0,1]; normal along cross(u, v)."""
    n = normalize(cross(u, v))
    rows = [[(add(origin, add(scale(u, i / nu), scale(v, j / nv))), n, (i / nu, j / nv))
             for i in range(nu + 1)] for j in range(nv + 1)]
    return Mesh().grid(rows)


def rect_y(x0, x1, z0, z1, y, up=True, nx=1, nz=1):
    """Horizontal rectangle at height y facing +y (up) or -y."""
    assert x0 < x1 and z0 < z1
    if up:
        return quad((x0, y, z1), (x1 - x0, 0.0, 0.0), (0.0, 0.0, z0 - z1), nx, nz)
    return quad((x0, y, z0), (x1 - x0, 0.0, 0.0), (0.0, 0.0, z1 - z0), nx, nz)


def rect_x(z0, z1, y0, y1, x, facing_positive=True, nz=1, ny=1):
    """Rectangle in the plane x = const facing +x or -x."""
    assert z0 < z1 and y0 < y1
    if facing_positive:
        return quad((x, y0, z1), (0.0, 0.0, z0 - z1), (0.0, y1 - y0, 0.0), nz, ny)
    return quad((x, y0, z0), (0.0, 0.0, z1 - z0), (0.0, y1 - y0, 0.0), nz, ny)


def rect_z(x0, x1, y0, y1, z, facing_positive=True, nx=1, ny=1):
    """Rectangle in the plane z = const facing +z or -z."""
    assert x0 < x1 and y0 < y1
    if facing_positive:
        return quad((x0, y0, z), (x1 - x0, 0.0, 0.0), (0.0, y1 - y0, 0.0), nx, ny)
    return quad((x1, y0, z), (x0 - x1, 0.0, 0.0), (0.0, y1 - y0, 0.0), nx, ny)


def box(size, center=(0.0, 0.0, 0.0), divisions=(1, 1, 1)):
    """Axis-aligned box with outward normals; divisions per axis on every face."""
    h = scale(size, 0.5)
    axes = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    m = Mesh()
    for a in range(3):
        b, c = (a + 1) % 3, (a + 2) % 3
        for sign in (1.0, -1.0):
            u, v, nu, nv = scale(axes[b], size[b]), scale(axes[c], size[c]), divisions[b], divisions[c]
            if sign < 0.0:
                u, v, nu, nv = v, u, nv, nu
            origin = sub(add(center, scale(axes[a], sign * h[a])), add(scale(u, 0.5), scale(v, 0.5)))
            m.extend(quad(origin, u, v, nu, nv))
    return m


def box_between(lo, hi, divisions=(1, 1, 1)):
    return box(sub(hi, lo), scale(add(lo, hi), 0.5), divisions)


def _profile_normals(points):
    """Smooth normals of a (r, y) polyline: the right-hand side of the direction of travel."""
    seg = []
    for (r0, y0), (r1, y1) in zip(points, points[1:]):
        seg.append(normalize((y1 - y0, -(r1 - r0), 0.0))[:2])
    normals = []
    for k in range(len(points)):
        a = seg[k - 1] if k > 0 else seg[k]
        b = seg[k] if k < len(seg) else seg[k - 1]
        n = (a[0] + b[0], a[1] + b[1])
        ln = math.hypot(*n)
        normals.append((n[0] / ln, n[1] / ln))
    return normals


def lathe(strips, segments):
    """Surface of revolution about +y.

    strips: smooth pieces of the profile, each a list of (r, y) or (r, y, nr, ny). Without
    explicit normals a strip's outside is the right-hand side of its direction of travel in
    the (r, y) half-plane (trace bottom -> outward -> up -> inward). Corners between strips
    are sharp. Points with r = 0 produce fans, not degenerate triangles.
    """
    cos_sin = [(math.cos(2.0 * math.pi * i / segments), math.sin(2.0 * math.pi * i / segments))
               for i in range(segments)]
    total = sum(math.hypot(b[0] - a[0], b[1] - a[1])
                for s in strips for a, b in zip(s, s[1:])) or 1.0
    m = Mesh()
    travelled = 0.0
    for strip in strips:
        points = [(p[0], p[1]) for p in strip]
        normals = ([(p[2], p[3]) for p in strip] if len(strip[0]) == 4 else _profile_normals(points))
        rows = []
        for k, ((r, y), (nr, ny)) in enumerate(zip(points, normals)):
            if k > 0:
                travelled += math.hypot(r - points[k - 1][0], y - points[k - 1][1])
            r = 0.0 if abs(r) < 1e-12 else r
            row = []
            for i in range(segments + 1):
                c, s = cos_sin[i % segments]
                row.append(((r * s, y, r * c), (nr * s, ny, nr * c), (i / segments, travelled / total)))
            rows.append(row)
        m.grid(rows)
    return m


def sphere_profile(radius, rings, center_y=0.0, inward=False, theta0=0.0, theta1=math.pi):
    """(r, y, nr, ny) points of a meridian from polar angle theta0 to theta1 (0 = -y pole)."""
    sign = -1.0 if inward else 1.0
    pts = []
    for k in range(rings + 1):
        t = theta0 + (theta1 - theta0) * k / rings
        s, c = math.sin(t), -math.cos(t)
        pts.append((radius * s, center_y + radius * c, sign * s, sign * c))
    return pts


def uv_sphere(radius, segments, rings, inward=False):
    return lathe([sphere_profile(radius, rings, inward=inward)], segments)


def cylinder(radius, height, segments, stacks=1, caps=True):
    """Cylinder on the +y axis from y = 0 to y = height."""
    side = [(radius, height * k / stacks, 1.0, 0.0) for k in range(stacks + 1)]
    strips = [side]
    if caps:
        strips = [[(0.0, 0.0, 0.0, -1.0), (radius, 0.0, 0.0, -1.0)], side,
                  [(radius, height, 0.0, 1.0), (0.0, height, 0.0, 1.0)]]
    return lathe(strips, segments)


def cone(radius, height, segments, stacks=1):
    """Solid cone: base disk at y = 0, apex at y = height."""
    n = normalize((height, radius, 0.0))
    side = [(radius * (1.0 - k / stacks), height * k / stacks, n[0], n[1]) for k in range(stacks + 1)]
    return lathe([[(0.0, 0.0, 0.0, -1.0), (radius, 0.0, 0.0, -1.0)], side], segments)


def capsule(radius, length_, segments, rings=8, stacks=4):
    """Capsule on the +y axis from y = 0 to y = length_ (hemispherical ends)."""
    bottom = sphere_profile(radius, rings, radius, theta0=0.0, theta1=math.pi / 2)
    side = [(radius, radius + (length_ - 2 * radius) * k / stacks, 1.0, 0.0) for k in range(1, stacks)]
    top = sphere_profile(radius, rings, length_ - radius, theta0=math.pi / 2, theta1=math.pi)
    return lathe([bottom + side + top], segments)


def disk(radius, segments, y=0.0, facing_up=True, rings=1):
    ny = 1.0 if facing_up else -1.0
    strip = [(radius * k / rings, y, 0.0, ny) for k in range(rings + 1)]
    if not facing_up:
        strip.reverse()
    return lathe([strip], segments)


def torus(major, minor, segments, sides):
    rows = []
    for j in range(sides + 1):
        a = 2.0 * math.pi * (j % sides) / sides
        row = []
        for i in range(segments + 1):
            b = 2.0 * math.pi * (i % segments) / segments
            n = (math.cos(a) * math.sin(b), math.sin(a), math.cos(a) * math.cos(b))
            centre = (major * math.sin(b), 0.0, major * math.cos(b))
            row.append((add(centre, scale(n, minor)), n, (i / segments, j / sides)))
        rows.append(row)
    return Mesh().grid(rows)


# ---------------------------------------------------------------------- glTF writer

FLOAT, UINT = 5126, 5125
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963
LUMENS_PER_WATT = 683.0  # glTF's photometric light units from radiometric ones (as Blender converts)


def r6(x):
    """Short, stable JSON number (no -0.0)."""
    v = round(float(x), 6)
    return 0.0 if v == 0.0 else v


def vec(values, digits=6):
    out = []
    for x in values:
        v = round(float(x), digits)
        out.append(0.0 if v == 0.0 else v)
    return out


def f32(x):
    return struct.unpack("<f", struct.pack("<f", x))[0]


def f32_json(x):
    """Shortest decimal that parses back to the same float32 value."""
    v = f32(x)
    for digits in range(1, 10):
        s = float("%.*g" % (digits, v))
        if f32(s) == v:
            return 0.0 if s == 0.0 else s
    return v


class Gltf:
    """Accumulates one glTF document and its single binary buffer."""

    def __init__(self, scene_name):
        self.scene_name = scene_name
        self.doc = {"asset": {"version": "2.0", "generator": "iCheat scenes/generate.py"}}
        self.extensions = set()
        self.bin = bytearray()
        self.nodes, self.meshes, self.materials, self.accessors, self.views = [], [], [], [], []
        self.cameras, self.lights, self.animations = [], [], []
        self.light_radiometric = []  # W/sr or W/m^2 of each light, as designed
        self.material_index = {}
        self.mesh_parts = []      # per mesh: list of (Mesh, material index)
        self.parent = {}

    # -- binary data
    def _view(self, data, target=None):
        while len(self.bin) % 4:
            self.bin.append(0)
        view = {"buffer": 0, "byteOffset": len(self.bin), "byteLength": len(data)}
        if target is not None:
            view["target"] = target
        self.bin += data
        self.views.append(view)
        return len(self.views) - 1

    def _accessor(self, values, kind, component=FLOAT, target=ARRAY_BUFFER, minmax=False):
        width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[kind]
        flat = [c for v in values for c in (v if width > 1 else (v,))]
        fmt = "<%d%s" % (len(flat), "f" if component == FLOAT else "I")
        acc = {"bufferView": self._view(struct.pack(fmt, *flat), target), "componentType": component,
               "count": len(values), "type": kind}
        if minmax:
            rows = [v if width > 1 else (v,) for v in values]
            acc["min"] = [f32_json(min(r[k] for r in rows)) for k in range(width)]
            acc["max"] = [f32_json(max(r[k] for r in rows)) for k in range(width)]
        self.accessors.append(acc)
        return len(self.accessors) - 1

    # -- materials, meshes
    def material(self, name, base=(0.8, 0.8, 0.8), metallic=0.0, roughness=1.0, emissive=None,
                 strength=1.0, specular_factor=None, double_sided=False):
        if name in self.material_index:
            return self.material_index[name]
        mat = {"name": name, "pbrMetallicRoughness": {
            "baseColorFactor": vec(tuple(base) + (1.0,)), "metallicFactor": r6(metallic),
            "roughnessFactor": r6(roughness)}}
        ext = {}
        if emissive is not None:
            mat["emissiveFactor"] = vec(emissive)
            if strength != 1.0:
                ext["KHR_materials_emissive_strength"] = {"emissiveStrength": r6(strength)}
        if specular_factor is not None:
            ext["KHR_materials_specular"] = {"specularFactor": r6(specular_factor)}
        if ext:
            mat["extensions"] = ext
            self.extensions.update(ext)
        if double_sided:
            mat["doubleSided"] = True
        self.materials.append(mat)
        self.material_index[name] = len(self.materials) - 1
        return self.material_index[name]

    def mesh(self, name, parts):
        """parts: list of (Mesh, material index) -> one primitive each."""
        prims, kept = [], []
        for m, material in parts:
            m = m.compacted()
            assert m.triangles, name
            prims.append({
                "attributes": {
                    "POSITION": self._accessor(m.positions, "VEC3", minmax=True),
                    "NORMAL": self._accessor(m.normals, "VEC3"),
                    "TEXCOORD_0": self._accessor(m.uvs, "VEC2")},
                "indices": self._accessor([i for t in m.triangles for i in t], "SCALAR", UINT,
                                          ELEMENT_ARRAY_BUFFER),
                "material": material, "mode": 4})
            kept.append((m, material))
        self.meshes.append({"name": name, "primitives": prims})
        self.mesh_parts.append(kept)
        return len(self.meshes) - 1

    # -- nodes
    def node(self, name, mesh=None, translation=None, rotation=None, scale_=None, children=(),
             camera=None, light=None):
        assert all(n["name"] != name for n in self.nodes), "duplicate node name " + name
        node = {"name": name}
        if mesh is not None:
            node["mesh"] = mesh
        if camera is not None:
            node["camera"] = camera
        if light is not None:
            node["extensions"] = {"KHR_lights_punctual": {"light": light}}
        if translation is not None:
            node["translation"] = vec(translation)
        if rotation is not None:
            node["rotation"] = vec(quat_normalize(rotation), 7)
        if scale_ is not None:
            node["scale"] = vec(scale_)
        if children:
            node["children"] = list(children)
            for c in children:
                assert c not in self.parent
                self.parent[c] = len(self.nodes)
        self.nodes.append(node)
        return len(self.nodes) - 1

    def mesh_node(self, name, parts, **trs):
        return self.node(name, mesh=self.mesh(name, parts), **trs)

    def camera_node(self, name, eye, target, yfov, aspect, up=(0.0, 1.0, 0.0), znear=0.01, zfar=100.0):
        self.cameras.append({"name": name, "type": "perspective", "perspective": {
            "yfov": r6(yfov), "aspectRatio": r6(aspect), "znear": r6(znear), "zfar": r6(zfar)}})
        return self.node(name, camera=len(self.cameras) - 1, translation=eye,
                         rotation=quat_look_along(sub(target, eye), up))

    def light_node(self, name, kind, intensity, position=None, direction=None, color=(1.0, 1.0, 1.0),
                   inner=None, outer=None, up=(0.0, 1.0, 0.0)):
        light = {"name": name, "type": kind, "color": vec(color), "intensity": r6(intensity * LUMENS_PER_WATT)}
        self.light_radiometric.append(intensity)
        if kind == "spot":
            light["spot"] = {"innerConeAngle": r6(inner), "outerConeAngle": r6(outer)}
        self.lights.append(light)
        self.extensions.add("KHR_lights_punctual")
        rotation = quat_look_along(direction, up) if direction is not None else None
        return self.node(name, light=len(self.lights) - 1, translation=position, rotation=rotation)

    # -- animation
    def animation(self, name, channels):
        """channels: list of (node, path, interpolation, times, values); CUBICSPLINE values
        are [in_tangent, value, out_tangent] per key, flattened."""
        anim = {"name": name, "channels": [], "samplers": []}
        for node, path, interp, times, values in channels:
            kind = "VEC4" if path == "rotation" else "VEC3"
            expected = len(times) * (3 if interp == "CUBICSPLINE" else 1)
            assert len(values) == expected and list(times) == sorted(set(times))
            anim["samplers"].append({
                "input": self._accessor(list(times), "SCALAR", target=None, minmax=True),
                "interpolation": interp,
                "output": self._accessor(values, kind, target=None)})
            anim["channels"].append({"sampler": len(anim["samplers"]) - 1,
                                     "target": {"node": node, "path": path}})
        self.animations.append(anim)

    # -- output
    def document(self, buffer_uri=None):
        doc = dict(self.doc)
        if self.extensions:
            doc["extensionsUsed"] = sorted(self.extensions)
        roots = [i for i in range(len(self.nodes)) if i not in self.parent]
        doc["scene"] = 0
        doc["scenes"] = [{"name": self.scene_name, "nodes": roots}]
        doc["nodes"] = self.nodes
        for key, items in (("meshes", self.meshes), ("materials", self.materials),
                           ("cameras", self.cameras), ("animations", self.animations)):
            if items:
                doc[key] = items
        if self.lights:
            doc["extensions"] = {"KHR_lights_punctual": {"lights": self.lights}}
        doc["accessors"] = self.accessors
        doc["bufferViews"] = self.views
        buf = {"byteLength": len(self.bin)}
        if buffer_uri is not None:
            buf["uri"] = buffer_uri
        doc["buffers"] = [buf]
        return doc

    def binary(self):
        assert len(self.bin) % 4 == 0
        return bytes(self.bin)


def json_text(doc):
    return json.dumps(doc, indent=1, ensure_ascii=True) + "\n"


def write_file(path, data):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    if isinstance(data, str):
        data = data.encode("utf-8")
    tmp = path + ".tmp"
    with open(tmp, "wb") as f:
        f.write(data)
    os.replace(tmp, path)


def glb_bytes(doc, binary):
    js = json.dumps(doc, separators=(",", ":"), ensure_ascii=True).encode("utf-8")
    js += b" " * (-len(js) % 4)
    binary = bytes(binary) + b"\0" * (-len(binary) % 4)
    total = 12 + 8 + len(js) + 8 + len(binary)
    return (struct.pack("<III", 0x46546C67, 2, total) + struct.pack("<II", len(js), 0x4E4F534A) + js +
            struct.pack("<II", len(binary), 0x004E4942) + binary)


# ------------------------------------------------------------------ scene summaries

def node_world_matrices(doc):
    """World matrix of every node reachable from the default scene."""
    out = {}

    def visit(i, parent):
        n = doc["nodes"][i]
        if "matrix" in n:
            m = n["matrix"]
            local = tuple(tuple(m[c * 4 + r] for c in range(4)) for r in range(4))
        else:
            local = mat_trs(n.get("translation"), n.get("rotation"), n.get("scale"))
        out[i] = mat_mul(parent, local)
        for c in n.get("children", []):
            visit(c, out[i])

    for root in doc["scenes"][doc.get("scene", 0)]["nodes"]:
        visit(root, mat_trs())
    return out


def summarize(doc, triangles_of):
    """The counts of expected.json; triangles_of(mesh, primitive) -> triangle count."""
    world = node_world_matrices(doc)
    materials = doc.get("materials", [])
    counts = {"objects": 0, "triangles": 0, "punctual_lights": 0, "emissive_primitives": 0,
              "cameras": 0}
    for i in sorted(world):
        n = doc["nodes"][i]
        if "mesh" in n:
            counts["objects"] += 1
            for p, prim in enumerate(doc["meshes"][n["mesh"]]["primitives"]):
                counts["triangles"] += triangles_of(n["mesh"], p)
                mat = materials[prim["material"]] if "material" in prim else {}
                if any(c != 0 for c in mat.get("emissiveFactor", [0, 0, 0])):
                    counts["emissive_primitives"] += 1
        if "KHR_lights_punctual" in n.get("extensions", {}):
            counts["punctual_lights"] += 1
        if "camera" in n:
            counts["cameras"] += 1
    counts["node_names"] = sorted(n["name"] for n in doc["nodes"])
    return counts


def describe_lights_and_cameras(g, doc):
    """Extra, loader-friendly facts: world positions/directions of lights, cameras, emitters."""
    world = node_world_matrices(doc)
    lights, cameras, emitters = [], [], []
    for i in sorted(world):
        n, m = doc["nodes"][i], world[i]
        pos = vec(mat_point(m, (0.0, 0.0, 0.0)))
        fwd = vec(normalize(mat_vector(m, (0.0, 0.0, -1.0))))
        if "KHR_lights_punctual" in n.get("extensions", {}):
            index = n["extensions"]["KHR_lights_punctual"]["light"]
            light = g.lights[index]
            entry = {"node": n["name"], "type": light["type"], "intensity": r6(g.light_radiometric[index]),
                     "color": light["color"]}
            if light["type"] != "directional":
                entry["position"] = pos
            if light["type"] != "point":
                entry["direction"] = fwd
            if light["type"] == "spot":
                entry.update(light["spot"])
            lights.append(entry)
        if "camera" in n:
            cam = g.cameras[n["camera"]]["perspective"]
            cameras.append({"node": n["name"], "yfov": cam["yfov"], "aspectRatio": cam["aspectRatio"],
                            "position": pos, "forward": fwd,
                            "up": vec(normalize(mat_vector(m, (0.0, 1.0, 0.0))))})
        if "mesh" in n:
            for p, (mesh, mat_index) in enumerate(g.mesh_parts[n["mesh"]]):
                mat = g.materials[mat_index]
                if any(c != 0 for c in mat.get("emissiveFactor", [0, 0, 0])):
                    s = mat.get("extensions", {}).get("KHR_materials_emissive_strength", {}).get(
                        "emissiveStrength", 1.0)
                    entry = {"node": n["name"], "primitive": p, "material": mat["name"],
                             "radiance": vec(scale(mat["emissiveFactor"], s)), "area": r6(mesh.area(m)),
                             "double_sided": bool(mat.get("doubleSided", False))}
                    if all(nv == mesh.normals[0] for nv in mesh.normals):   # planar: world facing
                        entry["normal"] = vec(normalize(mat_vector(m, mesh.normals[0])))
                    emitters.append(entry)
    return {"lights": lights, "camera_info": cameras, "emitters": emitters}


# ------------------------------------------------------------------------- writing

def write_scene(g, folder, name, fmt="gltf", analytic=None, extra=None):
    """fmt: 'gltf' (.gltf + .bin), 'glb' or 'data_uri' (one .gltf with an embedded buffer)."""
    binary = g.binary()
    if fmt == "gltf":
        doc = g.document(name + ".bin")
        files = {name + ".gltf": json_text(doc), name + ".bin": binary}
    elif fmt == "glb":
        doc = g.document(None)
        files = {name + ".glb": glb_bytes(doc, binary)}
    else:
        uri = "data:application/octet-stream;base64," + base64.b64encode(binary).decode("ascii")
        doc = g.document(uri)
        files = {name + ".gltf": json_text(doc)}
    expected = {"file": name + (".glb" if fmt == "glb" else ".gltf")}
    expected.update(summarize(doc, lambda m, p: len(g.mesh_parts[m][p][0].triangles)))
    if analytic is not None:
        expected["analytic"] = analytic
    expected.update(describe_lights_and_cameras(g, doc))
    if extra:
        expected.update(extra)
    files["expected.json"] = json_text(expected)
    for fname, data in files.items():
        write_file(os.path.join(folder, fname), data)
    return [os.path.join(folder, f) for f in sorted(files)]


# ------------------------------------------------------------------ shared props

def character_parts(materials, segments=48):
    """Humanoid pieces in the node's local frame; the figure faces +z, feet at y = 0."""
    skin, shirt, trousers = materials
    torso = lathe([[(0.0, 0.0), (0.15, 0.0)],
                   [(0.15, 0.0), (0.17, 0.15), (0.19, 0.35), (0.2, 0.5), (0.18, 0.58),
                    (0.1, 0.62), (0.05, 0.64)],
                   [(0.05, 0.64), (0.05, 0.72)],
                   [(0.05, 0.72), (0.0, 0.72)]], segments)
    head = uv_sphere(0.13, 64, 32)
    nose = cone(0.025, 0.05, 16).transformed((0.0, 0.0, 0.125), quat_axis_angle((1, 0, 0), math.pi / 2))
    arm = capsule(0.05, 0.64, 32, 6, 6).transformed((0.0, -0.62, 0.0))
    leg = capsule(0.065, 0.92, 32, 6, 8).transformed((0.0, -0.9, 0.0))
    foot = box((0.1, 0.06, 0.22), (0.0, -0.87, 0.05))
    return {"torso": [(torso, shirt)], "head": [(head, skin), (nose, skin)],
            "arm": [(arm, shirt)], "leg": [(merge(leg, foot), trousers)]}


def couch_parts(fabric, cushion, length_=2.0, depth=0.9):
    """Couch facing +z, back at -z, centred on x, resting on y = 0."""
    hl, hd = length_ / 2, depth / 2
    body = merge(
        box_between((-hl, 0.08, -hd), (hl, 0.42, hd), (8, 2, 4)),
        box_between((-hl, 0.42, -hd), (hl, 0.9, -hd + 0.2), (8, 2, 1)),
        box_between((-hl, 0.42, -hd + 0.2), (-hl + 0.2, 0.65, hd), (1, 1, 3)),
        box_between((hl - 0.2, 0.42, -hd + 0.2), (hl, 0.65, hd), (1, 1, 3)))
    for x in (-hl + 0.1, hl - 0.1):
        body.extend(cylinder(0.11, depth - 0.2, 32, 1, True).transformed(
            (x, 0.65, -hd + 0.2), quat_axis_angle((1, 0, 0), math.pi / 2)))
    for x in (-hl + 0.06, hl - 0.06):
        for z in (-hd + 0.06, hd - 0.06):
            body.extend(cylinder(0.03, 0.08, 16, 1, False).transformed((x, 0.0, z)))
    width = (length_ - 0.4) / 2
    cushions = Mesh()
    for k in range(2):
        x0 = -hl + 0.2 + k * width
        cushions.extend(box_between((x0 + 0.01, 0.42, -hd + 0.21), (x0 + width - 0.01, 0.54, hd - 0.02),
                                    (6, 1, 4)))
        cushions.extend(box_between((x0 + 0.02, 0.54, -hd + 0.2), (x0 + width - 0.02, 0.86, -hd + 0.34),
                                    (6, 3, 1)))
    return [(body, fabric), (cushions, cushion)]


def vase_profile(height, samples):
    """(r, y) outer profile of a vase with a lip, bottom on the axis."""
    pts = []
    for k in range(samples + 1):
        t = k / samples
        r = 0.055 + 0.045 * math.sin(math.pi * 1.15 * t) - 0.02 * t + 0.012 * math.sin(6 * math.pi * t) * t
        pts.append((r, height * t))
    return pts


def vase(height, segments, samples):
    outer = vase_profile(height, samples)
    lip_r = outer[-1][0]
    inner = [(r - 0.006, y) for r, y in reversed(outer[samples // 3:])]
    bottom_y = inner[-1][1]
    return lathe([[(0.0, 0.0), (outer[0][0], 0.0)], outer, [(lip_r, height), (lip_r - 0.006, height)],
                  inner, [(inner[-1][0], bottom_y), (0.0, bottom_y)]], segments)


# ------------------------------------------------------------------------- scenes

def scene_cornell(root):
    """iCheat Fig. 2: a Cornell box with a blue left wall, glossy sphere and cone, a box."""
    g = Gltf("cornell")
    white = g.material("white_diffuse", (0.75, 0.75, 0.75))
    blue = g.material("blue_diffuse", (0.1, 0.2, 0.8))
    n = 8
    g.mesh_node("floor", [(rect_y(-1, 1, -1, 1, 0.0, True, n, n), white)])
    g.mesh_node("ceiling", [(rect_y(-1, 1, -1, 1, 2.0, False, n, n), white)])
    g.mesh_node("back_wall", [(rect_z(-1, 1, 0, 2, -1.0, True, n, n), white)])
    g.mesh_node("blue_wall", [(rect_x(-1, 1, 0, 2, -1.0, True, n, n), blue)])
    g.mesh_node("right_wall", [(rect_x(-1, 1, 0, 2, 1.0, False, n, n), white)])
    glossy_white = g.material("glossy_white", (0.8, 0.8, 0.8), 0.0, 0.2)
    g.mesh_node("sphere", [(uv_sphere(0.4, 48, 24), glossy_white)], translation=(-0.42, 0.4, -0.3))
    g.mesh_node("cone", [(cone(0.3, 0.9, 48, 8), g.material("glossy_orange", (0.8, 0.45, 0.2), 0.0, 0.3))],
                translation=(0.45, 0.0, -0.5))
    g.mesh_node("box", [(box((0.55, 0.55, 0.55), (0, 0.275, 0), (2, 2, 2)),
                         g.material("box_diffuse", (0.7, 0.7, 0.55)))],
                translation=(0.38, 0.0, 0.38), rotation=quat_yaw(math.radians(20)))
    lamp = g.material("ceiling_emitter", (0.0, 0.0, 0.0), emissive=(1.0, 1.0, 1.0), strength=15.0)
    emitter = rect_y(-0.25, 0.25, -0.25, 0.25, 0.0, up=False)
    g.mesh_node("light", [(emitter, lamp)], translation=(0.0, 1.99, 0.0))
    g.camera_node("camera", (0.0, 1.0, 3.9), (0.0, 1.0, 0.0), 0.7, 4.0 / 3.0)
    return write_scene(g, os.path.join(root, "scenes", "cornell"), "cornell")


def scene_room(root):
    """iCheat Fig. 1: a furnished room lit by the sun through a window and a fill light."""
    g = Gltf("room")
    X0, X1, Y1, Z0, Z1, T = -3.0, 3.0, 3.0, -2.5, 2.5, 0.15   # room box, window wall thickness
    WZ0, WZ1, WY0, WY1 = -1.0, 0.6, 0.9, 2.2                  # window opening in the x = X0 wall
    plaster = g.material("plaster", (0.8, 0.78, 0.72))
    wood_floor = g.material("wood_floor", (0.5, 0.36, 0.24))
    ceiling_white = g.material("ceiling_white", (0.85, 0.85, 0.85))
    g.mesh_node("floor", [(rect_y(X0 - T, X1, Z0, Z1, 0.0, True, 24, 20), wood_floor)])
    g.mesh_node("ceiling", [(rect_y(X0 - T, X1, Z0, Z1, Y1, False, 24, 20), ceiling_white)])
    g.mesh_node("back_wall", [(rect_z(X0 - T, X1, 0.0, Y1, Z0, True, 24, 12), plaster)])
    g.mesh_node("front_wall", [(rect_z(X0 - T, X1, 0.0, Y1, Z1, False, 24, 12), plaster)])
    g.mesh_node("right_wall", [(rect_x(Z0, Z1, 0.0, Y1, X1, False, 20, 12), plaster)])
    xi, xo = X0, X0 - T
    wall = Mesh()
    for x, inside in ((xi, True), (xo, False)):   # inner face (+x) and outer face (-x) around the hole
        wall.extend(rect_x(Z0, Z1, 0.0, WY0, x, inside, 10, 4), rect_x(Z0, Z1, WY1, Y1, x, inside, 10, 2),
                    rect_x(Z0, WZ0, WY0, WY1, x, inside, 3, 3), rect_x(WZ1, Z1, WY0, WY1, x, inside, 4, 3))
    wall.extend(rect_y(xo, xi, WZ0, WZ1, WY0, True, 1, 4), rect_y(xo, xi, WZ0, WZ1, WY1, False, 1, 4),
                rect_z(xo, xi, WY0, WY1, WZ0, True, 1, 3), rect_z(xo, xi, WY0, WY1, WZ1, False, 1, 3))
    g.mesh_node("window_wall", [(wall, plaster)])

    # Sunlight travels in +x and down, through the window onto the floor near (-1.1, 0, 0.1).
    g.light_node("sun", "directional", 8.0, direction=(1.0, -0.8, 0.2), color=(1.0, 0.95, 0.85))
    g.light_node("fill_light", "point", 5.0, position=(1.2, 2.6, 1.2), color=(0.9, 0.93, 1.0))

    skin = g.material("skin", (0.8, 0.6, 0.5))
    shirt = g.material("shirt", (0.2, 0.4, 0.7))
    trousers = g.material("trousers", (0.25, 0.25, 0.3))
    parts = character_parts((skin, shirt, trousers))
    kids = [g.mesh_node("torso", parts["torso"], translation=(0.0, 0.88, 0.0)),
            g.mesh_node("head", parts["head"], translation=(0.0, 1.73, 0.0))]
    arm_mesh = g.mesh("arm", parts["arm"])
    leg_mesh = g.mesh("leg", parts["leg"])
    for side, sx in (("left", 1.0), ("right", -1.0)):   # the figure's own left is +x (it faces +z)
        kids.append(g.node("arm_" + side, mesh=arm_mesh, translation=(sx * 0.25, 1.44, 0.0),
                           rotation=quat_axis_angle((0, 0, 1), sx * math.radians(8))))
    for side, sx in (("left", 1.0), ("right", -1.0)):
        kids.append(g.node("leg_" + side, mesh=leg_mesh, translation=(sx * 0.09, 0.9, 0.0)))
    g.node("character", translation=(-0.9, 0.0, 0.9), rotation=quat_yaw(math.radians(25)), children=kids)

    wood = g.material("varnished_wood", (0.45, 0.28, 0.15), 0.0, 0.3)
    table = box_between((-0.7, 0.72, -0.4), (0.7, 0.77, 0.4), (6, 1, 4))
    for x in (-0.62, 0.62):
        for z in (-0.32, 0.32):
            table.extend(cylinder(0.03, 0.72, 24, 4, False).transformed((x, 0.0, z)))
    g.mesh_node("table", [(table, wood)], translation=(1.0, 0.0, -0.9))
    g.mesh_node("vase", [(vase(0.32, 96, 48), g.material("glazed_ceramic", (0.1, 0.35, 0.5), 0.0, 0.15))],
                translation=(1.2, 0.77, -1.0))

    chair_wood = g.material("chair_wood", (0.6, 0.4, 0.25))
    chair = merge(box_between((-0.23, 0.43, -0.23), (0.23, 0.47, 0.23), (3, 1, 3)),
                  box_between((-0.23, 0.47, 0.19), (0.23, 0.95, 0.23), (3, 4, 1)))
    for x in (-0.2, 0.2):
        for z in (-0.2, 0.2):
            chair.extend(cylinder(0.02, 0.43, 16, 3, False).transformed((x, 0.0, z)))
    g.mesh_node("chair", [(chair, chair_wood)], translation=(0.9, 0.0, 0.0), rotation=quat_yaw(math.radians(-10)))

    g.mesh_node("couch", couch_parts(g.material("couch_fabric", (0.55, 0.15, 0.12)),
                                     g.material("couch_cushion", (0.65, 0.22, 0.16))),
                translation=(2.5, 0.0, 0.7), rotation=quat_yaw(-math.pi / 2))

    shelf_wood = g.material("shelf_wood", (0.35, 0.25, 0.18))
    shelf = merge(box_between((-0.6, 0.0, -0.17), (-0.57, 1.8, 0.17), (1, 6, 1)),
                  box_between((0.57, 0.0, -0.17), (0.6, 1.8, 0.17), (1, 6, 1)),
                  box_between((-0.57, 0.0, -0.17), (0.57, 1.8, -0.15), (4, 6, 1)))
    for k in range(5):
        y = 0.02 + k * 0.43
        shelf.extend(box_between((-0.57, y, -0.15), (0.57, y + 0.025, 0.17), (4, 1, 1)))
    book_colours = [(0.6, 0.1, 0.1), (0.1, 0.4, 0.2), (0.75, 0.65, 0.3), (0.15, 0.2, 0.45)]
    books = [Mesh() for _ in book_colours]
    for k in range(3):
        x = -0.54
        y = 0.045 + k * 0.43
        for b in range(9 - 2 * k):
            w, h = 0.04 + 0.015 * ((b * 7 + k) % 3), 0.22 + 0.03 * ((b * 5 + k * 3) % 4)
            books[(b + k) % 4].extend(box_between((x, y, -0.12), (x + w, y + h, 0.12)))
            x += w + 0.004
    parts = [(shelf, shelf_wood)] + [(m, g.material("book_%d" % i, c)) for i, (m, c) in
                                     enumerate(zip(books, book_colours))]
    parts.append((torus(0.09, 0.025, 48, 24).transformed((0.3, 1.36, 0.0)),
                  g.material("ring_ceramic", (0.85, 0.8, 0.7))))
    g.mesh_node("shelf", parts, translation=(-1.4, 0.0, -2.3))

    metal = g.material("lamp_stand", (0.2, 0.2, 0.22))
    stand = merge(cylinder(0.16, 0.03, 48, 1, True), cylinder(0.015, 1.42, 24, 8, False).transformed((0, 0.03, 0)),
                  torus(0.05, 0.008, 24, 12).transformed((0, 1.35, 0)))
    shade = lathe([[(0.26, 1.25), (0.13, 1.62)], [(0.13, 1.62), (0.124, 1.62)],
                   [(0.124, 1.62), (0.254, 1.25)], [(0.254, 1.25), (0.26, 1.25)]], 64)
    g.mesh_node("lamp", [(stand, metal), (shade, g.material("lamp_shade", (0.9, 0.85, 0.7)))],
                translation=(2.55, 0.0, -1.95))
    g.mesh_node("rug", [(box_between((-1.1, 0.0, -0.8), (1.1, 0.012, 0.8), (6, 1, 4)),
                         g.material("rug_wool", (0.55, 0.5, 0.35)))], translation=(0.85, 0.0, -0.5))
    g.camera_node("camera", (2.7, 1.7, 2.3), (-1.4, 0.8, -0.7), 0.9, 16.0 / 9.0)
    return write_scene(g, os.path.join(root, "scenes", "room"), "room")


def staircase(steps, rise, run, width):
    """Solid staircase rising toward -z: first riser at z = 0, x in [-width/2, width/2]."""
    hw = width / 2
    m = Mesh()
    for i in range(steps):
        z0, z1 = -i * run, -(i + 1) * run
        y0, y1 = i * rise, (i + 1) * rise
        m.extend(rect_y(-hw, hw, z1, z0, y1, True, 4, 1),               # tread
                 rect_z(-hw, hw, y0, y1, z0, True, 4, 1),               # riser, facing +z
                 rect_x(z1, z0, 0.0, y1, -hw, False, 1, i + 1),         # sides
                 rect_x(z1, z0, 0.0, y1, hw, True, 1, i + 1))
    zb = -steps * run
    m.extend(rect_z(-hw, hw, 0.0, steps * rise, zb, False, 4, steps),  # back, facing -z
             rect_y(-hw, hw, zb, 0.0, 0.0, False, 4, steps))           # bottom, facing -y
    return m


def statue_profile(samples):
    """Figure-like lathe profile: plinth, robed body, neck, round head."""
    body = []
    for k in range(samples + 1):
        t = k / samples
        y = 0.14 + t * 0.98
        r = 0.2 - 0.09 * t + 0.035 * math.sin(math.pi * t * 2.2) - 0.05 * t * t
        body.append((max(r, 0.05), y))
    neck_top = (0.055, 1.17)
    head_c, head_r = 1.27, 0.11
    start = math.asin(max(-1.0, min(1.0, -(neck_top[1] - head_c) / head_r)))
    head = []
    for k in range(1, 17):
        a = -start + (math.pi / 2 + start) * k / 16   # from the neck up to the crown
        head.append((head_r * math.cos(a), head_c + head_r * math.sin(a)))
    head[-1] = (0.0, head_c + head_r)
    return [[(0.0, 0.0), (0.28, 0.0)], [(0.28, 0.0), (0.28, 0.12)], [(0.28, 0.12), (body[0][0], 0.12)],
            [(body[0][0], 0.12)] + body + [neck_top] + head]


def scene_stairs(root):
    """iCheat Fig. 3: a glossy staircase, a column, a statue; area light plus spot light."""
    g = Gltf("stairs")
    floor_mat = g.material("floor_stone", (0.6, 0.58, 0.55))
    wall_mat = g.material("wall_plaster", (0.75, 0.72, 0.68))
    g.mesh_node("floor", [(rect_y(-3, 3, -3, 3, 0.0, True, 16, 16), floor_mat)])
    g.mesh_node("back_wall", [(rect_z(-3, 3, 0, 3.5, -3.0, True, 16, 10), wall_mat)])
    g.mesh_node("left_wall", [(rect_x(-3, 3, 0, 3.5, -3.0, True, 16, 10), wall_mat)])
    g.mesh_node("stairs", [(staircase(8, 0.2, 0.3, 1.2), g.material("glossy_stairs", (0.7, 0.7, 0.7), 0.0, 0.25))],
                translation=(-2.3, 0.0, 0.6))
    g.mesh_node("cylinder", [(cylinder(0.3, 2.4, 64, 12), g.material("column_diffuse", (0.7, 0.45, 0.35)))],
                translation=(1.0, 0.0, -1.5))
    g.mesh_node("statue", [(lathe(statue_profile(48), 96), g.material("statue_stone", (0.82, 0.8, 0.76), 0.0, 0.6))],
                translation=(-0.3, 0.0, -0.4))
    emitter = g.material("area_emitter", (0.0, 0.0, 0.0), emissive=(1.0, 0.95, 0.9), strength=8.0)
    g.mesh_node("light", [(rect_y(-0.6, 0.6, -0.6, 0.6, 0.0, up=False), emitter)], translation=(0.3, 3.2, 0.0))
    target = (-0.3, 0.8, -0.4)
    spot_pos = (1.8, 3.2, 1.4)
    g.light_node("spot", "spot", 30.0, position=spot_pos, direction=sub(target, spot_pos),
                 color=(1.0, 0.9, 0.75), inner=0.3, outer=0.45)
    g.camera_node("camera", (2.8, 1.8, 3.4), (-0.8, 0.8, -0.9), 0.8, 4.0 / 3.0)
    return write_scene(g, os.path.join(root, "scenes", "stairs"), "stairs")


FPS, FRAMES = 24, 48


def scene_anim(root):
    """iCheat Fig. 4: a character walks past a couch and a laundry basket (48 frames, 24 fps)."""
    g = Gltf("anim")
    wall = g.material("wall_paint", (0.78, 0.75, 0.7))
    g.mesh_node("floor", [(rect_y(-2.5, 2.5, -2.5, 2.5, 0.0, True, 16, 16), g.material("floor_wood", (0.5, 0.38, 0.27)))])
    g.mesh_node("ceiling", [(rect_y(-2.5, 2.5, -2.5, 2.5, 2.8, False, 16, 16), g.material("ceiling_white", (0.85, 0.85, 0.85)))])
    g.mesh_node("back_wall", [(rect_z(-2.5, 2.5, 0, 2.8, -2.5, True, 16, 8), wall)])
    g.mesh_node("left_wall", [(rect_x(-2.5, 2.5, 0, 2.8, -2.5, True, 16, 8), wall)])
    g.mesh_node("right_wall", [(rect_x(-2.5, 2.5, 0, 2.8, 2.5, False, 16, 8), wall)])
    g.mesh_node("couch", couch_parts(g.material("couch_fabric", (0.25, 0.35, 0.5)),
                                     g.material("couch_cushion", (0.3, 0.42, 0.58))),
                translation=(0.5, 0.0, -2.0))
    wall_t, r0, r1, h = 0.012, 0.2, 0.25, 0.5
    basket = lathe([[(0.0, 0.0), (r0, 0.0)], [(r0, 0.0), (r1, h)], [(r1, h), (r1 - wall_t, h)],
                    [(r1 - wall_t, h), (r0 - wall_t, wall_t)], [(r0 - wall_t, wall_t), (0.0, wall_t)]], 64)
    g.mesh_node("laundry_basket", [(basket, g.material("wicker", (0.7, 0.58, 0.38)))], translation=(-1.8, 0.0, -1.7))
    emitter = g.material("ceiling_emitter", (0.0, 0.0, 0.0), emissive=(1.0, 1.0, 1.0), strength=10.0)
    g.mesh_node("light", [(rect_y(-0.5, 0.5, -0.5, 0.5, 0.0, up=False), emitter)], translation=(0.0, 2.78, 0.0))

    skin = g.material("skin", (0.8, 0.6, 0.5))
    cloth = g.material("cloth", (0.6, 0.25, 0.2))
    parts = character_parts((skin, cloth, cloth))
    body = merge(parts["torso"][0][0].transformed((0.0, 0.88, 0.0)),
                 parts["arm"][0][0].transformed((0.25, 1.44, 0.0)),
                 parts["arm"][0][0].transformed((-0.25, 1.44, 0.0)),
                 parts["leg"][0][0].transformed((0.09, 0.9, 0.0)),
                 parts["leg"][0][0].transformed((-0.09, 0.9, 0.0)))
    head_rest = (0.0, 1.73, 0.04)   # slightly forward of the body axis, so heading moves it
    body_node = g.mesh_node("body", [(body, cloth)])
    head_node = g.mesh_node("head", parts["head"], translation=head_rest)

    # Walk path (LINEAR translation keys) and heading (CUBICSPLINE rotation about +y).
    key_frames = [0, 12, 24, 36, 47]
    path = [(-1.8, 0.0, 0.9), (-0.9, 0.0, 0.35), (0.0, 0.0, 0.15), (0.9, 0.0, 0.45), (1.7, 0.0, 1.1)]
    times = [f32(f / FPS) for f in key_frames]
    headings = []
    for k in range(len(path)):
        a, b = path[max(k - 1, 0)], path[min(k + 1, len(path) - 1)]
        headings.append(math.atan2(b[0] - a[0], b[2] - a[2]))
    quats = [quat_yaw(a) for a in headings]
    for k in range(1, len(quats)):   # keep neighbouring keys in the same hemisphere
        if sum(x * y for x, y in zip(quats[k], quats[k - 1])) < 0:
            quats[k] = tuple(-c for c in quats[k])
    tangents = []
    for k in range(len(quats)):      # Catmull-Rom style derivatives per second
        a, b = max(k - 1, 0), min(k + 1, len(quats) - 1)
        dt = times[b] - times[a]
        tangents.append(tuple((quats[b][c] - quats[a][c]) / dt for c in range(4)))
    rot_values = []
    for q, t in zip(quats, tangents):
        rot_values += [t, q, t]
    character = g.node("character", translation=path[0], rotation=quats[0], children=[body_node, head_node])

    # Head bob: STEP translation every 6 frames; the last two keys hold the same value.
    bob_frames = list(range(0, FRAMES, 6)) + [FRAMES - 1]
    bob = [(head_rest[0], head_rest[1] + (0.035 if (f // 6) % 2 else 0.0), head_rest[2]) for f in bob_frames]
    bob[-1] = bob[-2]
    bob_times = [f32(f / FPS) for f in bob_frames]
    g.animation("walk", [
        (character, "translation", "LINEAR", times, path),
        (character, "rotation", "CUBICSPLINE", times, rot_values),
        (head_node, "translation", "STEP", bob_times, bob)])
    g.camera_node("camera", (0.0, 1.5, 4.4), (0.0, 1.0, -1.0), 0.8, 16.0 / 9.0)

    keyframes, world_positions = [], []
    for k, frame in enumerate(key_frames):
        t = times[k]
        head_t = bob[max(i for i, bt in enumerate(bob_times) if bt <= t)]
        keyframes.append({"frame": frame, "time": f32_json(t), "node": "character",
                          "translation": vec(path[k]), "rotation": vec(quats[k], 7),
                          "scale": [1.0, 1.0, 1.0]})
        keyframes.append({"frame": frame, "time": f32_json(t), "node": "head",
                          "translation": vec(head_t), "rotation": [0.0, 0.0, 0.0, 1.0],
                          "scale": [1.0, 1.0, 1.0]})
        world = add(path[k], quat_rotate(quats[k], head_t))
        world_positions.append({"frame": frame, "time": f32_json(t), "node": "head",
                                "position": vec(world)})
    in_between = []   # frames between character keys: exercises LINEAR and CUBICSPLINE evaluation
    for frame in (6, 18, 30, 42):
        t = f32(frame / FPS)
        k = max(i for i in range(len(times) - 1) if times[i] <= t)
        dt = times[k + 1] - times[k]
        s = (t - times[k]) / dt
        translation = tuple(path[k][c] + s * (path[k + 1][c] - path[k][c]) for c in range(3))
        h00, h10 = 2 * s ** 3 - 3 * s ** 2 + 1, s ** 3 - 2 * s ** 2 + s
        h01, h11 = -2 * s ** 3 + 3 * s ** 2, s ** 3 - s ** 2
        rotation = quat_normalize(tuple(
            h00 * quats[k][c] + h10 * dt * tangents[k][c] + h01 * quats[k + 1][c] + h11 * dt * tangents[k + 1][c]
            for c in range(4)))
        head_t = bob[max(i for i, bt in enumerate(bob_times) if bt <= t)]
        in_between.append({"frame": frame, "time": f32_json(t),
                           "character": {"translation": vec(translation), "rotation": vec(rotation, 7),
                                         "scale": [1.0, 1.0, 1.0]},
                           "head": {"translation": vec(head_t), "rotation": [0.0, 0.0, 0.0, 1.0],
                                    "scale": [1.0, 1.0, 1.0]},
                           "head_world_position": vec(add(translation, quat_rotate(rotation, head_t)))})
    extra = {"fps": FPS, "frames": FRAMES,
             "animation": {"name": "walk", "duration": f32_json((FRAMES - 1) / FPS),
                           "channels": [{"node": "character", "path": "translation", "interpolation": "LINEAR",
                                         "keys": len(times)},
                                        {"node": "character", "path": "rotation", "interpolation": "CUBICSPLINE",
                                         "keys": len(times)},
                                        {"node": "head", "path": "translation", "interpolation": "STEP",
                                         "keys": len(bob_times)}]},
             "keyframes": keyframes, "world_positions": world_positions,
             "in_between_note": "glTF 2.0 sampling: LINEAR lerp; CUBICSPLINE Hermite with tangents times the "
                                "key interval, then normalized; STEP holds the previous key",
             "in_between": in_between}
    return write_scene(g, os.path.join(root, "scenes", "anim"), "anim", extra=extra)


# ------------------------------------------------------------------ analytic tests

def lambert_plane_material(g, albedo):
    return g.material("lambert_%g" % albedo, (albedo, albedo, albedo), 0.0, 1.0, specular_factor=0.0)


def scene_furnace(root):
    g = Gltf("furnace")
    mat = g.material("furnace_wall", (0.5, 0.5, 0.5), 0.0, 1.0, emissive=(1.0, 1.0, 1.0),
                     specular_factor=0.0)
    shell = uv_sphere(1.0, 128, 64, inward=True)
    assert all(dot(n, p) < 0 for n, p in zip(shell.normals, shell.positions))
    g.mesh_node("sphere", [(shell, mat)])
    g.camera_node("camera", (0.0, 0.0, 0.0), (0.0, 0.0, -1.0), 1.0, 1.0)
    rho, le = 0.5, 1.0
    analytic = {"albedo": rho, "emission": le, "radius": 1.0, "segments": [128, 64],
                "radiance_infinite_bounces": le / (1 - rho),
                "radiance_by_max_bounces": {str(n): le * sum(rho ** k for k in range(n + 2)) for n in range(4)},
                "formula": "closed emitting sphere seen from inside: Le*(1+rho+...+rho^(N+1)) with N "
                           "indirect bounces, Le/(1-rho) in the limit; the tessellation does not matter"}
    return write_scene(g, os.path.join(root, "tests", "scenes", "furnace"), "furnace", analytic=analytic)


def polygon_irradiance(vertices, point, normal, radiance):
    """Irradiance at `point` from a uniformly emitting planar polygon (Lambert's formula)."""
    total = 0.0
    us = [normalize(sub(v, point)) for v in vertices]
    for a, b in zip(us, us[1:] + us[:1]):
        total += math.acos(max(-1.0, min(1.0, dot(a, b)))) * dot(normal, normalize(cross(a, b)))
    return radiance * 0.5 * abs(total)


def scene_disk(root):
    g = Gltf("disk")
    albedo, R, h, L, segments = 0.8, 0.5, 1.0, 1.0, 128
    g.mesh_node("receiver", [(rect_y(-2, 2, -2, 2, 0.0, True, 16, 16), lambert_plane_material(g, albedo))])
    emitter = g.material("disk_emitter", (0.0, 0.0, 0.0), 0.0, 1.0, emissive=(L, L, L), specular_factor=0.0)
    d = disk(R, segments, 0.0, facing_up=False)
    assert all(n == (0.0, -1.0, 0.0) for n in d.normals)
    g.mesh_node("disk", [(d, emitter)], translation=(0.0, h, 0.0))
    g.camera_node("camera", (0.0, 0.5, 0.0), (0.0, 0.0, 0.0), 0.2, 1.0, up=(0.0, 0.0, -1.0))
    ring = [(R * math.sin(2 * math.pi * i / segments), h, R * math.cos(2 * math.pi * i / segments))
            for i in range(segments)]
    e_disk = math.pi * L * R * R / (R * R + h * h)
    e_poly = polygon_irradiance(ring, (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), L)
    analytic = {"R": R, "h": h, "L": L, "albedo": albedo, "segments": segments,
                "irradiance_at_centre": e_disk, "irradiance_at_centre_polygon": e_poly,
                "radiance_at_centre": albedo * e_disk / math.pi,
                "radiance_at_centre_polygon": albedo * e_poly / math.pi,
                "formula": "E = pi*L*R^2/(R^2+h^2) at the receiver centre, B = albedo*E/pi; the disk is a "
                           "regular polygon inscribed in radius R (the _polygon values are exact for it); "
                           "the emitter is black, so bounces add nothing"}
    return write_scene(g, os.path.join(root, "tests", "scenes", "disk"), "disk", analytic=analytic)


def scene_point_plane(root):
    g = Gltf("point_plane")
    albedo, I, h = 0.5, 10.0, 2.0
    g.mesh_node("plane", [(rect_y(-10, 10, -10, 10, 0.0, True, 20, 20), lambert_plane_material(g, albedo))])
    g.light_node("point", "point", I, position=(0.0, h, 0.0))
    g.camera_node("camera", (0.0, 1.0, 0.0), (0.0, 0.0, 0.0), 0.1, 1.0, up=(0.0, 0.0, -1.0))
    analytic = {"I": I, "h": h, "albedo": albedo, "irradiance_at_origin": I / (h * h),
                "radiance_at_origin": albedo * I / (h * h) / math.pi,
                "formula": "E(r) = I*h/(r^2+h^2)^1.5 at distance r from the origin, B = albedo*E/pi; a single "
                           "plane cannot light itself, so bounces add nothing"}
    return write_scene(g, os.path.join(root, "tests", "scenes", "point_plane"), "point_plane", analytic=analytic)


def scene_directional_plane(root):
    g = Gltf("directional_plane")
    albedo, E, theta = 0.5, 3.0, math.radians(60.0)
    g.mesh_node("plane", [(rect_y(-10, 10, -10, 10, 0.0, True, 20, 20), lambert_plane_material(g, albedo))])
    direction = (math.sin(theta), -math.cos(theta), 0.0)   # direction the light travels
    g.light_node("sun", "directional", E, direction=direction)
    g.camera_node("camera", (0.0, 1.0, 0.0), (0.0, 0.0, 0.0), 0.1, 1.0, up=(0.0, 0.0, -1.0))
    analytic = {"E": E, "theta_degrees": 60.0, "theta": theta, "cos_theta": math.cos(theta),
                "albedo": albedo, "light_travel_direction": vec(direction),
                "irradiance": E * math.cos(theta), "radiance": albedo * E * math.cos(theta) / math.pi,
                "formula": "E_plane = E*cos(theta), B = albedo*E_plane/pi everywhere on the plane"}
    return write_scene(g, os.path.join(root, "tests", "scenes", "directional_plane"), "directional_plane",
                       fmt="glb", analytic=analytic)


def scene_data_uri(root):
    g = Gltf("data_uri")
    albedo, I, h = 0.5, 1.0, 1.0
    g.mesh_node("quad", [(rect_y(-0.5, 0.5, -0.5, 0.5, 0.0, True), g.material("grey", (albedo,) * 3))])
    g.light_node("point", "point", I, position=(0.0, h, 0.0))
    g.camera_node("camera", (0.0, 2.0, 0.0), (0.0, 0.0, 0.0), 0.4, 1.0, up=(0.0, 0.0, -1.0))
    analytic = {"I": I, "h": h, "albedo": albedo, "irradiance_at_origin": I / (h * h),
                "note": "the quad keeps the default dielectric specular layer (no KHR_materials_specular)"}
    return write_scene(g, os.path.join(root, "tests", "scenes", "data_uri"), "data_uri", fmt="data_uri",
                       analytic=analytic)


def scene_glossy_furnace(root):
    """GGX energy check: a mirror-like metal sphere (F = 1) inside a closed enclosure that
    emits radiance 1 and reflects nothing. With one reflection the sphere shows the
    lobe's directional albedo (<= 1, near 1 at low roughness); the sphere is convex, so
    it never sees itself and extra bounces change nothing."""
    paths = []
    for roughness in (0.1, 0.5, 1.0):
        name = "glossy_furnace_r%03d" % round(roughness * 100)
        g = Gltf(name)
        wall = g.material("enclosure", (0.0, 0.0, 0.0), 0.0, 1.0, emissive=(1.0, 1.0, 1.0), specular_factor=0.0)
        metal = g.material("white_metal", (1.0, 1.0, 1.0), 1.0, roughness)
        g.mesh_node("enclosure", [(uv_sphere(4.0, 96, 48, inward=True), wall)])
        g.mesh_node("ball", [(uv_sphere(1.0, 96, 48), metal)])
        g.camera_node("camera", (0.0, 0.0, 3.0), (0.0, 0.0, 0.0), 0.5, 1.0)
        analytic = {"enclosure_radiance": 1.0, "roughness": roughness, "metallic": 1.0, "base_color": 1.0,
                    "bound": "reflected radiance <= 1 (energy conservation); close to 1 at low roughness"}
        paths += write_scene(g, os.path.join(root, "tests", "scenes", name), name, analytic=analytic)
    return paths


SCENES = [scene_cornell, scene_room, scene_stairs, scene_anim,
          scene_furnace, scene_disk, scene_point_plane, scene_directional_plane, scene_data_uri,
          scene_glossy_furnace]


# ------------------------------------------------------------------------- verify

def load(path):
    """(document, buffer bytes) of a .gltf (external or data-URI buffer) or .glb file."""
    with open(path, "rb") as f:
        raw = f.read()
    if path.endswith(".glb"):
        magic, version, total = struct.unpack_from("<III", raw, 0)
        assert magic == 0x46546C67 and version == 2 and total == len(raw), path
        jlen, jtype = struct.unpack_from("<II", raw, 12)
        assert jtype == 0x4E4F534A and jlen % 4 == 0
        doc = json.loads(raw[20:20 + jlen].decode("utf-8"))
        blen, btype = struct.unpack_from("<II", raw, 20 + jlen)
        assert btype == 0x004E4942 and blen % 4 == 0 and 28 + jlen + blen == total
        data = raw[28 + jlen:28 + jlen + blen]
        assert "uri" not in doc["buffers"][0]
    else:
        doc = json.loads(raw.decode("utf-8"))
        uri = doc["buffers"][0]["uri"]
        if uri.startswith("data:"):
            assert uri.startswith("data:application/octet-stream;base64,")
            data = base64.b64decode(uri.split(",", 1)[1])
        else:
            with open(os.path.join(os.path.dirname(path), uri), "rb") as f:
                data = f.read()
    assert len(doc["buffers"]) == 1 and doc["buffers"][0]["byteLength"] <= len(data), path
    return doc, data


def read_accessor(doc, data, index):
    acc = doc["accessors"][index]
    view = doc["bufferViews"][acc["bufferView"]]
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[acc["type"]]
    code = {FLOAT: "f", UINT: "I"}[acc["componentType"]]
    offset = view["byteOffset"] + acc.get("byteOffset", 0)
    assert offset % 4 == 0 and view["byteOffset"] % 4 == 0
    assert acc["count"] * width * 4 <= view["byteLength"]
    assert view["byteOffset"] + view["byteLength"] <= doc["buffers"][0]["byteLength"]
    flat = struct.unpack_from("<%d%s" % (acc["count"] * width, code), data, offset)
    rows = [tuple(flat[i * width:(i + 1) * width]) for i in range(acc["count"])]
    if "min" in acc:
        assert all(f32(a) == min(r[k] for r in rows) for k, a in enumerate(acc["min"])), index
        assert all(f32(a) == max(r[k] for r in rows) for k, a in enumerate(acc["max"])), index
    return rows


def verify_file(path):
    doc, data = load(path)
    folder = os.path.dirname(path)
    with open(os.path.join(folder, "expected.json")) as f:
        expected = json.load(f)
    names = [n["name"] for n in doc["nodes"]]
    assert all(names) and len(set(names)) == len(names), "node names must be unique"
    tri_counts = {}
    for mi, mesh in enumerate(doc["meshes"]):
        for pi, prim in enumerate(mesh["primitives"]):
            attrs = prim["attributes"]
            pos = read_accessor(doc, data, attrs["POSITION"])
            nrm = read_accessor(doc, data, attrs["NORMAL"])
            uvs = read_accessor(doc, data, attrs["TEXCOORD_0"])
            assert "min" in doc["accessors"][attrs["POSITION"]]
            assert len(pos) == len(nrm) == len(uvs)
            assert all(abs(math.sqrt(dot(n, n)) - 1.0) < 1e-5 for n in nrm), "non-unit normal"
            idx_acc = doc["accessors"][prim["indices"]]
            assert idx_acc["componentType"] == UINT and prim.get("mode", 4) == 4
            idx = [i[0] for i in read_accessor(doc, data, prim["indices"])]
            assert len(idx) % 3 == 0 and all(0 <= i < len(pos) for i in idx), "index out of range"
            for t in range(0, len(idx), 3):
                a, b, c = (pos[i] for i in idx[t:t + 3])
                gn = cross(sub(b, a), sub(c, a))
                assert dot(gn, gn) > 1e-18, "degenerate triangle in %s" % mesh["name"]
                ns = add(add(nrm[idx[t]], nrm[idx[t + 1]]), nrm[idx[t + 2]])
                assert dot(gn, ns) > 0.0, "winding disagrees with normals in %s" % mesh["name"]
            tri_counts[(mi, pi)] = len(idx) // 3
            mat = doc["materials"][prim["material"]]
            if any(c != 0 for c in mat.get("emissiveFactor", [0, 0, 0])):
                assert not mat.get("doubleSided", False)
    for anim in doc.get("animations", []):
        for s in anim["samplers"]:
            times = [t[0] for t in read_accessor(doc, data, s["input"])]
            assert times == sorted(times) and len(set(times)) == len(times)
            assert times[0] >= 0.0 and times[-1] <= f32((FRAMES - 1) / FPS)
            out = read_accessor(doc, data, s["output"])
            assert len(out) == len(times) * (3 if s["interpolation"] == "CUBICSPLINE" else 1)
        for ch in anim["channels"]:
            s = anim["samplers"][ch["sampler"]]
            if ch["target"]["path"] == "rotation":
                out = read_accessor(doc, data, s["output"])
                values = out[1::3] if s["interpolation"] == "CUBICSPLINE" else out
                assert all(abs(math.sqrt(sum(c * c for c in q)) - 1.0) < 1e-6 for q in values)
    got = summarize(doc, lambda m, p: tri_counts[(m, p)])
    for key, value in got.items():
        assert expected[key] == value, "%s: expected.json %s=%r, file has %r" % (path, key, expected[key], value)
    return got


def scene_files(root):
    out = []
    for base in (os.path.join(root, "scenes"), os.path.join(root, "tests", "scenes")):
        for name in sorted(os.listdir(base)) if os.path.isdir(base) else []:
            folder = os.path.join(base, name)
            for ext in (".gltf", ".glb"):
                p = os.path.join(folder, name + ext)
                if os.path.isfile(p):
                    out.append(p)
    return out


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--root", default=os.path.dirname(here), help="repository root (default: %(default)s)")
    ap.add_argument("--verify", action="store_true", help="only verify the scene files already on disk")
    args = ap.parse_args()
    if not args.verify:
        for make in SCENES:
            for path in make(args.root):
                print("wrote", os.path.relpath(path, args.root))
    for path in scene_files(args.root):
        c = verify_file(path)
        print("%-45s objects %3d  triangles %6d  punctual %d  emissive %d  cameras %d" % (
            os.path.relpath(path, args.root), c["objects"], c["triangles"], c["punctual_lights"],
            c["emissive_primitives"], c["cameras"]))


if __name__ == "__main__":
    main()
