"""Every kernel module compiles for CUDA (sm_90 PTX, NVRTC), also on a machine without a GPU.

CI has no GPU: this catches CUDA code generation errors (types, intrinsics, grouped hash-grid
queries, int64/float64 arithmetic) that the CPU device does not see. Skipped where Warp has no NVRTC.
"""

import pytest
import warp as wp
from warp_lattice.kernels import boundary, forces, gravity, integrate, invariants, reduce, reorder, springs, struts

MODULES = (boundary, forces, gravity, integrate, invariants, reduce, reorder, springs, struts)


@pytest.mark.parametrize("module", MODULES, ids=[m.__name__.rsplit(".", 1)[-1] for m in MODULES])
def test_kernels_compile_for_cuda(module, tmp_path):
    try:
        paths = wp.compile_aot_module(module, device=None, arch=90, module_dir=str(tmp_path), use_ptx=True)
    except RuntimeError as exc:
        if "nvrtc" in str(exc).lower() or "not available" in str(exc).lower():
            pytest.skip(f"no CUDA compiler here: {exc}")
        raise
    ptx = [p for p in map(str, paths) if p.endswith(".ptx")]
    assert ptx and all(open(p).read().count(".entry") >= 1 for p in ptx)
