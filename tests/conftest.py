import math
import os

import numpy as np
import pytest

os.environ.setdefault("XDG_RUNTIME_DIR", "/tmp")


def pytest_addoption(parser):
    parser.addoption("--regenerate-goldens", action="store_true",
                     help="rewrite tests/goldens/*.png from the current renderer")


@pytest.fixture(scope="session")
def gpu():
    from wgpu_il.device import get_gpu

    return get_gpu()


def plane_mesh(half=10.0, y=0.0, name="plane"):
    from wgpu_il import Mesh

    p = [[-half, y, -half], [half, y, -half], [half, y, half], [-half, y, half]]
    return Mesh(name, positions=p, indices=[[0, 2, 1], [0, 3, 2]])  # counter-clockwise from +Y


def box_mesh(lo, hi, name="box", material=0):
    """Closed axis-aligned box with outward-facing (counter-clockwise) triangles."""
    from wgpu_il import Mesh

    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    c = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    tris = [t for a, b, cc, d in quads for t in ((a, b, cc), (a, cc, d))]
    return Mesh(name, positions=c, indices=tris, material=material)


@pytest.fixture
def spot_over_plane():
    """A spot light 2 m above a large plane of albedo 0.5, looked at from straight above."""
    from wgpu_il import Camera, Material, Scene, SpotLight

    light = SpotLight(position=[0, 2, 0], direction=[0, -1, 0], intensity=10.0,
                      color=[1.0, 0.8, 0.6], inner_cone_angle=math.radians(20),
                      outer_cone_angle=math.radians(40))
    camera = Camera.look_at((0, 4, 0.001), (0, 0, 0), up=(0, 0, -1), yfov_degrees=60)
    return Scene([plane_mesh()], [Material("grey", [0.5, 0.5, 0.5, 1])], [camera], [light], name="plane")
