"""A progress bar over a batch of runs on stderr (rich, as the single-mission bar of runs/driver.py), only on
a terminal: ``advance(result)`` after each run, ``stop()`` at the end."""
from __future__ import annotations

import sys


class RunsBar:
    def __init__(self, label: str, total: int) -> None:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, \
            TimeRemainingColumn

        self.prog = Progress(TextColumn(f"[bold]{label}"), BarColumn(), MofNCompleteColumn(),
                             TextColumn("runs"), TimeElapsedColumn(), TimeRemainingColumn(), transient=True)
        self.failed = 0
        self.prog.start()
        self.task = self.prog.add_task("runs", total=total)

    def advance(self, result: dict | None = None) -> None:
        if result is not None and result.get("verdict") == "error":
            self.failed += 1
        self.prog.advance(self.task)

    def stop(self) -> None:
        self.prog.stop()


def progress_bar(label: str, total: int) -> RunsBar | None:
    """A :class:`RunsBar`, or None when stderr is not a terminal."""
    if not sys.stderr.isatty() or total <= 0:
        return None
    return RunsBar(label, total)
