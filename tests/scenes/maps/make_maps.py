#!/usr/bin/env python3
"""Writes the texture-map test scenes of tests/maps_test.cpp (standard library only):
small quads with data-URI PNG textures whose texels the tests know, so every expected value
follows from the bytes written here.

  normal_mapped.gltf     five quads side by side under a sun straight above: flat; a
                         normal texture tilting toward +tangent with generated tangents and
                         with the file's TANGENT; one tilting toward +bitangent on a quad
                         whose v runs down the image (bitangent +y) and on one whose v runs
                         up (generated handedness −1, bitangent −y)
  metal_rough.gltf       two quads: constant metallic/roughness factors, and a
                         metallicRoughnessTexture times other factors giving the same values
  texture_transform.gltf a 4×4 base-colour texture read through KHR_texture_transform
                         (offset, rotation, scale, texCoord 1 overriding the textureInfo's 0)
  emissive_texture.gltf  an emissive panel over a floor: emissiveFactor 1 × a constant
  emissive_constant.gltf emissive texture, and the same panel with that value as its factor

Run from this folder: python3 make_maps.py
"""
import base64
import json
import math
import struct
import zlib


def png(width, height, rgb_rows):
    """An 8-bit RGB PNG; rgb_rows[y][x] = (r, g, b), row 0 the top."""
    raw = b"".join(b"\x00" + bytes(c for px in row for c in px) for row in rgb_rows)

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)) +
            chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


def data_uri(mime, data):
    return "data:%s;base64,%s" % (mime, base64.b64encode(data).decode())


class Gltf:
    def __init__(self):
        self.doc = {"asset": {"version": "2.0", "generator": "tests/scenes/maps/make_maps.py"},
                    "scene": 0, "scenes": [{"nodes": []}], "nodes": [], "meshes": [], "materials": [],
                    "accessors": [], "bufferViews": [], "buffers": [], "images": [], "textures": [],
                    "samplers": [{}]}
        self.bin = bytearray()

    def accessor(self, values, kind, count):
        comps = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[kind]
        flat = [float(v) for row in values for v in (row if isinstance(row, (list, tuple)) else [row])]
        assert len(flat) == comps * count
        while len(self.bin) % 4:
            self.bin.append(0)
        offset = len(self.bin)
        self.bin += struct.pack("<%df" % len(flat), *flat)
        self.doc["bufferViews"].append({"buffer": 0, "byteOffset": offset, "byteLength": 4 * len(flat)})
        acc = {"bufferView": len(self.doc["bufferViews"]) - 1, "componentType": 5126, "count": count, "type": kind}
        if kind == "VEC3":
            acc["min"] = [min(flat[i::3]) for i in range(3)]
            acc["max"] = [max(flat[i::3]) for i in range(3)]
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    def indices(self, values):
        while len(self.bin) % 4:
            self.bin.append(0)
        offset = len(self.bin)
        self.bin += struct.pack("<%dI" % len(values), *values)
        self.doc["bufferViews"].append({"buffer": 0, "byteOffset": offset, "byteLength": 4 * len(values)})
        self.doc["accessors"].append({"bufferView": len(self.doc["bufferViews"]) - 1, "componentType": 5125,
                                      "count": len(values), "type": "SCALAR"})
        return len(self.doc["accessors"]) - 1

    def texture(self, width, height, rows):
        self.doc["images"].append({"uri": data_uri("image/png", png(width, height, rows))})
        self.doc["textures"].append({"source": len(self.doc["images"]) - 1, "sampler": 0})
        return len(self.doc["textures"]) - 1

    def material(self, m):
        self.doc["materials"].append(m)
        return len(self.doc["materials"]) - 1

    def quad(self, name, material, centre, size=2.0, uv0=None, uv1=None, tangent=None, z=0.0, facing=1):
        """A size×size quad in the plane z (normal +z, or −z with facing −1), corners listed
        top-left, top-right, bottom-right, bottom-left as seen from +z."""
        cx, cy = centre
        h = size / 2
        pos = [(cx - h, cy + h, z), (cx + h, cy + h, z), (cx + h, cy - h, z), (cx - h, cy - h, z)]
        attrs = {"POSITION": self.accessor(pos, "VEC3", 4),
                 "NORMAL": self.accessor([(0, 0, facing)] * 4, "VEC3", 4)}
        # glTF uv: (0,0) the image's top-left, v growing down the image.
        attrs["TEXCOORD_0"] = self.accessor(uv0 or [(0, 0), (1, 0), (1, 1), (0, 1)], "VEC2", 4)
        if uv1:
            attrs["TEXCOORD_1"] = self.accessor(uv1, "VEC2", 4)
        if tangent:
            attrs["TANGENT"] = self.accessor([tangent] * 4, "VEC4", 4)
        tris = [0, 3, 2, 0, 2, 1] if facing > 0 else [0, 1, 2, 0, 2, 3]
        self.doc["meshes"].append({"name": name, "primitives": [{"attributes": attrs, "indices": self.indices(tris),
                                                                  "material": material}]})
        self.node({"name": name, "mesh": len(self.doc["meshes"]) - 1})

    def node(self, n):
        self.doc["nodes"].append(n)
        self.doc["scenes"][0]["nodes"].append(len(self.doc["nodes"]) - 1)

    def camera(self, eye, yfov):
        self.doc.setdefault("cameras", []).append({"type": "perspective",
                                                   "perspective": {"yfov": yfov, "znear": 0.01}})
        self.node({"name": "camera", "camera": len(self.doc["cameras"]) - 1, "translation": list(eye)})

    def sun(self, lux):
        """A directional light travelling −z (the node's −z, identity rotation)."""
        self.doc.setdefault("extensions", {})["KHR_lights_punctual"] = {
            "lights": [{"name": "sun", "type": "directional", "intensity": lux}]}
        self.doc.setdefault("extensionsUsed", []).append("KHR_lights_punctual")
        self.node({"name": "sun", "extensions": {"KHR_lights_punctual": {"light": 0}}})

    def write(self, path):
        self.doc["buffers"] = [{"byteLength": len(self.bin),
                                "uri": data_uri("application/octet-stream", bytes(self.bin))}]
        self.doc = {k: v for k, v in self.doc.items() if v != []}
        with open(path, "w") as f:
            json.dump(self.doc, f, indent=1)
            f.write("\n")


LAMBERT = {"metallicFactor": 0.0, "roughnessFactor": 1.0}
NO_SPECULAR = {"KHR_materials_specular": {"specularFactor": 0.0}}


def constant(width, height, rgb):
    return [[rgb] * width for _ in range(height)]


def normal_mapped():
    g = Gltf()
    g.doc["extensionsUsed"] = ["KHR_materials_specular"]
    flat = g.material({"name": "flat", "pbrMetallicRoughness": dict(LAMBERT), "extensions": NO_SPECULAR})
    # Tangent-space normals as bytes: toward +tangent (191,128,238) and toward +bitangent
    # (128,191,238); the tests decode the same bytes.
    tilt_t = g.texture(2, 2, constant(2, 2, (191, 128, 238)))
    tilt_b = g.texture(2, 2, constant(2, 2, (128, 191, 238)))
    m_t = g.material({"name": "tilt_tangent", "pbrMetallicRoughness": dict(LAMBERT), "extensions": NO_SPECULAR,
                      "normalTexture": {"index": tilt_t}})
    m_b = g.material({"name": "tilt_bitangent", "pbrMetallicRoughness": dict(LAMBERT), "extensions": NO_SPECULAR,
                      "normalTexture": {"index": tilt_b, "scale": 0.5}})
    g.quad("flat", flat, (-6, 0))
    g.quad("tangent_generated", m_t, (-3, 0))
    g.quad("tangent_from_file", m_t, (0, 0), tangent=(1, 0, 0, 1))
    g.quad("bitangent_v_down", m_b, (3, 0))
    g.quad("bitangent_v_up", m_b, (6, 0), uv0=[(0, 1), (1, 1), (1, 0), (0, 0)])
    g.camera((0, 0, 12), 0.2)
    g.sun(683.0)
    g.write("normal_mapped.gltf")


def metal_rough():
    g = Gltf()
    const = g.material({"name": "constant", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.6, 0.4, 1],
                                                                     "metallicFactor": 0.2, "roughnessFactor": 0.4}})
    # G = 204/255 = 0.8 (× roughnessFactor 0.5 = 0.4), B = 102/255 = 0.4 (× metallicFactor 0.5 = 0.2);
    # R (occlusion in packed textures) must be ignored.
    mr = g.texture(2, 2, constant(2, 2, (17, 204, 102)))
    tex = g.material({"name": "textured", "pbrMetallicRoughness": {
        "baseColorFactor": [0.8, 0.6, 0.4, 1], "metallicFactor": 0.5, "roughnessFactor": 0.5,
        "metallicRoughnessTexture": {"index": mr}}})
    g.quad("constant", const, (-1.5, 0))
    g.quad("textured", tex, (1.5, 0))
    g.camera((0, 0, 6), 0.9)
    g.sun(683.0)
    g.write("metal_rough.gltf")


def texture_transform():
    g = Gltf()
    g.doc["extensionsUsed"] = ["KHR_texture_transform"]
    # Texel (x, y) of the 4×4 image: red 40·x + 20, green 40·y + 20, blue 200.
    rows = [[(40 * x + 20, 40 * y + 20, 200) for x in range(4)] for y in range(4)]
    t = g.texture(4, 4, rows)
    m = g.material({"name": "transformed", "pbrMetallicRoughness": {
        "metallicFactor": 0.0,
        "baseColorTexture": {"index": t, "texCoord": 0, "extensions": {"KHR_texture_transform": {
            "offset": [0.25, 0.5], "rotation": math.pi / 2, "scale": [0.5, 0.25], "texCoord": 1}}}}})
    # TEXCOORD_0 would read other texels; TEXCOORD_1 runs from (0,0) to (1,1) as usual.
    g.quad("transformed", m, (0, 0), uv0=[(0.9, 0.9)] * 4, uv1=[(0, 0), (1, 0), (1, 1), (0, 1)])
    g.camera((0, 0, 3), 0.9)
    g.sun(683.0)
    g.write("texture_transform.gltf")


def emissive(textured):
    g = Gltf()
    floor = g.material({"name": "floor", "pbrMetallicRoughness": dict(LAMBERT)})
    value = 150  # sRGB byte; the constant scene writes its linear value as the factor
    linear = ((value / 255 + 0.055) / 1.055) ** 2.4
    if textured:
        t = g.texture(2, 2, constant(2, 2, (value, value, value)))
        panel = {"name": "panel", "emissiveFactor": [1, 1, 1], "emissiveTexture": {"index": t}}
    else:
        panel = {"name": "panel", "emissiveFactor": [linear] * 3}
    panel["pbrMetallicRoughness"] = {"baseColorFactor": [0, 0, 0, 1], "metallicFactor": 0.0}
    p = g.material(panel)
    g.quad("floor", floor, (0, 0), size=4)
    g.quad("panel", p, (0, 0), size=1, z=1.0, facing=-1)
    g.camera((0, -0.5, 5), 0.9)
    g.write("emissive_texture.gltf" if textured else "emissive_constant.gltf")


if __name__ == "__main__":
    normal_mapped()
    metal_rough()
    texture_transform()
    emissive(True)
    emissive(False)
