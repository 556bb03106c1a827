"""Atomic file writing: the file's mode follows the umask of the moment (none is read at import)."""

import os
import stat

from rig.core import write_bytes_atomic


def test_an_atomic_file_has_the_mode_open_would_give_it_under_the_current_umask(tmp_path):
    old = os.umask(0o027)
    try:
        path = write_bytes_atomic(tmp_path / "a.txt", b"x")
        assert stat.S_IMODE(path.stat().st_mode) == 0o640
        os.umask(0o002)
        path = write_bytes_atomic(tmp_path / "b.txt", b"x")
        assert stat.S_IMODE(path.stat().st_mode) == 0o664
        assert os.umask(0o002) == 0o002  # writing left the umask as it was
    finally:
        os.umask(old)
