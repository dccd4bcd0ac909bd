"""glTF node hierarchy and node animations, played by time.

A loaded glTF scene keeps its nodes (`Scene.nodes`: local translation / rotation / scale or
matrix, parent, and the meshes, cameras and lights the node carries) and its animations
(`Scene.animations`). `evaluate(scene, t)` samples every channel at `t` seconds, recomposes
the world matrices down the hierarchy and moves what hangs on the nodes: mesh transforms
(re-uploaded per changed mesh by the renderer), camera poses and light positions/directions.

Interpolation follows glTF 2.0 (3.11 and Appendix C): STEP holds a key's value until the
next key; LINEAR interpolates translation and scale linearly and rotation by spherical linear
interpolation along the shorter arc; CUBICSPLINE is the Hermite spline through the keys with
the file's in/out tangents (scaled by the key interval), rotations normalised afterwards.
Before the first key a channel holds the first value, after the last the last one (or, with
`loop=True`, time wraps over the animation's [start, end): the end itself is the next loop's
start, the first pose, as t = start + duration is. A sequence of one loop samples [start, end)
(`animate --loop`: output/timeline.py); the end pose is loop=False's, or the viewer's at the
end of its slider, viewer/playback.py). The key a time falls at is found
at float32 precision, as the file stores key times (t = 0.1 s is at the key "0.1"). Morph-target
`weights` channels are not supported (morph targets are drawn at their default weights, when
the file is read): they are skipped, with one warning line for the file.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field

import numpy as np

from ..errors import SceneError
from .gltf_not_drawn import MORPH_WEIGHTS, NO_TARGET, NotDrawn
from .transforms import decompose, posed, quat_matrix, slerp, trs_matrix

INTERPOLATIONS = ("LINEAR", "STEP", "CUBICSPLINE")
PATHS = {"translation": 3, "rotation": 4, "scale": 3}


# ----------------------------------------------------------------------------- nodes


@dataclass
class Node:
    """A glTF node: its local transform and what hangs on it."""

    name: str
    translation: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rotation: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.0, 1.0]))
    scale: np.ndarray = field(default_factory=lambda: np.ones(3))
    #: the file's `matrix`, when it gave one instead of TRS (used as is unless animated)
    matrix: np.ndarray | None = None
    parent: int | None = None  # index into Scene.nodes
    children: list[int] = field(default_factory=list)
    meshes: list = field(default_factory=list)  # Mesh objects of this node's primitives
    cameras: list = field(default_factory=list)
    lights: list = field(default_factory=list)
    #: the current animated values (path → value) set by `evaluate`
    pose: dict = field(default_factory=dict)

    def local_matrix(self, pose: dict | None = None) -> np.ndarray:
        pose = self.pose if pose is None else pose
        if self.matrix is not None and not pose:
            return self.matrix.copy()
        if self.matrix is not None:
            t, r, s = decompose(self.matrix)
        else:
            t, r, s = self.translation, self.rotation, self.scale
        return trs_matrix(pose.get("translation", t), pose.get("rotation", r),
                          pose.get("scale", s))

    def local_rotation(self) -> np.ndarray:
        """The 3×3 rotation of local_matrix(), scale left out (kept where a zero scale empties
        the matrix: posed())."""
        base = self.rotation if self.matrix is None else decompose(self.matrix)[1]
        q = np.asarray(self.pose.get("rotation", base), np.float64)
        return quat_matrix(q / np.linalg.norm(q))

    def remapped(self, new: dict) -> Node:
        """A copy whose meshes/cameras/lights are replaced through `new` (id → object)."""
        return Node(self.name, self.translation.copy(), self.rotation.copy(), self.scale.copy(),
                    None if self.matrix is None else self.matrix.copy(), self.parent,
                    list(self.children), [new.get(id(m), m) for m in self.meshes],
                    [new.get(id(c), c) for c in self.cameras],
                    [new.get(id(li), li) for li in self.lights], dict(self.pose))


def world_matrices(nodes: list[Node]) -> list[np.ndarray]:
    """World matrix of every node (parent's world · local), as the loader composes them."""
    world: list[np.ndarray | None] = [None] * len(nodes)

    def resolve(i):
        chain = []
        while i is not None and world[i] is None:
            chain.append(i)
            i = nodes[i].parent
        parent = np.eye(4) if i is None else world[i]
        for j in reversed(chain):
            parent = world[j] = parent @ nodes[j].local_matrix()
        return world

    for i in range(len(nodes)):
        if world[i] is None:
            resolve(i)
    return world


def world_rotation(nodes: list[Node], index: int) -> np.ndarray:
    """The 3×3 product of node `index`'s and its ancestors' rotations, scales left out."""
    r = np.eye(3)
    while index is not None:
        r = nodes[index].local_rotation() @ r
        index = nodes[index].parent
    return r


def apply_nodes(scene) -> None:
    """Move every mesh, camera and light attached to a node to its node's current world pose
    (a zero-scale node's cameras and lights keep their nodes' rotations, as when loaded)."""
    for index, (node, world) in enumerate(zip(scene.nodes, world_matrices(scene.nodes))):
        for mesh in node.meshes:
            if mesh.transform.shape != (4, 4) or not np.array_equal(mesh.transform, world):
                mesh.transform = world.copy()
        if node.cameras or node.lights:
            pose = posed(world, lambda index=index: world_rotation(scene.nodes, index))
            for cam in node.cameras:
                cam.world_from_camera = pose.copy()
            direction = -pose[:3, 2] / np.linalg.norm(pose[:3, 2])
            for light in node.lights:
                if hasattr(light, "direction"):  # spot, directional; a point light has none
                    light.direction = direction.copy()
                if hasattr(light, "position"):  # spot, point; a directional one has none
                    light.position = pose[:3, 3].copy()


def set_node_transform(scene, name, matrix=None, *, translation=None, rotation=None, scale=None):
    node = scene.node(name)
    if matrix is not None:
        if translation is not None or rotation is not None or scale is not None:
            raise SceneError("give either a matrix or translation/rotation/scale, not both")
        m = _numbers(matrix, f"transform of node {name!r} must be a finite 4×4 matrix")
        if m.shape != (4, 4) or not np.all(np.isfinite(m)):
            raise SceneError(f"transform of node {name!r} must be a finite 4×4 matrix")
        if not np.all(np.abs(m[3] - (0, 0, 0, 1)) <= 1e-6):  # scene.affine4's rule for its meshes
            raise SceneError(f"transform of node {name!r} must be affine, its last row 0, 0, 0, 1, "
                             f"got {', '.join(f'{v:g}' for v in m[3])}")
        node.translation, node.rotation, node.scale = decompose(m)
        node.matrix = m
    else:
        # every value checked before any is set: a bad scale after a good translation left the
        # node half moved (and a string ended in numpy's "could not convert string to float")
        given = {}
        for value, key in ((translation, "translation"), (rotation, "rotation"), (scale, "scale")):
            if value is not None:
                what = f"node {name!r}: {key} must be {PATHS[key]} finite numbers"
                v = _numbers(value, what).reshape(-1)
                if v.shape != (PATHS[key],) or not np.all(np.isfinite(v)):
                    raise SceneError(what)
                if key == "rotation":
                    if not np.linalg.norm(v) > 1e-12:
                        raise SceneError(f"node {name!r}: rotation must be a non-zero quaternion")
                    v = v / np.linalg.norm(v)
                given[key] = v
        if node.matrix is not None:  # switch to TRS, starting from the matrix's
            node.translation, node.rotation, node.scale = decompose(node.matrix)
            node.matrix = None
        for key, v in given.items():
            setattr(node, key, v)
    apply_nodes(scene)


def _numbers(value, message: str) -> np.ndarray:
    """`value` as a float64 array, or a SceneError with `message`."""
    try:
        return np.array(value, np.float64)
    except (TypeError, ValueError):
        raise SceneError(f"{message}, got {value!r}") from None


# ----------------------------------------------------------------------------- animations


@dataclass
class Sampler:
    input: np.ndarray  # (K,) key times, seconds, strictly increasing
    output: np.ndarray  # (K, C) values, or (K, 3, C) in-tangent/value/out-tangent (CUBICSPLINE)
    interpolation: str = "LINEAR"

    def __post_init__(self):
        self.input = np.asarray(self.input, np.float64).reshape(-1)
        self.output = np.asarray(self.output, np.float64)
        if self.interpolation not in INTERPOLATIONS:
            raise SceneError(f"unknown interpolation {self.interpolation!r}; "
                             f"glTF has {list(INTERPOLATIONS)}")
        k = len(self.input)
        if k == 0 or not np.all(np.isfinite(self.input)) or np.any(np.diff(self.input) <= 0):
            raise SceneError("animation key times must be finite, strictly increasing and at "
                             "least one")
        if self.interpolation == "CUBICSPLINE":
            if self.output.ndim == 2 and len(self.output) == 3 * k:
                self.output = self.output.reshape(k, 3, -1)
            if self.output.shape[:2] != (k, 3):
                raise SceneError(f"CUBICSPLINE sampler needs 3 outputs (in-tangent, value, "
                                 f"out-tangent) per key: {k} keys, {len(self.output)} outputs")
        elif self.output.ndim != 2 or len(self.output) != k:
            raise SceneError(f"{self.interpolation} sampler has {len(self.output)} outputs for "
                             f"{k} key times")
        if not np.all(np.isfinite(self.output)):
            raise SceneError("animation values must be finite")

    @property
    def components(self) -> int:
        return self.output.shape[-1]

    def sample(self, t: float, rotation: bool = False) -> np.ndarray:
        ts = self.input
        values = self.output[:, 1] if self.interpolation == "CUBICSPLINE" else self.output
        # A glTF file's key times are float32: its key "0.1" is 0.100000001490116, so t = 0.1 s
        # fell 1.5e-9 s before it and a STEP channel showed the previous key's value on the very
        # frame of the key (about half the keys, as they round up). The key is found with t at
        # the keys' precision; the interpolation weight stays t's own.
        tk = float(np.float32(t)) if abs(t) < 1e38 else t
        if len(ts) == 1 or tk <= ts[0]:
            v = values[0]
        elif tk >= ts[-1]:
            v = values[-1]
        else:
            k = int(np.searchsorted(ts, tk, side="right")) - 1  # ts[k] <= tk < ts[k+1]
            dt = ts[k + 1] - ts[k]
            u = min(max((t - ts[k]) / dt, 0.0), 1.0)
            if self.interpolation == "STEP":
                v = values[k]
            elif self.interpolation == "LINEAR":
                v = slerp(values[k], values[k + 1], u) if rotation else \
                    (1.0 - u) * values[k] + u * values[k + 1]
            else:  # Hermite with tangents b_k (out of k) and a_{k+1} (into k+1), glTF C.4
                u2, u3 = u * u, u * u * u
                v = ((2 * u3 - 3 * u2 + 1) * values[k] + (u3 - 2 * u2 + u) * dt * self.output[k, 2]
                     + (-2 * u3 + 3 * u2) * values[k + 1] + (u3 - u2) * dt * self.output[k + 1, 0])
        v = np.array(v, np.float64)
        if rotation:
            n = np.linalg.norm(v)
            v = v / n if n > 1e-12 else np.array([0.0, 0.0, 0.0, 1.0])
        return v


@dataclass
class Channel:
    node: int  # index into Scene.nodes
    path: str  # "translation", "rotation" or "scale"
    sampler: Sampler

    def __post_init__(self):
        if self.path not in PATHS:
            raise SceneError(f"animation channel path {self.path!r} is not one of {list(PATHS)}")
        if self.sampler.components != PATHS[self.path]:
            raise SceneError(f"a {self.path} channel needs {PATHS[self.path]} components per "
                             f"value, its sampler has {self.sampler.components}")

    def sample(self, t: float) -> np.ndarray:
        return self.sampler.sample(t, rotation=self.path == "rotation")


@dataclass
class Animation:
    name: str
    channels: list[Channel] = field(default_factory=list)

    @property
    def start(self) -> float:
        return min((float(c.sampler.input[0]) for c in self.channels), default=0.0)

    @property
    def end(self) -> float:
        return max((float(c.sampler.input[-1]) for c in self.channels), default=0.0)

    @property
    def duration(self) -> float:
        return self.end - self.start

    def pose(self, t: float, loop: bool = False) -> dict[int, dict[str, np.ndarray]]:
        """node → {path: value} at time t (with `loop`, t wrapped onto [start, end))."""
        if loop and self.duration > 0:
            t = self.start + (t - self.start) % self.duration
        out: dict[int, dict[str, np.ndarray]] = {}
        for c in self.channels:
            out.setdefault(c.node, {})[c.path] = c.sample(t)
        return out

    def apply(self, scene, t: float, loop: bool = False) -> None:
        evaluate(scene, t, self, loop)


def find_animation(scene, which) -> Animation:
    if isinstance(which, Animation):
        return which
    if isinstance(which, int) and not isinstance(which, bool):
        if 0 <= which < len(scene.animations):
            return scene.animations[which]
        raise SceneError(f"scene {scene.name!r} has {len(scene.animations)} animation(s), "
                         f"{[a.name for a in scene.animations]}; there is no animation {which}")
    for a in scene.animations:
        if a.name == which:
            return a
    raise SceneError(f"scene {scene.name!r} has no animation named {which!r}; it has "
                     f"{[a.name for a in scene.animations] or 'none'}")


def animation_option(scene, which) -> Animation | None:
    """The animation an `--animation NAME|INDEX` option (or an `animation=` argument) names:
    None for all of them at once; a name, else a whole number as the index, or an Animation.
    One SceneError line otherwise: the scene's names for an unknown one, or that the scene has
    none (`wgpu-il view` and `animate` both read it so)."""
    if which is None or isinstance(which, Animation):
        return which
    if not scene.animations:
        raise SceneError(f"scene {scene.name!r} has no animations: there is no animation "
                         f"{which!r} to play (leave out --animation)")
    if isinstance(which, str) and not any(a.name == which for a in scene.animations):
        text = which.strip()
        if text.isdigit():
            which = int(text)
        else:
            import difflib

            # a near name, as --camera and the settings say (--animation gro named none)
            near = difflib.get_close_matches(text, [a.name for a in scene.animations], n=1,
                                             cutoff=0.7)
            hint = f" (did you mean {near[0]!r}?)" if near else ""
            raise SceneError(f"scene {scene.name!r} has no animation named {which!r}{hint}; it "
                             f"has {[a.name for a in scene.animations]} (or give an index, 0 to "
                             f"{len(scene.animations) - 1})")
    return find_animation(scene, which)


def evaluate(scene, t: float, animation=None, loop: bool = False) -> None:
    """Pose `scene` at time `t`: `animation` (name, index or Animation), or all of them."""
    anims = scene.animations if animation is None else [find_animation(scene, animation)]
    if not isinstance(t, numbers.Real) or isinstance(t, bool):  # math.isfinite's TypeError
        raise SceneError(f"animation time must be a number of seconds, got {t!r}")
    if not math.isfinite(t):
        raise SceneError(f"animation time must be finite, got {t}")
    for node in scene.nodes:
        node.pose = {}
    for anim in anims:  # later animations win where two target the same node and path
        for index, values in anim.pose(t, loop).items():
            scene.nodes[index].pose.update(values)
    apply_nodes(scene)


def duration(scene, animation=None) -> float:
    """End time of `animation` (or of the latest of all), seconds; 0 without animations."""
    anims = scene.animations if animation is None else [find_animation(scene, animation)]
    return max((a.end for a in anims), default=0.0)


# ----------------------------------------------------------------------------- glTF reading


def read_gltf(reader, attached: dict[int, list]) -> tuple[list[Node], list[Animation]]:
    """Nodes and animations of the glTF file `reader` (a gltf.GltfReader) has open.
    `attached`: node index → (meshes, cameras, lights) the loader made for it, for every node
    of the scene's hierarchy (the ones the loader walked)."""
    docs = reader.entries("nodes")
    walked = set(attached)
    read = reader.node_values  # the walk's arrays (gltf_nodes.walk), where it made them
    nodes = []
    for i, nd in enumerate(docs):
        name = nd.get("name") if isinstance(nd, dict) else None
        name = name if isinstance(name, str) and name else f"node{i}"
        if i not in walked:
            nodes.append(Node(name))
            continue
        # validated by the loader's walk; the values made once and passed in (a Node's
        # defaults are five arrays made only to be replaced: 50,000 nodes, a quarter second)
        meshes, cameras, lights = attached[i]  # lists the loader made for this node alone
        matrix = None
        if "matrix" in nd:
            matrix = read[i] if i in read else reader.local_matrix(nd, i)
            t, r, s = np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), np.ones(3)
        elif i in read:
            t, r, s = read[i]
        else:
            t = np.asarray(nd.get("translation", [0, 0, 0]), np.float64).reshape(3)
            # kept as written (normalised when used), so the world matrices come out
            # bit-identical to the loader's and a first evaluate uploads nothing
            r = np.asarray(nd.get("rotation", [0, 0, 0, 1]), np.float64).reshape(4)
            s = np.asarray(nd.get("scale", [1, 1, 1]), np.float64).reshape(3)
        nodes.append(Node(name, t, r, s, matrix, None, list(nd.get("children", [])),
                          meshes, cameras, lights, {}))
    for i in walked:
        for c in nodes[i].children:
            nodes[c].parent = i
    animations = []
    # the channels skipped, one warning line per kind for the whole file (a facial rig's
    # dozens of weights channels were a line each)
    skipped = NotDrawn(reader.path.name)
    for a_index, anim in enumerate(reader.entries("animations")):
        reader.context = f"animations[{a_index}]"
        animations.append(_read_animation(reader, a_index, anim, len(nodes), skipped))
    skipped.warn()
    return nodes, animations


def _read_animation(reader, a_index, anim, node_count, skipped: NotDrawn) -> Animation:
    where = f"animations[{a_index}]"
    if not isinstance(anim, dict):
        raise reader.error(f"{where} must be a JSON object")
    samplers_doc = anim.get("samplers", [])
    samplers: dict[int, Sampler] = {}

    def sampler(s_index) -> Sampler:
        if s_index in samplers:
            return samplers[s_index]
        if not isinstance(s_index, int) or not 0 <= s_index < len(samplers_doc):
            raise reader.error(f"{where} has a channel with sampler {s_index!r}, but "
                               f"{len(samplers_doc)} sampler(s)")
        s = samplers_doc[s_index]
        what = f"{where}.samplers[{s_index}]"
        interpolation = s.get("interpolation", "LINEAR")
        if interpolation not in INTERPOLATIONS:
            raise reader.error(f"{what} has interpolation {interpolation!r}; glTF allows "
                               f"{list(INTERPOLATIONS)}")
        times = reader.accessor(s.get("input"), f"{what}.input")
        if times.shape[1:] != (1,):
            raise reader.error(f"{what}.input must be a SCALAR accessor of key times")
        values = reader.accessor(s.get("output"), f"{what}.output")
        try:
            samplers[s_index] = Sampler(times[:, 0], values, interpolation)
        except SceneError as e:
            raise reader.error(f"{what}: {e}") from e
        return samplers[s_index]

    channels = []
    for c_index, ch in enumerate(anim.get("channels", [])):
        target = ch.get("target", {})
        node, path = target.get("node"), target.get("path")
        what = f"{where}.channels[{c_index}]"
        if path == "weights":
            skipped.note(MORPH_WEIGHTS, what)
            continue
        if node is None:  # e.g. KHR_animation_pointer: the target lives in an extension
            skipped.note(NO_TARGET, what)
            continue
        if not isinstance(node, int) or not 0 <= node < node_count:
            raise reader.error(f"{what} targets nodes[{node!r}], but the file has {node_count}")
        if path not in PATHS:
            raise reader.error(f"{what} has target path {path!r}; expected one of "
                               f"{list(PATHS) + ['weights']}")
        try:
            channels.append(Channel(node, path, sampler(ch.get("sampler"))))
        except SceneError as e:
            raise reader.error(f"{what}: {e}") from e
    name = anim.get("name")
    return Animation(name if isinstance(name, str) and name else f"animation{a_index}", channels)
