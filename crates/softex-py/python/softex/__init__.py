"""softex: soft objects (blobby implicit surfaces) whose solid textures follow their keys.

A scene file describes keys — points and segments, each with a radius, a strength and its own
texture space ``<f,h,c>`` — whose fields sum to a smooth surface (Wyvill et al., "Solid
Texturing of Soft Objects", 1987). This package reads scene files and gives their fields,
meshes and images as numpy arrays, with the numbers, files and messages of the ``softex``
command line::

    import softex, numpy as np

    scene = softex.load("examples/droplets.toml")
    field, grad, fhc = scene.eval(np.zeros((1, 3)))     # (N,), (N, 3), (N, 3) float64
    mesh = scene.mesh()                                 # vertices, normals, fhc, faces
    mesh.save("droplets.glb")
    img = scene.render(size=(640, 480))                 # np.asarray(img): (H, W, 4) uint8
    img.save("droplets.png")

The work runs in Rust without the GIL (threads render in parallel), and Ctrl-C stops a long
mesh, render or animation within a second, leaving no partial file. ``softex.farm`` (with
dask and distributed installed) renders an animation's frames on a Dask cluster. docs/python.md
in the repository is a tour.
"""

from ._errors import SceneError

SceneError.__module__ = __name__
from ._softex import (
    Image,
    Mesh,
    Scene,
    __version__,
    default_animation,
    default_scene,
    load,
    loads,
    schema,
)

__all__ = [
    "Image",
    "Mesh",
    "Scene",
    "SceneError",
    "__version__",
    "default_animation",
    "default_scene",
    "load",
    "loads",
    "schema",
]
