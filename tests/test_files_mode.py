"""Atomically written outputs get the mode a plain open() would give them, not mkstemp's 0600."""

import os
import stat

from warp_lattice.files import atomic_write_text


def test_atomic_write_respects_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        atomic_write_text(tmp_path / "r.json", "{}")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "r.json").stat().st_mode) == 0o644
