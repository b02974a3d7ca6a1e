"""The truss solve handed to OpenSees: the same model (truss elements, pinned floor nodes, the two load cases) as an
OpenSees Python script an engineer can run and extend, and the agreement of its results with :mod:`.truss`.

:func:`opensees_script` writes the model of :func:`~warp_lattice.analysis.truss.truss_model` with every number
exact (``repr`` of each float); :func:`cross_check` runs that same script's ``solve`` in this process (openseespy,
the ``opensees`` extra) and compares node displacements and member forces with
:func:`~warp_lattice.analysis.truss.solve_pin_jointed`, as maxima of the error over the largest value.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from warp_lattice.analysis.truss import solve_pin_jointed, truss_model
from warp_lattice.lattice import Lattice

SCRIPT = '''"""OpenSees model of a warp_lattice truss: {title}.

{nodes} nodes, {elements} pin-ended truss elements (E = {E:g} Pa, A = {A:g} m^2), the nodes of the floor pinned;
load cases {cases} (N).
Run it (pip install openseespy): python {name}. It prints each case's largest displacement and writes results.json
beside itself (per case: displacements (N, 3) m and axial forces (E,) N, + tension).

To model the struts as frames (bending at rigid joints), build the model with 6 degrees of freedom per node
(ops.model("basic", "-ndm", 3, "-ndf", 6), ops.fix(k, 1, 1, 1, 1, 1, 1) at a pinned node), define a geometric
transformation per element direction (ops.geomTransf("Linear", tag, *vecxz)) and replace each truss element by
ops.element("elasticBeamColumn", k, i, j, A, E, G, J, Iy, Iz, tag) with the tube's section properties.
"""

import json
import os

E, A = {E!r}, {A!r}
NODES = {node_list}
"""(x, y, z) in metres; node k of OpenSees is NODES[k - 1]."""
FIXED = {fixed}
"""Indices into NODES of the pinned nodes."""
ELEMENTS = {element_list}
"""(i, j) indices into NODES; element k of OpenSees is ELEMENTS[k - 1]."""
LOADS = {loads}
"""Case name -> (node index, Fx, Fy, Fz) in newtons."""


def opensees():
    """openseespy; where the system lacks BLAS/LAPACK, the copies its Linux wheel ships are loaded first."""
    try:
        import openseespy.opensees as ops
    except Exception:
        import ctypes
        import glob
        import importlib.util

        spec = importlib.util.find_spec("openseespylinux")
        if spec is None:
            raise
        lib = os.path.join(os.path.dirname(spec.origin), "lib")
        for name in ("libquadmath", "libgfortran", "libgomp", "libblas", "liblapack"):
            for path in sorted(glob.glob(os.path.join(lib, name + ".so*"))):
                ctypes.CDLL(path, mode=ctypes.RTLD_GLOBAL)
        import openseespy.opensees as ops
    return ops


def build(ops, case):
    """The truss and the loads of ``case`` in a fresh OpenSees domain."""
    ops.wipe()
    ops.model("basic", "-ndm", 3, "-ndf", 3)
    for k, (x, y, z) in enumerate(NODES, 1):
        ops.node(k, x, y, z)
    for i in FIXED:
        ops.fix(i + 1, 1, 1, 1)
    ops.uniaxialMaterial("Elastic", 1, E)
    for k, (i, j) in enumerate(ELEMENTS, 1):
        ops.element("Truss", k, i + 1, j + 1, A, 1)
    ops.timeSeries("Linear", 1)
    ops.pattern("Plain", 1, 1)
    for i, fx, fy, fz in LOADS[case]:
        ops.load(i + 1, fx, fy, fz)


def solve(case, ops=None):
    """(displacements [(ux, uy, uz)] per node, axial forces per element) of ``case``, a linear static analysis."""
    ops = ops or opensees()
    build(ops, case)
    ops.system("UmfPack")
    ops.numberer("RCM")
    ops.constraints("Plain")
    ops.integrator("LoadControl", 1.0)
    ops.algorithm("Linear")
    ops.analysis("Static")
    if ops.analyze(1) != 0:
        raise RuntimeError(f"OpenSees could not solve {{case!r}} (a mechanism: the stiffness matrix is singular)")
    disp = [ops.nodeDisp(k) for k in range(1, len(NODES) + 1)]
    forces = [ops.eleResponse(k, "axialForce")[0] for k in range(1, len(ELEMENTS) + 1)]
    return disp, forces


if __name__ == "__main__":
    ops = opensees()
    results = {{}}
    for case in LOADS:
        disp, forces = solve(case, ops)
        largest = max((ux * ux + uy * uy + uz * uz) ** 0.5 for ux, uy, uz in disp)
        print(f"{{case}}: largest displacement {{largest:.6g}} m, largest |axial force| "
              f"{{max(abs(f) for f in forces):.6g}} N")
        results[case] = {{"displacements": disp, "axial_forces": forces}}
    with open(os.path.join(os.path.dirname(os.path.abspath(__file__)), "results.json"), "w") as fh:
        json.dump(results, fh)
'''


def _rows(a: np.ndarray) -> str:
    return json.dumps(np.asarray(a).tolist())


def opensees_script(model: dict, title: str = "", name: str = "model.py") -> str:
    """The OpenSees Python script of a :func:`truss_model` (zero-length bars, which carry nothing, left out)."""
    keep = model["lengths_m"] > 0
    edges = model["edges"]
    loads = {}
    for case, f in model["loads"].items():
        nonzero = np.flatnonzero(np.any(f != 0, axis=1))
        loads[case] = [[int(i), *map(float, f[i])] for i in nonzero]
    return SCRIPT.format(title=title or "a lattice", nodes=len(model["positions_m"]), elements=int(keep.sum()),
                         E=model["E_pa"], A=model["area_m2"], cases=", ".join(loads), name=name,
                         node_list=_rows(model["positions_m"]), fixed=json.dumps(
                             np.flatnonzero(model["fixed"][:, 0]).tolist()),
                         element_list=_rows(edges[keep]), loads=json.dumps(loads))


def write_opensees(folder: str | Path, lattice: Lattice, title: str = "", **truss) -> Path:
    """``folder/model.py``: the OpenSees script of ``lattice``'s truss (``truss``: :func:`truss_model`'s options)."""
    from warp_lattice.files import atomic_write_text

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "model.py"
    atomic_write_text(path, opensees_script(truss_model(lattice, **truss), title, path.name))
    return path


def _load_script(text: str) -> dict:
    namespace: dict = {"__name__": "warp_lattice_opensees_model"}
    exec(compile(text, "<opensees model>", "exec"), namespace)  # the script written above, nothing from outside
    return namespace


def opensees_available() -> bool:
    """Whether openseespy imports here (its wheel's own BLAS/LAPACK loaded where the system has none)."""
    try:
        _load_script(opensees_script(truss_model(Lattice(np.zeros((1, 3)), np.zeros((0, 2)))), "probe"))["opensees"]()
    except Exception:
        return False
    return True


def relative_error(ours: np.ndarray, theirs: np.ndarray) -> float:
    """max |ours - theirs| over max |ours| (0 where both are all zero)."""
    ours, theirs = np.asarray(ours, dtype=np.float64), np.asarray(theirs, dtype=np.float64)
    scale = float(np.abs(ours).max()) if ours.size else 0.0
    err = float(np.abs(ours - theirs).max()) if ours.size else 0.0
    return err / scale if scale > 0 else err


def cross_check(lattice: Lattice, title: str = "", **truss) -> dict:
    """Solve ``lattice``'s truss here and in OpenSees (the script of :func:`opensees_script`): per load case the
    relative error of the displacements and of the member forces, or ``mechanism: true`` where ours finds one."""
    model = truss_model(lattice, **truss)
    ours = solve_pin_jointed(model["positions_m"], model["edges"], model["fixed"], model["loads"], ea=model["ea_n"])
    out: dict = {"nodes": lattice.n_nodes, "struts": lattice.n_edges, "mechanism": bool(ours["mechanism"])}
    script = _load_script(opensees_script(model, title))
    ops = script["opensees"]()
    if ours["mechanism"]:  # OpenSees should fail to solve it too
        try:
            script["solve"](next(iter(model["loads"])), ops)
            out["opensees_mechanism"] = False
        except RuntimeError:
            out["opensees_mechanism"] = True
        ops.wipe()
        return out
    keep = model["lengths_m"] > 0
    for case in model["loads"]:
        disp, forces = script["solve"](case, ops)
        theirs_f = np.zeros(len(keep))
        theirs_f[keep] = forces
        mine = ours[case]
        out[case] = {"displacement_rel_error": relative_error(mine["displacements"], disp),
                     "force_rel_error": relative_error(mine["axial_forces"], theirs_f),
                     "max_displacement_m": float(np.linalg.norm(mine["displacements"], axis=1).max()),
                     "max_abs_force_n": float(np.abs(mine["axial_forces"]).max())}
    ops.wipe()
    return out
