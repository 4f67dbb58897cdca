"""User-facing errors: one line, a non-zero exit code, no traceback (see ``groundstation.cli``)."""
from __future__ import annotations


def one_line(text: str) -> str:
    """``text`` with control characters escaped (a key or value the user gave may hold a newline): an error
    message stays one line."""
    return text if text.isprintable() else "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


class UserError(Exception):
    """A mistake in what the user gave us (mission file, URL, option).  ``exit_code`` 2 for bad input,
    1 for a resource that cannot be opened (a link, an adapter).  The message is kept to one line
    (:func:`one_line`), whatever text of the user's it quotes."""

    def __init__(self, message: str, exit_code: int = 2) -> None:
        super().__init__(one_line(str(message)))
        self.exit_code = exit_code


class MissionError(UserError):
    """A mission file is malformed: ``file: field: reason``."""

    def __init__(self, path, field: str | None, reason: str) -> None:
        where = f"{path}: {field}: " if field else f"{path}: "
        super().__init__(where + reason, exit_code=2)
        self.path, self.field, self.reason = path, field, reason
