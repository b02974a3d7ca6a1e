"""Regenerate the mesh files of the built-in scenes: ``python scenes/make_meshes.py``."""

from pathlib import Path

from warp_lattice.envelope import primitive_mesh

HERE = Path(__file__).resolve().parent / "meshes"

if __name__ == "__main__":
    HERE.mkdir(exist_ok=True)
    primitive_mesh("tetrahedron", 1000.0).export(HERE / "tetrahedron.obj")
    primitive_mesh("torus", 1000.0).export(HERE / "torus.stl")
    primitive_mesh("dumbbell", 1000.0).export(HERE / "dumbbell.obj")
