"""Rigid and TRS transforms and unit quaternions (x, y, z, w), shared by the glTF reader, its
animations and the exporter, and the built-in scenes' placements."""

from __future__ import annotations

import math

import numpy as np


def quat_matrix(q) -> np.ndarray:
    """3×3 rotation of the unit quaternion (x, y, z, w)."""
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def matrix_quat(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of a 3×3 rotation matrix (Shepperd's method)."""
    m = np.asarray(r, np.float64)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0:
        s = 2.0 * math.sqrt(trace + 1.0)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s]
    q = np.asarray(q)
    return q / np.linalg.norm(q)


def slerp(a, b, u: float) -> np.ndarray:
    """Spherical linear interpolation of unit quaternions along the shorter arc (glTF C.3)."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    d = float(np.dot(a, b))
    if d < 0.0:  # q and −q are the same rotation: take the shorter way round
        b, d = -b, -d
    if d > 0.9995:  # nearly parallel: sin θ → 0, linear is exact to ~1e-7
        q = a + u * (b - a)
        return q / np.linalg.norm(q)
    theta = math.acos(min(d, 1.0))
    s = math.sin(theta)
    return (math.sin((1.0 - u) * theta) * a + math.sin(u * theta) * b) / s


def trs_matrix(translation, rotation, scale) -> np.ndarray:
    """T · R · S as the glTF loader composes it."""
    q = np.asarray(rotation, np.float64)
    m = np.eye(4)
    m[:3, :3] = quat_matrix(q / np.linalg.norm(q)) * np.asarray(scale, np.float64)
    m[:3, 3] = translation
    return m


def decompose(matrix) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(translation, rotation, scale) of an affine matrix (shear is dropped)."""
    m = np.asarray(matrix, np.float64)
    scale = np.linalg.norm(m[:3, :3], axis=0)
    r = m[:3, :3] / np.where(scale > 1e-30, scale, 1.0)
    if np.linalg.det(r) < 0:  # a mirror: put the sign into the scale
        scale[0], r[:, 0] = -scale[0], -r[:, 0]
    u, _, vt = np.linalg.svd(r)  # nearest rotation, in case of shear
    return m[:3, 3].copy(), matrix_quat(u @ vt), scale


def rigid(m: np.ndarray) -> np.ndarray:
    """`m` with scale (and shear) removed: a proper rotation and the same translation, the pose
    of a camera or light on that node (cameras and lights must not be scaled, but files do it
    anyway): the rotation that keeps the node's −Z axis exactly (where a light shines, as
    KHR_lights_punctual lights inherit their node's transform and "emit light in the direction
    of the local -z axis", scale counting "for its effect on the inherited node orientation";
    and where a camera looks) and its +Y as near as it can (Gram–Schmidt). Without shear that
    is the nearest rotation; with a mirror (det < 0) X flips: a rigid pose cannot mirror an
    image. (The polar decomposition's nearest rotation, used before, turned the axis away from
    −Z wherever the matrix shears, a non-uniformly scaled parent over a rotated child: a spot
    under a parent scaled (1, 4, 1) shone 31° from its transformed −Z; and for mirrors its
    nearest proper rotation flipped whichever axis its SVD listed last: up to 180° away.)"""
    m = np.asarray(m, np.float64)
    out = np.eye(4)
    out[:3, 3] = m[:3, 3]
    u, _, vt = np.linalg.svd(m[:3, :3])
    out[:3, :3] = polar = u @ vt
    z, y = m[:3, 2], m[:3, 1]
    z_length = float(np.linalg.norm(z))
    if z_length > 1e-12 and np.isfinite(z_length):
        z = z / z_length
        if np.linalg.det(polar) > 0 and np.allclose(polar[:, 2], z, rtol=0, atol=1e-12):
            return out  # no mirror, and no shear turns −Z: the nearest rotation (as it was)
        y = y - float(np.dot(y, z)) * z
        y_length = float(np.linalg.norm(y))
        if y_length > 1e-9 * float(np.linalg.norm(m[:3, 1])):
            y = y / y_length
            out[:3, :3] = np.column_stack([np.cross(y, z), y, z])
            return out
    # degenerate (a zero-scale axis): some proper rotation near it, the polar decomposition's
    if np.linalg.det(polar) < 0:
        u[:, -1] *= -1
    out[:3, :3] = u @ vt
    return out


def lost_rotation(m: np.ndarray) -> bool:
    """Whether `m`'s 3×3 part has a zero scale on some axis (legal glTF, used to hide things):
    its columns then no longer say where the node points, and rigid() would pick a rotation."""
    singular = np.linalg.svd(np.asarray(m, np.float64)[:3, :3], compute_uv=False)
    return not singular[-1] > 1e-12 * max(singular[0], 1e-300)


def posed(world: np.ndarray, rotation) -> np.ndarray:
    """The rigid pose of a camera or light on a node of world matrix `world`: rigid(world),
    except where a zero scale has lost the rotation; then `rotation()`, the 3×3 product of the
    node's and its ancestors' rotations alone (the camera or light is a point: scale does not
    shrink it, and the node's rotations still say where it looks)."""
    pose = rigid(world)
    if lost_rotation(world):
        pose[:3, :3] = rotation()
    return pose


def placement(x: float, y: float, z: float, yaw_degrees: float = 0.0) -> np.ndarray:
    """World-from-object matrix: rotate about +Y by `yaw_degrees`, then translate."""
    a = math.radians(yaw_degrees)
    m = np.eye(4)
    m[:3, :3] = [[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]]
    m[:3, 3] = (x, y, z)
    return m
