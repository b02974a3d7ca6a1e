"""A scene: an envelope and parameters, from a TOML file; the registry of built-in scenes."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

from warp_lattice.errors import ParamError
from warp_lattice.scene.envelope import Envelope, load_envelope, primitive_envelope
from warp_lattice.scene.fields import _suggest
from warp_lattice.scene.params import Params, params_from_dict
from warp_lattice.scene.toml_input import load_toml

MESH_SUFFIXES = (".stl", ".obj", ".ply", ".off", ".glb", ".gltf", ".3mf", ".dae", ".3dm")
"""File suffixes taken for a mesh given where a scene was expected (a one-line error says where it goes)."""


def scenes_dir() -> Path:
    """The folder of the built-in scenes (``scenes/`` of the source tree or the installed package)."""
    here = Path(__file__).resolve().parent.parent / "scenes"
    if here.is_dir():
        return here
    from importlib.resources import files

    return Path(str(files("warp_lattice.scenes")))


def builtin_scenes() -> dict[str, Path]:
    """Name -> TOML path of every built-in scene."""
    return {p.stem: p for p in sorted(scenes_dir().glob("*.toml"))}


@dataclass(frozen=True)
class Scene:
    """What to fill and how: a name, validated parameters, and where the TOML came from."""

    name: str
    params: Params
    path: Path | None = None
    description: str = ""

    def replace(self, **sections) -> Scene:
        """A copy with parameters overridden: ``scene.replace(simulation={"nodes": 64})``."""
        return Scene(self.name, self.params.replace(**sections), self.path, self.description)

    @functools.cached_property
    def envelope(self) -> Envelope:
        """The validated envelope (loaded once)."""
        e = self.params.envelope
        if e.mesh:
            base = self.path.parent if self.path else Path.cwd()
            return load_envelope(base / e.mesh, up_axis=e.up_axis, repair=e.repair)
        return primitive_envelope(e.primitive, e.size)


def load_scene(name_or_path: str | Path) -> Scene:
    """A built-in scene by name, or a scene TOML file by path."""
    text = str(name_or_path)
    builtins = builtin_scenes()
    if text in builtins:
        path = builtins[text]
    else:
        path = Path(text)
        if path.suffix.lower() != ".toml" and not path.exists():
            raise ParamError(
                f"unknown scene {text!r}{_suggest(text, builtins)}; built-in scenes: {', '.join(builtins)}"
            )
        if path.suffix.lower() in MESH_SUFFIXES:
            raise ParamError(f"{text!r} is a mesh, not a scene: name it in a scene file's [envelope] as "
                             f"mesh = {path.name!r}")
    data = load_toml(path)
    params = params_from_dict(data)
    return Scene(str(data.get("name", path.stem)), params, path.resolve(), str(data.get("description", "")))
