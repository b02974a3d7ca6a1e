"""Regenerate the mesh files of the built-in scenes: ``python scenes/make_meshes.py``.

The gallery's solids with booleans (the L-prism, the box with a cavity, the arch) are built with manifold3d
(``pip install manifold3d``), which gives watertight, consistently wound results; it is needed only here.
"""

from pathlib import Path

import numpy as np
import trimesh

from warp_lattice.scene.envelope import primitive_mesh

HERE = Path(__file__).resolve().parent / "meshes"


def _manifold_box(lo, hi):
    import manifold3d

    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return manifold3d.Manifold.cube(tuple(hi - lo)).translate(tuple(lo))


def _to_trimesh(solid) -> trimesh.Trimesh:
    m = solid.to_mesh()
    mesh = trimesh.Trimesh(np.asarray(m.vert_properties)[:, :3], np.asarray(m.tri_verts), process=True)
    mesh.apply_translation(-mesh.bounds.mean(axis=0))
    return mesh


def gallery() -> dict[str, trimesh.Trimesh]:
    """The gallery's envelopes, each about 1000 units across, Z up."""
    capsule = trimesh.creation.capsule(height=600.0, radius=200.0, count=[32, 32])
    ellipsoid = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    ellipsoid.apply_scale((500.0, 350.0, 250.0))
    lprism = _manifold_box((0, 0, 0), (1000, 400, 400)) + _manifold_box((0, 0, 400), (400, 400, 1000))
    cavity = _manifold_box((-500, -500, -500), (500, 500, 500)) - _manifold_box((-200, -200, -200), (200, 200, 200))
    arch = _manifold_box((0, 0, 0), (1000, 400, 600)) - _manifold_box((300, -1, -1), (700, 401, 300))
    slab = trimesh.creation.box(extents=(1000.0, 1000.0, 100.0))
    cone = trimesh.creation.cone(radius=500.0, height=1000.0, sections=64)
    cone.apply_translation((0, 0, -500.0))
    out = {"capsule": capsule, "ellipsoid": ellipsoid, "lprism": _to_trimesh(lprism), "cavity": _to_trimesh(cavity),
           "arch": _to_trimesh(arch), "slab": slab, "cone": cone}
    for mesh in out.values():
        assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    return out


if __name__ == "__main__":
    HERE.mkdir(exist_ok=True)
    primitive_mesh("tetrahedron", 1000.0).export(HERE / "tetrahedron.obj")
    primitive_mesh("torus", 1000.0).export(HERE / "torus.stl")
    primitive_mesh("dumbbell", 1000.0).export(HERE / "dumbbell.obj")
    for name, mesh in gallery().items():
        mesh.export(HERE / f"{name}.obj")
