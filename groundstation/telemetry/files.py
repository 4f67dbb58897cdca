"""Run output files that survive a crash (issue 13).

:class:`RecordFile` appends whole records (a tlog record, a CSV row): each goes into this process's buffer in
one piece, and the buffer goes to the file whole, so the file always ends on a record boundary.  The buffer is
handed to the operating system at least every ``flush_interval_s`` of wall time (checked at each record and by
:meth:`RecordFile.flush_if_due`) and whenever it holds ``flush_bytes``: a SIGKILL loses at most that much, and
no ``fsync`` is paid per record (data handed to the kernel outlives the process).

:func:`write_atomic` replaces a whole file at once (a temporary file in the same folder, then ``os.replace``):
a reader sees the old file or the new one, never half of one.
"""
from __future__ import annotations

import os
import secrets
import time
from pathlib import Path

FLUSH_INTERVAL_S = 0.05   # issue 13 asks for at least every 100 ms
FLUSH_BYTES = 1 << 16


class RecordFile:
    """An append-only file of whole records: ``append(record_bytes)``, ``flush()``, ``close()``."""

    def __init__(self, path: str | os.PathLike, *, flush_interval_s: float = FLUSH_INTERVAL_S,
                 flush_bytes: int = FLUSH_BYTES) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.flush_interval_s = float(flush_interval_s)
        self.flush_bytes = int(flush_bytes)
        self._fd: int | None = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
        self._buf = bytearray()
        self._last_flush = time.monotonic()

    def append(self, record: bytes) -> None:
        """One record, in one piece."""
        self._buf += record
        if len(self._buf) >= self.flush_bytes:
            self.flush()
        else:
            self.flush_if_due()

    def flush_if_due(self) -> None:
        """Hand the buffer to the OS if it has waited ``flush_interval_s`` or more."""
        if self._buf and time.monotonic() - self._last_flush >= self.flush_interval_s:
            self.flush()

    def flush(self) -> None:
        """Write the whole buffer (whole records) to the file."""
        done = 0
        try:
            # every view released explicitly before the buffer shrinks: a view kept alive by anything else
            # (a debugger, a profiler walking gc.get_objects()) would make the resize raise BufferError
            with memoryview(self._buf) as view:
                while done < len(view):
                    with view[done:] as rest:
                        done += os.write(self._fd, rest)
        finally:
            del self._buf[:done]
        self._last_flush = time.monotonic()

    @property
    def closed(self) -> bool:
        return self._fd is None

    def close(self) -> None:
        if self._fd is not None:
            try:
                self.flush()
            finally:
                os.close(self._fd)
                self._fd = None


def write_atomic(path: str | os.PathLike, text: str) -> Path:
    """Replace ``path`` with ``text`` (UTF-8) at once: a temporary file in the same folder, then rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)   # the umask applies, as for any file
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return path
