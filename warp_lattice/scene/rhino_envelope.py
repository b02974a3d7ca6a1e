"""An envelope from a Rhino .3dm: its closed meshes (mesh objects, and the render meshes saved with breps and
extrusions), through rhino3dm (the ``rhino`` extra)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from warp_lattice.errors import EnvelopeError


def _mesh_arrays(mesh) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3), triangles (F, 3)) of a rhino3dm Mesh, quads split in two."""
    v = np.array([[p.X, p.Y, p.Z] for p in (mesh.Vertices[i] for i in range(len(mesh.Vertices)))], dtype=np.float64)
    quads = np.array([tuple(mesh.Faces[i]) for i in range(len(mesh.Faces))], dtype=np.int64).reshape(-1, 4)
    tri = quads[:, :3]
    split = quads[:, 2] != quads[:, 3]
    return v.reshape(-1, 3), np.concatenate([tri, quads[split][:, [0, 2, 3]]])


def _meshes(geometry, rhino) -> list:
    """The meshes an object holds: itself, or the render meshes saved with a brep's faces or an extrusion."""
    if isinstance(geometry, rhino.Mesh):
        return [geometry]
    found = []
    if isinstance(geometry, rhino.Brep):
        for i in range(len(geometry.Faces)):
            m = geometry.Faces[i].GetMesh(rhino.MeshType.Any)
            if m is not None:
                found.append(m)
        if found:
            joined = rhino.Mesh()
            for m in found:
                joined.Append(m)
            joined.Vertices.CombineIdentical(True, True)
            return [joined]
    if isinstance(geometry, rhino.Extrusion):
        m = geometry.GetMesh(rhino.MeshType.Any)
        if m is not None:
            return [m]
    return []


def read_3dm_mesh(path: str | Path) -> trimesh.Trimesh:
    """Every closed mesh of the .3dm as one trimesh (several closed meshes: several shells); one EnvelopeError line
    when the file cannot be read or holds no closed mesh."""
    try:
        import rhino3dm
    except ImportError:
        raise EnvelopeError(f"envelope mesh {str(path)!r} is a Rhino file: reading it needs rhino3dm (pip install -e "
                            "'.[rhino]')") from None
    model = rhino3dm.File3dm.Read(str(path))
    if model is None:
        raise EnvelopeError(f"envelope mesh {str(path)!r} cannot be read as a Rhino .3dm file")
    vertices, faces, open_meshes, others = [], [], 0, 0
    for obj in model.Objects:
        meshes = _meshes(obj.Geometry, rhino3dm)
        others += not meshes
        for mesh in meshes:
            if not mesh.IsClosed:
                open_meshes += 1
                continue
            v, f = _mesh_arrays(mesh)
            faces.append(f + sum(len(x) for x in vertices))
            vertices.append(v)
    if not faces:
        what = f"{open_meshes} open mesh{'es' * (open_meshes != 1)}" if open_meshes else "no mesh"
        raise EnvelopeError(f"envelope mesh {str(path)!r} holds no closed mesh ({what}, {others} other "
                            f"object{'s' * (others != 1)}): save a closed mesh of the volume (Rhino: Mesh, then check "
                            "it is closed)")
    return trimesh.Trimesh(np.concatenate(vertices), np.concatenate(faces), process=False)
