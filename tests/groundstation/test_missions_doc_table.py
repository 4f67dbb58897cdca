"""docs/missions.md's "Shipped missions" table names each mission's law parameters by hand; every parameter it
gives with a number must be what that mission's file says, so the table cannot drift from the files (it had:
turn_fast's k read 2.5 after the mission went to 3.0)."""
from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "missions.md"
MISSIONS = ROOT / "missions"

# How the table writes a phase key: a symbol of the thesis, a word, or the key in backquotes.
SYMBOLS = {"k": "k", "k1": "k1", "k2": "k2", "β": "beta", "ω": "omega", "|Ω|": "omega", "\\|Ω\\|": "omega",
           "α": "alpha", "P̄x": "px", "Π̄": "pi", "heading": "heading"}
NUMBER = r"(−?-?\d+(?:\.\d+)?)"
PAIR = re.compile(r"(`[a-z_0-9]+`|\\\|Ω\\\||\|Ω\||P̄x|Π̄|[A-Za-zβωα][a-z0-9]*)\s+" + NUMBER + r"(?![\d.])")


def table_rows() -> list[tuple[list[str], str]]:
    """(mission names, law-and-parameters cell) of each row of the Shipped missions table."""
    text = DOC.read_text()
    section = text.split("## Shipped missions", 1)[1].split("\n## ", 1)[0]
    rows = []
    for line in section.splitlines():
        if not line.startswith("| `"):
            continue
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]]
        rows.append((re.findall(r"`([a-z_0-9]+)`", cells[0]), cells[-1]))
    return rows


def stated_parameters(cell: str) -> list[tuple[str, float]]:
    """The (phase key, number) pairs a cell states."""
    out = []
    for sym, num in PAIR.findall(cell):
        key = sym.strip("`") if sym.startswith("`") else SYMBOLS.get(sym)
        if key is not None:
            out.append((key, float(num.replace("−", "-"))))
    return out


def phase_values(name: str) -> list[dict]:
    """Every [[phase]] table of a mission, with its [phase.real] overrides as a table of their own."""
    doc = tomllib.loads((MISSIONS / f"{name}.toml").read_text())
    out = []
    for ph in doc.get("phase", []):
        out.append(ph)
        if isinstance(ph.get("real"), dict):
            out.append(ph["real"])
    return out


ROWS = table_rows()


def test_the_table_is_found_and_states_parameters():
    assert len(ROWS) >= 10
    assert sum(len(stated_parameters(cell)) for _, cell in ROWS) >= 20


@pytest.mark.parametrize("names,cell", ROWS, ids=[",".join(n) for n, _ in ROWS])
def test_each_stated_parameter_is_the_missions(names, cell):
    missions = [n for n in names if (MISSIONS / f"{n}.toml").exists()]
    assert missions, f"no mission file for {names}"
    tables = [ph for n in missions for ph in phase_values(n)]
    for key, value in stated_parameters(cell):
        found = [ph[key] for ph in tables if isinstance(ph.get(key), (int, float))]
        if not found:
            continue        # a word of the prose that is not a key of these missions
        assert any(abs(v - value) <= 1e-9 + 0.005 * abs(v) for v in found), (
            f"docs/missions.md says {key} {value} for {names}; the files say {found}")


def test_the_checker_catches_a_wrong_number():
    """The check itself can fail: the turn_fast row with a k the file does not have."""
    cell = "our fast heading law, k 2.5 1/s, ω 3 rad/s"
    pairs = dict(stated_parameters(cell))
    k = next(ph["k"] for ph in phase_values("turn_fast") if "k" in ph)
    assert pairs == {"k": 2.5, "omega": 3.0} and abs(k - 2.5) > 0.1
