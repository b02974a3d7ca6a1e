"""Write a solid's triangle mesh: binary STL, OBJ and glTF binary through trimesh, 3MF as its core XML in a zip.

Every file goes through the atomic writer (:func:`~warp_lattice.files.atomic_write`): a failed write leaves
the previous file as it was.
"""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import numpy as np

from warp_lattice.files import atomic_write_bytes

SUFFIXES = (".stl", ".obj", ".glb", ".3mf")

_CONTENT_TYPES = """<?xml version="1.0" encoding="UTF-8"?>
<Types xmlns="http://schemas.openxmlformats.org/package/2006/content-types">
<Default Extension="rels" ContentType="application/vnd.openxmlformats-package.relationships+xml"/>
<Default Extension="model" ContentType="application/vnd.ms-package.3dmanufacturing-3dmodel+xml"/>
</Types>
"""
_RELS = """<?xml version="1.0" encoding="UTF-8"?>
<Relationships xmlns="http://schemas.openxmlformats.org/package/2006/relationships">
<Relationship Target="/3D/3dmodel.model" Id="rel0" Type="http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"/>
</Relationships>
"""
THREEMF_UNITS = {1e-6: "micron", 1e-3: "millimeter", 1e-2: "centimeter", 1.0: "meter", 0.0254: "inch",
                 0.3048: "foot"}
"""The 3MF model units for metres per scene unit (others are written in millimetres, scaled)."""


def threemf_bytes(vertices: np.ndarray, faces: np.ndarray, meters_per_unit: float = 0.001) -> bytes:
    """A 3MF package (3MF core specification 1.x): one object, one mesh, one build item."""
    unit = next((name for m, name in THREEMF_UNITS.items() if abs(m - meters_per_unit) <= 1e-12 * m), None)
    scale = 1.0
    if unit is None:
        unit, scale = "millimeter", meters_per_unit * 1000.0
    v = np.asarray(vertices, dtype=np.float64) * scale
    buf = io.StringIO()
    buf.write('<?xml version="1.0" encoding="UTF-8"?>\n'
              f'<model unit="{unit}" xml:lang="en-US" '
              'xmlns="http://schemas.microsoft.com/3dmanufacturing/core/2015/02">\n'
              '<resources>\n<object id="1" type="model" name="lattice">\n<mesh>\n<vertices>\n')
    np.savetxt(buf, v, fmt='<vertex x="%.9g" y="%.9g" z="%.9g"/>')
    buf.write("</vertices>\n<triangles>\n")
    np.savetxt(buf, np.asarray(faces, dtype=np.int64), fmt='<triangle v1="%d" v2="%d" v3="%d"/>')
    buf.write('</triangles>\n</mesh>\n</object>\n</resources>\n<build>\n<item objectid="1"/>\n</build>\n</model>\n')
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("[Content_Types].xml", _CONTENT_TYPES)
        z.writestr("_rels/.rels", _RELS)
        z.writestr("3D/3dmodel.model", buf.getvalue())
    return out.getvalue()


def mesh_bytes(vertices: np.ndarray, faces: np.ndarray, suffix: str, meters_per_unit: float = 0.001) -> bytes:
    """The file's bytes for ``suffix`` (one of :data:`SUFFIXES`)."""
    suffix = suffix.lower()
    if suffix == ".3mf":
        return threemf_bytes(vertices, faces, meters_per_unit)
    import trimesh

    mesh = trimesh.Trimesh(vertices, faces, process=False)
    data = mesh.export(file_type=suffix[1:])
    return data.encode("utf-8") if isinstance(data, str) else bytes(data)


def write_mesh(path: str | Path, vertices: np.ndarray, faces: np.ndarray, meters_per_unit: float = 0.001) -> Path:
    """Write the mesh to ``path`` (format by suffix), atomically."""
    path = Path(path)
    atomic_write_bytes(path, mesh_bytes(vertices, faces, path.suffix, meters_per_unit))
    return path
