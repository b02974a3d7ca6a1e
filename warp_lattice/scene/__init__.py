"""Stage 1, the scene: parameters from TOML, the envelope and its checks, the scale of a run.

``load_scene(name or path)`` and ``Scene`` are the stage's entry points (``registry``); ``params`` holds the frozen
parameter dataclasses, ``envelope`` the closed mesh, ``validate`` (with ``mesh_checks``, ``selfintersect`` and
``memory``) every check made before a kernel runs, ``scale`` the rule that turns relative parameters into units.
"""

from warp_lattice.scene.registry import Scene, builtin_scenes, load_scene

__all__ = ["Scene", "builtin_scenes", "load_scene"]
