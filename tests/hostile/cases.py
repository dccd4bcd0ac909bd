"""Hostile inputs for the CLI: broken and malicious glTF/GLB/OBJ files, and options at their
extremes. `all_cases()` is deterministic (seeded), so a batch driver in another process builds
the same list and runs a slice of it.

Each case: `cls` (the class it is counted under), `name`, `argv` (with `{d}` for the case's own
folder), `files` (name → bytes, created in that folder), `expect` ("error": exit 1, one
`wgpu-il: error:` line; "usage": exit 1 too, one line naming `--help`; "ok": exit 0, only warning lines, and the
output is a finite, not-black image), `output` (the file an error must leave untouched; an
"old" copy is put there first).
"""

from __future__ import annotations

import copy
import json
import random
import struct
import zlib
from dataclasses import dataclass, field

SIZE = ["--width", "64", "--height", "64", "--rsm-size", "32", "--kernel", "3"]
SENTINEL = b"the previous, good output\n"


@dataclass
class Case:
    cls: str
    name: str
    argv: list
    files: dict = field(default_factory=dict)
    expect: str = "error"
    output: str | None = "out.png"
    #: the substring the one error line must contain (names the element or the limit)
    says: str | None = None


def base_doc() -> dict:
    """The Cornell box as a glTF document with an embedded (data: URI) buffer."""
    import tempfile
    from pathlib import Path

    from wgpu_il.scenes.builtins import builtin_scene
    from wgpu_il.scenes.export import export_gltf

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "cornell.gltf"
        export_gltf(builtin_scene("cornell"), path)
        return json.loads(path.read_text())


def _glb(doc: dict, bin_chunk: bytes = b"") -> bytes:
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    out = struct.pack("<II", len(js), 0x4E4F534A) + js
    if bin_chunk:
        bin_chunk += b"\0" * (-len(bin_chunk) % 4)
        out += struct.pack("<II", len(bin_chunk), 0x004E4942) + bin_chunk
    return struct.pack("<4sII", b"glTF", 2, 12 + len(out)) + out


def _png_header_only(width: int, height: int) -> bytes:
    """A PNG whose header declares width×height but whose data is one tiny zlib stream: a
    decompression bomb in spirit (the header is all a size check may read)."""
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 64))
            + chunk(b"IEND", b""))


def _render(name: str, *extra) -> list:
    return ["render", "{d}/" + name, "-o", "{d}/out.png", *SIZE, *extra]


# ----------------------------------------------------------------------------- glTF


def gltf_cases(base: dict) -> list[Case]:
    cases = []

    def mutated(cls, name, mutate, expect="error", says=None, extra=()):
        doc = copy.deepcopy(base)
        mutate(doc)
        cases.append(Case(cls, name, _render("s.gltf", *extra),
                          {"s.gltf": json.dumps(doc).encode()}, expect, says=says))

    def raw(cls, name, data: bytes, expect="error", says=None):
        cases.append(Case(cls, name, _render("s.gltf"), {"s.gltf": data}, expect, says=says))

    # --- structure: wrong types and references, seeded mutations
    raw("gltf-structure", "empty", b"")
    raw("gltf-structure", "not-json", b"{not json")
    raw("gltf-structure", "json-array", b"[1,2,3]")
    raw("gltf-structure", "latin1-json", b'{"asset": {"version": "2.0", "x": "\xe9"}}')
    raw("gltf-structure", "binary-garbage", bytes(range(256)) * 8)
    raw("gltf-structure", "deep-arrays", b"[" * 200_000 + b"]" * 200_000, says="nested too deeply")
    raw("gltf-structure", "deep-objects", b'{"a":' * 100_000 + b"1" + b"}" * 100_000)
    mutated("gltf-structure", "no-asset", lambda d: d.pop("asset"))
    mutated("gltf-structure", "version-1", lambda d: d["asset"].update(version="1.0"))
    mutated("gltf-structure", "required-ext", lambda d: d.update(extensionsRequired=["EXT_meshopt_compression"]))
    mutated("gltf-structure", "no-meshes", lambda d: d.update(meshes=[]))
    mutated("gltf-structure", "node-cycle", lambda d: d["nodes"][0].update(children=[0]))
    mutated("gltf-structure", "scene-index-huge", lambda d: d.update(scene=10**30))
    mutated("gltf-structure", "buffer-uri-escape", lambda d: d["buffers"][0].update(uri="../../etc/passwd"))
    mutated("gltf-structure", "buffer-uri-absolute", lambda d: d["buffers"][0].update(uri="/etc/passwd"))
    mutated("gltf-structure", "buffer-uri-http", lambda d: d["buffers"][0].update(uri="http://example.com/x.bin"))
    mutated("gltf-structure", "buffer-bad-base64",
            lambda d: d["buffers"][0].update(uri="data:application/octet-stream;base64,@@@"))
    mutated("gltf-structure", "buffer-length-huge", lambda d: d["buffers"][0].update(byteLength=10**15))
    mutated("gltf-structure", "view-offset-huge", lambda d: d["bufferViews"][0].update(byteOffset=2**62))
    mutated("gltf-structure", "view-stride-odd", lambda d: d["bufferViews"][0].update(byteStride=3))
    mutated("gltf-structure", "accessor-offset-negative", lambda d: d["accessors"][0].update(byteOffset=-4))
    mutated("gltf-structure", "accessor-count-past-view", lambda d: d["accessors"][0].update(count=10**6))
    mutated("gltf-structure", "index-past-vertices",
            lambda d: d["accessors"][1].update(count=d["accessors"][1]["count"])
            or d["meshes"][0]["primitives"][0].update(indices=0))
    mutated("gltf-structure", "material-ref-huge",
            lambda d: d["meshes"][0]["primitives"][0].update(material=10**9))
    mutated("gltf-structure", "camera-type-ortho", lambda d: d["cameras"][0].update(type="orthographic"),
            expect="error")
    mutated("gltf-structure", "light-type-area",
            lambda d: d["extensions"]["KHR_lights_punctual"]["lights"][0].update(type="area"))
    mutated("gltf-structure", "texcoord-huge",
            lambda d: d["materials"][0].setdefault("pbrMetallicRoughness", {}).update(
                baseColorTexture={"index": 0, "texCoord": 10**20}))

    rng = random.Random(18)
    hostile_values = [None, True, -1, 2**31, 2**64, 10**400, -0.0, 1e308, float("nan"),
                      float("inf"), "x", "", [], {}, [[[]]], {"a": 1}, [1e308] * 16, [0] * 3]
    targets = [("accessors", "count"), ("accessors", "componentType"), ("accessors", "type"),
               ("accessors", "bufferView"), ("accessors", "byteOffset"), ("accessors", "normalized"),
               ("accessors", "sparse"), ("bufferViews", "buffer"), ("bufferViews", "byteLength"),
               ("bufferViews", "byteStride"), ("nodes", "matrix"), ("nodes", "mesh"),
               ("nodes", "children"), ("nodes", "camera"), ("nodes", "extensions"),
               ("meshes", "primitives"), ("materials", "pbrMetallicRoughness"),
               ("materials", "doubleSided"), ("cameras", "perspective"), ("buffers", "byteLength")]
    for k in range(60):
        key, prop = rng.choice(targets)
        value = rng.choice(hostile_values)
        index = rng.randrange(4)

        def mutate(d, key=key, prop=prop, value=value, idx=index):
            items = d.get(key) or [{}]
            items[idx % len(items)][prop] = value
        # Some of these are harmless (a boolean doubleSided, [0,0,0] children ...): "any" means
        # exit 0 or 1, but always one clean line and never a traceback.
        mutated("gltf-mutation", f"{key}.{prop}={json.dumps(value)[:20]}#{k}", mutate, expect="any")
    return cases


def numeric_cases(base: dict) -> list[Case]:
    cases = []

    def mutated(name, mutate, expect="error", says=None):
        doc = copy.deepcopy(base)
        mutate(doc)
        cases.append(Case("numeric", name, _render("s.gltf"), {"s.gltf": json.dumps(doc).encode()},
                          expect, says=says))

    def light(d):
        return d["extensions"]["KHR_lights_punctual"]["lights"][0]

    def trs(d, i=5, **kw):
        n = d["nodes"][i]
        n.pop("matrix", None)
        n.update(kw)

    for v in (1e39, 1e30, 1e16, float("inf"), float("nan"), -1.0):
        mutated(f"light-intensity-{v}", lambda d, v=v: light(d).update(intensity=v))
    for v in ([1e39, 1, 1], [1e20, 0, 0], [float("nan"), 1, 1], [-1, 1, 1], [1, 1]):
        mutated(f"light-colour-{v}", lambda d, v=v: light(d).update(color=v))
    mutated("light-range-negative", lambda d: light(d).update(range=-1.0))
    mutated("light-range-nan", lambda d: light(d).update(range=float("nan")))
    mutated("light-cone-nan", lambda d: light(d)["spot"].update(outerConeAngle=float("nan")))
    for v in ([1e39, 0, 0], [1e20, 0, 0], [0, -1e12, 0], [float("nan"), 0, 0]):
        mutated(f"node-translation-{v}", lambda d, v=v: trs(d, translation=v))
    for v in ([1e30, 1e30, 1e30], [1e20, 1, 1], [float("inf"), 1, 1]):
        mutated(f"node-scale-{v}", lambda d, v=v: trs(d, scale=v))
    mutated("node-rotation-zero", lambda d: trs(d, rotation=[0, 0, 0, 0]))
    mutated("node-rotation-huge", lambda d: trs(d, rotation=[1e300, 1e300, 0, 0]), expect="any")
    mutated("node-matrix-1e39", lambda d: d["nodes"][5].update(matrix=[1e39] + [0] * 14 + [1]))
    # Legal and meant to work: zero scale hides a node (meshes invisible, the light unaffected).
    mutated("node-scale-zero", lambda d: trs(d, scale=[0, 0, 0]), expect="ok")
    mutated("node-scale-zero-one-axis", lambda d: trs(d, scale=[1, 0, 1]), expect="ok")
    mutated("node-matrix-zero", lambda d: d["nodes"][5].update(matrix=[0] * 15 + [1]), expect="ok")
    doc = copy.deepcopy(base)
    trs(doc, scale=[0, 0, 0])
    cases.append(Case("numeric", "node-scale-zero-animate", ["animate", "{d}/s.gltf", "-o",
                                                             "{d}/out.gif", *SIZE, "--frames", "2",
                                                             "--orbit"],
                      {"s.gltf": json.dumps(doc).encode()}, "ok", output="out.gif"))
    mutated("camera-yfov-tiny", lambda d: d["cameras"][0]["perspective"].update(yfov=1e-300))
    mutated("camera-yfov-nan", lambda d: d["cameras"][0]["perspective"].update(yfov=float("nan")))
    mutated("camera-znear-tiny", lambda d: d["cameras"][0]["perspective"].update(znear=1e-300))
    mutated("camera-znear-huge", lambda d: d["cameras"][0]["perspective"].update(znear=1e30))
    mutated("camera-zfar-inf", lambda d: d["cameras"][0]["perspective"].update(zfar=float("inf")))
    mutated("camera-aspect-tiny", lambda d: d["cameras"][0]["perspective"].update(aspectRatio=1e-300))
    mutated("material-colour-huge", lambda d: d["materials"][0].setdefault(
        "pbrMetallicRoughness", {}).update(baseColorFactor=[1e39, 1, 1, 1]))
    mutated("material-colour-nan", lambda d: d["materials"][0].setdefault(
        "pbrMetallicRoughness", {}).update(baseColorFactor=[float("nan"), 1, 1, 1]))
    return cases


def _with_normals(base: dict, normal: tuple, count_fraction=1.0) -> dict:
    """`base` with NORMAL attributes on mesh 0 set to `normal` (as a new embedded buffer)."""
    import base64

    doc = copy.deepcopy(base)
    prim = doc["meshes"][0]["primitives"][0]
    n = doc["accessors"][prim["attributes"]["POSITION"]]["count"]
    bad = int(n * count_fraction)
    normals = [normal] * bad + [(0.0, 1.0, 0.0)] * (n - bad)
    data = struct.pack(f"<{3 * n}f", *[c for v in normals for c in v])
    doc["buffers"].append({"byteLength": len(data), "uri": "data:application/octet-stream;base64,"
                           + base64.b64encode(data).decode()})
    doc["bufferViews"].append({"buffer": len(doc["buffers"]) - 1, "byteLength": len(data)})
    doc["accessors"].append({"bufferView": len(doc["bufferViews"]) - 1, "componentType": 5126,
                             "count": n, "type": "VEC3"})
    prim["attributes"]["NORMAL"] = len(doc["accessors"]) - 1
    return doc


def normal_cases(base: dict) -> list[Case]:
    nan = float("nan")
    cases = []
    for name, normal, frac in (("nan", (nan, nan, nan), 1.0), ("zero", (0.0, 0.0, 0.0), 1.0),
                               ("inf", (float("inf"), 0.0, 0.0), 0.5), ("tiny", (1e-30, 0, 0), 1.0),
                               ("some-nan", (nan, 0.0, 1.0), 0.25)):
        doc = _with_normals(base, normal, frac)
        cases.append(Case("numeric", f"normals-{name}", _render("s.gltf"),
                          {"s.gltf": json.dumps(doc).encode()}, "ok"))
    return cases


def resource_cases(base: dict) -> list[Case]:
    cases = []

    def mutated(name, mutate, says=None, cmd=None):
        doc = copy.deepcopy(base)
        mutate(doc)
        cases.append(Case("resources", name, cmd or _render("s.gltf"),
                          {"s.gltf": json.dumps(doc).encode()}, "error", says=says,
                          output="out.png" if cmd is None else "out.gif"))

    def zero_accessor(count, atype="VEC3", sparse=None):
        def mutate(d):
            acc = {"componentType": 5126, "count": count, "type": atype}
            if sparse:
                acc["sparse"] = sparse
            d["accessors"].append(acc)
            d["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = len(d["accessors"]) - 1
        return mutate

    for count in (10**8, 10**9, 10**12, 2**62):
        mutated(f"accessor-count-{count}-no-view", zero_accessor(count), says="declares")
    mutated("accessor-mat4-count-huge", zero_accessor(10**9, "MAT4"), says="declares")
    mutated("sparse-count-huge", zero_accessor(10**9, sparse={"count": 10**9, "indices": {
        "bufferView": 0, "componentType": 5125}, "values": {"bufferView": 0}}))
    # an animation whose keys span 1e9 s: billions of frames at 24 fps
    import base64
    times = struct.pack("<2f", 0.0, 1e9)
    values = struct.pack("<6f", 0, 0, 0, 0, 1, 0)
    data = times + values

    def long_animation(d):
        d["buffers"].append({"byteLength": len(data), "uri": "data:application/octet-stream;base64,"
                             + base64.b64encode(data).decode()})
        b = len(d["buffers"]) - 1
        d["bufferViews"] += [{"buffer": b, "byteLength": 8}, {"buffer": b, "byteOffset": 8, "byteLength": 24}]
        v = len(d["bufferViews"])
        d["accessors"] += [{"bufferView": v - 2, "componentType": 5126, "count": 2, "type": "SCALAR",
                            "min": [0.0], "max": [1e9]},
                           {"bufferView": v - 1, "componentType": 5126, "count": 2, "type": "VEC3"}]
        a = len(d["accessors"])
        d["animations"] = [{"name": "long", "samplers": [{"input": a - 2, "output": a - 1}],
                            "channels": [{"sampler": 0, "target": {"node": 5, "path": "translation"}}]}]
    def animated(path, values, node=5, name="anim"):
        def mutate(d):
            blob = struct.pack("<2f", 0.0, 1.0) + struct.pack(f"<{len(values)}f", *values)
            d["buffers"].append({"byteLength": len(blob), "uri": "data:application/octet-stream;base64,"
                                 + base64.b64encode(blob).decode()})
            b = len(d["buffers"]) - 1
            d["bufferViews"] += [{"buffer": b, "byteLength": 8},
                                 {"buffer": b, "byteOffset": 8, "byteLength": 4 * len(values)}]
            v = len(d["bufferViews"])
            d["accessors"] += [{"bufferView": v - 2, "componentType": 5126, "count": 2,
                                "type": "SCALAR", "min": [0.0], "max": [1.0]},
                               {"bufferView": v - 1, "componentType": 5126, "count": 2,
                                "type": "VEC3"}]
            a = len(d["accessors"])
            d["animations"] = [{"name": name, "samplers": [{"input": a - 2, "output": a - 1}],
                                "channels": [{"sampler": 0, "target": {"node": node, "path": path}}]}]
        return mutate

    animate_gif = ["animate", "{d}/s.gltf", "-o", "{d}/out.gif", *SIZE, "--fps", "2"]
    doc = copy.deepcopy(base)
    animated("scale", [1, 1, 1, 0, 0, 0])(doc)
    cases.append(Case("numeric", "animated-scale-to-zero", animate_gif,
                      {"s.gltf": json.dumps(doc).encode()}, "ok", output="out.gif"))
    for label, path, values in (("translation-1e20", "translation", [0, 0, 0, 1e20, 0, 0]),
                                ("scale-1e30", "scale", [1, 1, 1, 1e30, 1e30, 1e30])):
        doc = copy.deepcopy(base)
        animated(path, values)(doc)
        cases.append(Case("numeric", f"animated-{label}", animate_gif,
                          {"s.gltf": json.dumps(doc).encode()}, "error", output="out.gif",
                          says="animation"))
    for out in ("out.gif", "out.mp4", "f/%04d.png"):
        mutated(f"animation-1e9-seconds-{out}", long_animation, says="frames",
                cmd=["animate", "{d}/s.gltf", "-o", "{d}/" + out, *SIZE])
    # a GIF of many frames is refused before rendering (pillow keeps every frame)
    cases.append(Case("resources", "gif-too-many-frames",
                      ["animate", "cornell", "-o", "{d}/out.gif", "--frames", "99999",
                       "--width", "4096", "--height", "4096"], {}, "error", output="out.gif"))
    cases.append(Case("resources", "frames-1e12", ["animate", "cornell", "-o", "{d}/out.gif",
                                                   "--frames", str(10**12), *SIZE],
                      {}, "error", output="out.gif", says="frames"))
    # textures whose header declares a huge image
    for w, h in ((100_000, 100_000), (20_000, 20_000), (2**31 - 1, 1)):
        png = _png_header_only(w, h)

        def textured(d, png=png):
            import base64 as b64
            d["images"] = [{"uri": "data:image/png;base64," + b64.b64encode(png).decode()}]
            d["textures"] = [{"source": 0}]
            d["materials"][0].setdefault("pbrMetallicRoughness", {})["baseColorTexture"] = {"index": 0}
        mutated(f"texture-{w}x{h}", textured)
    # a real texture one pixel wider than any device allows on lavapipe (16384)
    import io as stdio

    from PIL import Image
    buf = stdio.BytesIO()
    Image.new("RGB", (16385, 1), (200, 100, 50)).save(buf, format="PNG")
    png = buf.getvalue()
    mutated("texture-16385x1-real", lambda d, png=png: textured(d, png),
            says="texture")
    # options that ask for huge frames
    for w, h in (("100000", "100000"), ("16384", "16384"), ("2147483647", "1")):
        cases.append(Case("resources", f"image-{w}x{h}", ["render", "cornell", "-o", "{d}/out.png",
                                                         "--width", w, "--height", h], {}, "error"))
    cases.append(Case("resources", "rsm-2^20", ["render", "cornell", "-o", "{d}/out.png", *SIZE[:4],
                                                "--rsm-size", str(2**20)], {}, "error"))
    return cases


# ----------------------------------------------------------------------------- GLB


def glb_cases(base: dict) -> list[Case]:
    import base64

    doc = copy.deepcopy(base)
    blob = base64.b64decode(doc["buffers"][0]["uri"].split(",", 1)[1])
    del doc["buffers"][0]["uri"]
    good = _glb(doc, blob)
    cases = [Case("glb", "valid", ["render", "{d}/s.glb", "-o", "{d}/out.png", *SIZE],
                  {"s.glb": good}, "ok")]

    def add(name, data, expect="error"):
        cases.append(Case("glb", name, ["render", "{d}/s.glb", "-o", "{d}/out.png", *SIZE],
                          {"s.glb": data}, expect))
    for cut in (0, 4, 11, 12, 19, 20, 100, len(good) // 2, len(good) - 1):
        add(f"truncated-{cut}", good[:cut])
    add("bad-magic", b"glTX" + good[4:])
    add("version-1", good[:4] + struct.pack("<I", 1) + good[8:])
    add("length-huge", good[:8] + struct.pack("<I", 2**32 - 1) + good[12:])
    add("json-chunk-length-huge", good[:12] + struct.pack("<I", 2**32 - 4) + good[16:])
    add("json-chunk-type-wrong", good[:16] + struct.pack("<I", 0x004E4942) + good[20:])
    add("no-bin-chunk", _glb(doc))
    add("bin-chunk-short", _glb(doc, blob[: len(blob) // 3]))
    add("bin-byteLength-huge", _glb(dict(doc, buffers=[{"byteLength": 2**40}]), blob))
    add("json-nul-padding", good.replace(b"    ", b"\0\0\0\0", 1), expect="any")
    add("json-chunk-binary", _glb(doc, blob)[:20] + bytes(range(256)) * 4)
    rng = random.Random(1818)
    for k in range(20):  # random byte flips in the header and JSON chunk
        data = bytearray(good)
        for _ in range(rng.randint(1, 6)):
            pos = rng.randrange(min(len(data), 400))
            data[pos] = rng.randrange(256)
        add(f"byte-flips#{k}", bytes(data), expect="any")
    return cases


# ----------------------------------------------------------------------------- OBJ

_OBJ_BOX = (b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
            b"f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 4 8 7\nf 4 7 3\n")
_OBJ_OPTS = ["--camera", "3,2,3:0.5,0.5,0.5", "--light", "spot:2,3,2:0.5,0,0.5:20:50"]


def obj_cases() -> list[Case]:
    cases = []

    def add(name, data, expect="error", extra_files=None, says=None):
        files = {"s.obj": data, **(extra_files or {})}
        cases.append(Case("obj", name, ["render", "{d}/s.obj", "-o", "{d}/out.png", *SIZE, *_OBJ_OPTS],
                          files, expect, says=says))
    add("valid", _OBJ_BOX, "ok")
    add("latin1-comment", b"# caf\xe9 cr\xe8me\n" + _OBJ_BOX, "ok")
    add("latin1-group-name", b"g caf\xe9\n" + _OBJ_BOX, "ok")
    add("utf16-bom", b"\xff\xfe" + _OBJ_BOX.decode().encode("utf-16-le"), "any")
    add("empty", b"")
    add("only-comments", b"# nothing\n" * 10)
    add("binary-garbage", bytes(range(256)) * 16, "any")
    add("nan-vertex", _OBJ_BOX.replace(b"v 1 1 1", b"v nan 1 1"))
    add("inf-vertex", _OBJ_BOX.replace(b"v 1 1 1", b"v inf 1 1"))
    add("huge-vertex", _OBJ_BOX.replace(b"v 1 1 1", b"v 1e39 1 1"))
    add("far-vertex", _OBJ_BOX.replace(b"v 1 1 1", b"v 1e20 1 1"))
    add("face-past-vertices", _OBJ_BOX + b"f 1 2 99\n", "any")
    add("face-negative-past", _OBJ_BOX + b"f -1 -2 -99\n", "any")
    add("face-zero-index", _OBJ_BOX + b"f 0 1 2\n", "any")
    add("face-index-huge", _OBJ_BOX + b"f 1 2 99999999999999999999\n", "any")
    add("nan-normals", _OBJ_BOX.replace(b"f ", b"vn nan nan nan\nf ", 1).replace(
        b"f 1 3 2\n", b"f 1//1 3//1 2//1\n"), "any")
    add("zero-normals", b"vn 0 0 0\n" + _OBJ_BOX.replace(b"f 1 3 2\n", b"f 1//1 3//1 2//1\n"), "any")
    add("mtllib-escape", b"mtllib ../../../etc/passwd\n" + _OBJ_BOX)
    add("mtllib-absolute", b"mtllib /etc/passwd\n" + _OBJ_BOX)
    add("mtllib-missing", b"mtllib missing.mtl\n" + _OBJ_BOX, "ok")
    add("mtl-kd-nan", b"mtllib m.mtl\nusemtl a\n" + _OBJ_BOX, "any",
        {"m.mtl": b"newmtl a\nKd nan 1 1\n"})
    add("mtl-kd-huge", b"mtllib m.mtl\nusemtl a\n" + _OBJ_BOX, "error",  # as glTF's 1e39
        {"m.mtl": b"newmtl a\nKd 1e39 1 1\n"})
    add("mtl-kd-text", b"mtllib m.mtl\nusemtl a\n" + _OBJ_BOX, "error",
        {"m.mtl": b"newmtl a\nKd one two three\n"})
    add("mtl-latin1", b"mtllib m.mtl\nusemtl a\n" + _OBJ_BOX, "ok",
        {"m.mtl": b"# \xe9t\xe9\nnewmtl a\nKd 0.5 0.5 0.5\n"})
    add("mtl-map-escape", b"mtllib m.mtl\nusemtl a\n" + _OBJ_BOX, "error",
        {"m.mtl": b"newmtl a\nmap_Kd ../../../../etc/passwd\n"})
    add("mtl-map-bomb", b"mtllib m.mtl\nusemtl a\nvt 0 0\n" + _OBJ_BOX, "any",
        {"m.mtl": b"newmtl a\nmap_Kd t.png\n", "t.png": _png_header_only(60_000, 60_000)})
    add("long-line", b"v " + b"1" * 1_000_000 + b" 0 0\n" + _OBJ_BOX, "any")
    add("points-only", b"v 0 0 0\nv 1 0 0\np 1 2\n")
    add("lines-only", b"v 0 0 0\nv 1 0 0\nl 1 2\n")
    rng = random.Random(77)
    for k in range(12):
        data = bytearray(_OBJ_BOX)
        for _ in range(rng.randint(1, 5)):
            data[rng.randrange(len(data))] = rng.choice(b"-.e+0123456789 /\nxn\xe9\0")
        add(f"byte-flips#{k}", bytes(data), "any")
    return cases


# ----------------------------------------------------------------------------- options


def option_cases() -> list[Case]:
    cases = []

    def render(name, *opts, expect="error", says=None):
        cases.append(Case("options", f"render {name}", ["render", "cornell", "-o", "{d}/out.png",
                                                        *SIZE, *opts], {}, expect, says=says))

    def animate(name, *opts, out="out.gif", expect="error", says=None):
        cases.append(Case("options", f"animate {name}", ["animate", "cornell", "-o", "{d}/" + out,
                                                         *SIZE, "--frames", "2", *opts], {},
                          expect, output=out if "%" not in out else None, says=says))

    for cam in ("0,0.5,2:0,0.5,0:1e-300", "0,0.5,2:0,0.5,0:0", "0,0.5,2:0,0.5,0:180",
                "0,0.5,2:0,0.5,0:nan", "nan,0,0:0,0,0", "inf,0,0:0,0,0", "1e39,0,0:0,0,0",
                "1e20,0,0:0,0,0", "0,0,0:0,0,0", "0,0.5,2", "a,b,c:d,e,f", "0,0.5,2:0,0.5,0:45:9",
                "", "::"):
        render(f"--camera {cam!r}", "--camera", cam)
    for light in ("spot:0,0.5,0:0,0,0:nan", "spot:0,0.5,0:0,0,0:1e39", "spot:0,0.5,0:0,0,0:1e16",
                  "spot:0,0.5,0:0,0,0:-1", "spot:0,0.5,0:0,0,0:10:90", "spot:0,0.5,0:0,0,0:10:nan",
                  "spot:0,0.5,0:0,0,0:10:40:50", "directional:0,0,0:10", "directional:0,-1,0:inf",
                  "directional:0,-1,0:1e300", "point:0,1,0", "point:0,1,0:10:0",
                  "spot:1e39,0,0:0,0,0:10", "spot"):
        render(f"--light {light!r}", "--light", light)
    for opt, values in (("--exposure", ("nan", "inf", "-inf", "1e9", "41")),
                        ("--d-min", ("nan", "-1", "inf", "1e300")),
                        ("--temporal", ("nan", "1", "-0.5", "inf")),
                        ("--kernel", ("0", "2", "-3", "99999", "1e3")),
                        ("--rsm-size", ("0", "7", "-8", "abc")),
                        ("--pcf", ("-1", "5", "99999999999999999999")),
                        ("--grid", ("0", "-1", "100000", "nan")),
                        ("--lightmap-size", ("0", "1000000")),
                        ("--width", ("0", "-1", "abc", "1.5", "")),
                        ("--height", ("0", "-64")),
                        ("--il-scale", ("0.3", "nan")),
                        ("--shadows", ("bogus",)),
                        ("--tonemap", ("bogus",))):
        for v in values:
            usage = opt in ("--il-scale", "--shadows", "--tonemap") or (
                v in ("abc", "1.5", "", "1e3", "nan") and opt in ("--kernel", "--rsm-size", "--pcf",
                                                                   "--grid", "--width", "--height"))
            render(f"{opt} {v!r}", f"{opt}={v}", expect="usage" if usage else "error")
    render("--buffer bogus", "--buffer", "bogus")
    cases.append(Case("options", "render --buffer grid.occupancy -o x.exr",
                      ["render", "cornell", "-o", "{d}/out.exr", *SIZE, "--shadows", "occupancy",
                       "--buffer", "grid.occupancy"], {}, "error", output="out.exr",
                      says="volume"))
    cases.append(Case("options", "render -o out.txt", ["render", "cornell", "-o", "{d}/out.txt", *SIZE],
                      {}, "error", output=None))
    cases.append(Case("options", "render -o folder", ["render", "cornell", "-o", "{d}", *SIZE],
                      {}, "error", output=None))
    cases.append(Case("options", "render -o missing/x.png", ["render", "cornell", "-o",
                                                             "{d}/missing/out.png", *SIZE],
                      {}, "error", output=None))
    cases.append(Case("options", "render unknown scene", ["render", "{d}/nope.gltf", "-o",
                                                          "{d}/out.png", *SIZE], {}, "error"))
    cases.append(Case("options", "render scene.txt", ["render", "{d}/s.txt", "-o", "{d}/out.png"],
                      {"s.txt": b"hello"}, "error"))
    for v in ("0", "-1", "nan", "inf", "1e300", "1e-300", "abc", "0.001"):
        animate(f"--fps {v}", "--fps", v, expect="usage" if v == "abc" else "error")
    animate("--fps 0.001 mp4", "--fps", "0.001", out="out.mp4", expect="ok")
    animate("--fps 1000 gif", "--fps", "1000", expect="ok")
    for v in ("nan", "inf", "1e300", "1e7"):
        animate(f"--orbit-degrees {v}", "--orbit", "--orbit-degrees", v)
    animate("--orbit-degrees -inf (an option to argparse)", "--orbit", "--orbit-degrees", "-inf",
            expect="usage")
    animate("-o f/%s.png (a valid pattern)", out="f/%s.png", expect="ok")
    for v in ("nan", "1e300", "720"):
        animate(f"--sweep-degrees {v}", "--light-sweep", "--sweep-degrees", v)
    for v in ("0", "11", "-1", "nan"):
        animate(f"--quality {v}", "--quality", v, out="out.mp4")
    for v in ("nan", "inf", "1e300"):
        animate(f"--start {v}", "--start", v)
    for v in ("0", "-5", "1.5"):
        animate(f"--frames {v}", "--frames", v, expect="usage" if v == "1.5" else "error")
    for pattern in ("f/%d%d.png", "f/%c.png", "f/%0999999999d.png", "f/%.999999999d.png",
                    "f/%04d.txt", "f/%04d", "f/%q.png", "f/%04d.png%", "f/%(x)d.png", "f/%*d.png",
                    "f/%04d" + "x" * 300 + ".png"):
        animate(f"-o {pattern[:30]!r}", out=pattern)
    animate("-o out.avi", out="out.avi")
    animate("--linear -o out.mp4", "--linear", out="out.mp4")
    animate("--animation nope", "--animation", "nope")
    cases.append(Case("options", "export-scene cornell:3", ["export-scene", "cornell:3",
                                                            "{d}/out.gltf"], {}, "error", output="out.gltf"))
    cases.append(Case("options", "export-scene atrium:-5", ["export-scene", "atrium:-5",
                                                            "{d}/out.gltf"], {}, "error", output="out.gltf"))
    cases.append(Case("options", "export-scene nope", ["export-scene", "nope", "{d}/out.gltf"], {},
                      "error", output="out.gltf"))
    cases.append(Case("options", "export-scene -> .txt", ["export-scene", "cornell", "{d}/out.txt"],
                      {}, "error", output="out.txt"))
    cases.append(Case("options", "no command", [], {}, "usage", output=None))
    cases.append(Case("options", "unknown command", ["frobnicate"], {}, "usage", output=None))
    cases.append(Case("options", "render --bogus", ["render", "--bogus"], {}, "usage", output=None))
    # Successful runs at extremes that must still give a finite, non-black image.
    render("--exposure 40 (bright, finite)", "--exposure", "40", expect="ok")
    render("--camera narrow 0.05°", "--camera", "0,0.25,2:0,0.25,0:0.05", expect="ok")
    return cases


def all_cases() -> list[Case]:
    base = base_doc()
    cases = (gltf_cases(base) + numeric_cases(base) + normal_cases(base) + resource_cases(base)
             + glb_cases(base) + obj_cases() + option_cases())
    names = [f"{c.cls}/{c.name}" for c in cases]
    assert len(names) == len(set(names)), "case names must be unique"
    return cases
