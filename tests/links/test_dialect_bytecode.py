"""The generated dialect's compiled file is written even under PYTHONDONTWRITEBYTECODE (links/mavlink_dialect.py)."""
from __future__ import annotations

import importlib.util
import os
import shutil
import struct
import subprocess
import sys

from links import mavlink_dialect


def test_the_generated_module_gets_a_valid_cache_file(tmp_path):
    src = tmp_path / "dialect_copy.py"
    shutil.copy(mavlink_dialect.generated_path(), src)
    cached = tmp_path / "__pycache__" / importlib.util.cache_from_source(str(src)).rsplit("/", 1)[-1]
    assert not cached.exists()
    mavlink_dialect._write_bytecode(src)
    data = cached.read_bytes()
    # importlib's timestamp cache file: magic, flags 0, the source's mtime and size (PEP 552)
    assert data[:4] == importlib.util.MAGIC_NUMBER
    flags, mtime, size = struct.unpack("<III", data[4:16])
    st = src.stat()
    assert (flags, mtime, size) == (0, int(st.st_mtime) & 0xFFFFFFFF, st.st_size & 0xFFFFFFFF)
    before = cached.stat().st_mtime_ns
    mavlink_dialect._write_bytecode(src)          # up to date: not rewritten
    assert cached.stat().st_mtime_ns == before


def test_a_fresh_process_imports_the_dialect_from_its_cache_file():
    probe = ("import sys\n"
             "from links.mavlink_dialect import dialect\n"
             "m = dialect()\n"
             "print(m.__spec__.cached, sys.dont_write_bytecode)")
    r = subprocess.run([sys.executable, "-B", "-c", probe], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    cached, dont_write = r.stdout.split()
    assert dont_write == "True"
    assert os.path.exists(cached)
