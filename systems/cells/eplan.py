"""EPLAN cable list import (thesis Sec. 1.5.1, Fig. 1.34b).

EPLAN exports the cabinet's wiring as a spreadsheet (CSV) that the Komax ZETA 640 produces
the cables from, row by row: the row order is the production order. Fig. 1.34b shows the
layout this module reads, a two-row Italian header::

    ORIGINE | | Marking END 1 | DESTINAZIONE | | Marking END 2 | Section (mm ²) | | Color
        | | | Lenght |
    N. Pagina | Zona | Componente:pin | N. Pagina | Zona | Componente:pin | Numero filo |
        Sezione | Colore | Tipo pot. | Nome pot. | L filo (mm) | Traccia collegamenti

then one cable per row, e.g.
``=FF100+03  PUL1  -SB0300.00:14  =FF100+03  PUL1  -X50:31.2:b2  0300.01  1  WH  +  24VDC  999
=-167;=-168;=-174;=-2``.

What real exports carry and this reader accepts: tab- or semicolon-separated cells (sniffed
from the second header row), a UTF-8 byte-order mark or a Windows-1252 file, Windows line
endings, decimal commas (``1,5``), semicolon lists inside "Traccia collegamenti" (quoted
when the separator is itself a semicolon), empty trailing cells and blank lines, and title
lines above the header. The two
groups that share their column names (N. Pagina, Zona, Componente:pin) are told apart by the
first header row (ORIGINE / DESTINAZIONE).

Each valid row becomes a frozen :class:`Cable` (SI: the length in metres; the cross-section
stays in mm², the unit cables are specified in). A malformed row becomes a :class:`RowError`
naming its line (1-based, as an editor shows it) and column, and the other rows are still
imported (:class:`EplanImport.rejected`); :attr:`Cable.index` is the row's position among the
data rows, rejected ones counted, so a rejected row leaves a gap instead of shifting the
production order of the rows after it. Tab-separated files are read without quoting
(``csv.QUOTE_NONE``: a stray ``"`` stays in its cell); a number with a thousands dot
(``1.012``) is rejected as ambiguous. A file that is not such an export (a header row or
a column missing) raises one :class:`EplanFormatError` naming the file and what is missing.
"""

from __future__ import annotations

import csv
import io
import re
from dataclasses import dataclass
from pathlib import Path

# The second header row, in order (Fig. 1.34b). The first three and the next three share
# their names: ORIGINE / DESTINAZIONE in the first row tell them apart.
HEADER_ROW2: tuple[str, ...] = (
    "N. Pagina", "Zona", "Componente:pin", "N. Pagina", "Zona", "Componente:pin",
    "Numero filo", "Sezione", "Colore", "Tipo pot.", "Nome pot.", "L filo (mm)",
    "Traccia collegamenti",
)
# Field of Cable each column fills (origin_* / destination_* by its group).
_ENDPOINT = ("N. Pagina", "Zona", "Componente:pin")
_SINGLE = ("Numero filo", "Sezione", "Colore", "Tipo pot.", "Nome pot.", "L filo (mm)",
           "Traccia collegamenti")
_GROUPS = ("ORIGINE", "DESTINAZIONE")
# Columns that must not be empty in a data row.
_REQUIRED = ("Componente:pin", "Numero filo", "Sezione", "Colore", "L filo (mm)")
# Colour codes of IEC 60757 (single and two-colour, e.g. GNYE); EPLAN writes them so.
IEC_COLOURS = frozenset({"BK", "BN", "RD", "OG", "YE", "GN", "BU", "VT", "GY", "WH", "PK",
                         "GD", "TQ", "SR", "GNYE"})
_NUMBER = re.compile(r"^[+-]?(\d+([.,]\d*)?|[.,]\d+)$")
# "1.012": a thousands dot (1012) or a decimal point (1.012)? Refused, not guessed.
_THOUSANDS_DOT = re.compile(r"^[+-]?[1-9]\d{0,2}\.\d{3}$")


class EplanFormatError(ValueError):
    """The file is not an EPLAN cable list of Fig. 1.34b's layout (names file and what)."""


@dataclass(frozen=True)
class Terminal:
    """One cable end: where it is drawn (page, zone) and what it lands on (component, pin)."""

    page: str  # "N. Pagina", e.g. "=FF100+03"
    zone: str  # "Zona", e.g. "PUL1"
    component: str  # before the first ':' of "Componente:pin", e.g. "-X50"
    pin: str  # after it, e.g. "31.2:b2" (terminal 31.2, level b2)

    @property
    def label(self) -> str:
        return f"{self.component}:{self.pin}"


@dataclass(frozen=True)
class Cable:
    """One cable of the list, in production (= CSV) order."""

    index: int  # the CSV data row's position, 0-based, rejected rows counted (production order)
    line: int  # the file line it came from (1-based)
    origin: Terminal
    destination: Terminal
    wire_number: str  # "Numero filo"
    section_mm2: float  # "Sezione": conductor cross-section [mm²]
    colour: str  # "Colore", IEC 60757 code
    potential_type: str  # "Tipo pot." ("+", "PE", ...)
    potential_name: str  # "Nome pot." ("24VDC", ...)
    length_m: float  # "L filo (mm)" / 1000: cut length [m]
    route: tuple[str, ...]  # "Traccia collegamenti": the ducts / paths it runs through

    @property
    def section_m2(self) -> float:
        """Cross-section [m²]."""
        return self.section_mm2 * 1e-6


@dataclass(frozen=True)
class RowError:
    """Why one data row was rejected."""

    line: int  # 1-based file line
    column: int  # 1-based column (0: the row as a whole)
    column_name: str
    message: str

    def __str__(self) -> str:
        where = f"line {self.line}" + (f", column {self.column} ({self.column_name})"
                                       if self.column else "")
        return f"{where}: {self.message}"


@dataclass(frozen=True)
class EplanImport:
    """The cables of one file, and the rows that were rejected."""

    path: str
    delimiter: str
    cables: tuple[Cable, ...]
    rejected: tuple[RowError, ...]

    def report(self) -> str:
        """A human-readable summary: counts, then one line per rejected row."""
        lines = [f"{self.path}: {len(self.cables)} cables imported, "
                 f"{len(self.rejected)} rows rejected"]
        lines += [f"  {err}" for err in self.rejected]
        return "\n".join(lines)


def _norm(cell: str) -> str:
    return " ".join(cell.replace("\ufeff", "").split()).casefold()


def _decode(data: bytes) -> str:
    """UTF-8 (with or without BOM), else Windows-1252 (EPLAN's default code page)."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        return data.decode("cp1252")


def sniff_delimiter(text: str) -> str:
    """Tab or semicolon: whichever splits the second header line (the one naming
    "Componente:pin"; else the second non-empty line) into more cells."""
    lines = [ln for ln in text.splitlines() if ln.strip()]
    named = [ln for ln in lines if "componente:pin" in ln.casefold()]
    probe = named[0] if named else (lines[:2] or [""])[-1]
    return "\t" if probe.count("\t") >= probe.count(";") and "\t" in probe else ";"


def parse_number(text: str) -> float:
    """``"1,5"`` / ``"1.5"`` -> 1.5; ValueError for anything else (``"1,5,0"``, ``"abc"``)
    and for an ambiguous thousands dot (``"1.012"``: 1012 or 1.012?)."""
    s = text.strip()
    if not _NUMBER.match(s):
        raise ValueError(f"'{text}' is not a number (decimal comma or point)")
    if _THOUSANDS_DOT.match(s):
        raise ValueError(f"'{text}' is ambiguous: a thousands dot ({s.replace('.', '')}) or a "
                         "decimal point? Write it without the dot or with a decimal comma")
    return float(s.replace(",", "."))


def _columns(path: str, row1: list[str], row2: list[str]) -> dict[str, int]:
    """Header -> {field key: 0-based column}; EplanFormatError naming what is missing."""
    top = [_norm(c) for c in row1]
    missing_groups = [g for g in _GROUPS if g.casefold() not in top]
    names = [_norm(c) for c in row2]
    missing = [n for n in dict.fromkeys(HEADER_ROW2) if n.casefold() not in names]
    if missing_groups or missing:
        what = []
        if missing_groups:
            what.append(f"first header row lacks {missing_groups}")
        if missing:
            what.append(f"second header row lacks columns {missing}")
        raise EplanFormatError(
            f"{path}: not an EPLAN cable list (Fig. 1.34b layout): {'; '.join(what)}")
    start = {g: top.index(g.casefold()) for g in _GROUPS}
    cols: dict[str, int] = {}
    for group in _GROUPS:
        others = [s for s in start.values() if s > start[group]]
        end = min(others) if others else len(names)
        for name in _ENDPOINT:
            hits = [k for k in range(start[group], end) if names[k] == name.casefold()]
            if not hits:
                raise EplanFormatError(
                    f"{path}: not an EPLAN cable list: no '{name}' column under {group}")
            cols[f"{group}:{name}"] = hits[0]
    for name in _SINGLE:
        cols[name] = names.index(name.casefold())
    return cols


def _terminal(cells: list[str], cols: dict[str, int], group: str, line: int) -> Terminal:
    k = cols[f"{group}:Componente:pin"]
    ref = cells[k]
    component, sep, pin = ref.partition(":")
    if not sep or not component.strip() or not pin.strip():
        raise _Bad(line, k, f"{group} Componente:pin", f"'{ref}' is not 'component:pin'")
    return Terminal(cells[cols[f"{group}:N. Pagina"]], cells[cols[f"{group}:Zona"]],
                    component.strip(), pin.strip())


class _Bad(Exception):
    def __init__(self, line: int, column0: int, name: str, message: str) -> None:
        super().__init__(message)
        self.error = RowError(line, column0 + 1, name, message)


def _cable(cells: list[str], cols: dict[str, int], index: int, line: int) -> Cable:
    for name in _REQUIRED:
        keys = [f"{g}:{name}" for g in _GROUPS] if name in _ENDPOINT else [name]
        for key in keys:
            if not cells[cols[key]]:
                label = key.replace(":", " ", 1) if name in _ENDPOINT else key
                raise _Bad(line, cols[key], label, "empty")
    origin = _terminal(cells, cols, "ORIGINE", line)
    destination = _terminal(cells, cols, "DESTINAZIONE", line)
    numbers = {}
    for name in ("Sezione", "L filo (mm)"):
        try:
            value = parse_number(cells[cols[name]])
        except ValueError as exc:
            raise _Bad(line, cols[name], name, str(exc)) from None
        if value <= 0:
            raise _Bad(line, cols[name], name, f"must be > 0, got {cells[cols[name]]}")
        numbers[name] = value
    colour = cells[cols["Colore"]].upper()
    if colour not in IEC_COLOURS:
        raise _Bad(line, cols["Colore"], "Colore",
                   f"'{cells[cols['Colore']]}' is not an IEC 60757 code {sorted(IEC_COLOURS)}")
    route = tuple(r.strip() for r in cells[cols["Traccia collegamenti"]].split(";") if r.strip())
    return Cable(index, line, origin, destination, cells[cols["Numero filo"]],
                 numbers["Sezione"], colour, cells[cols["Tipo pot."]], cells[cols["Nome pot."]],
                 numbers["L filo (mm)"] / 1000.0, route)


def parse_eplan_text(text: str, path: str = "<text>") -> EplanImport:
    """Parse an export already decoded to text (see :func:`load_eplan_csv`)."""
    delimiter = sniff_delimiter(text)
    # tab exports need no quoting (no cell holds a tab): a stray quote is a character, it
    # must not open a field that swallows the rest of the file
    quoting = csv.QUOTE_NONE if delimiter == "\t" else csv.QUOTE_MINIMAL
    reader = csv.reader(io.StringIO(text, newline=""), delimiter=delimiter, quoting=quoting)
    rows: list[tuple[int, list[str]]] = []
    last = 0
    for row in reader:
        rows.append((last + 1, [c.strip() for c in row]))
        last = reader.line_num
    content = [(ln, r) for ln, r in rows if any(r)]
    if len(content) < 2:
        raise EplanFormatError(f"{path}: not an EPLAN cable list: fewer than the two header "
                               f"rows (found {len(content)} non-empty rows)")
    # the header starts at the first row naming both groups (a title line may precede it)
    groups = {g.casefold() for g in _GROUPS}
    start = next((i for i, (_, r) in enumerate(content[:-1])
                  if groups <= {_norm(c) for c in r}), 0)
    content = content[start:]
    (_, row1), (_, row2) = content[0], content[1]
    cols = _columns(path, row1, row2)
    width = max(cols.values()) + 1
    cables: list[Cable] = []
    rejected: list[RowError] = []
    for position, (line, row) in enumerate(content[2:]):
        extra = [k for k in range(width, len(row)) if row[k]]
        if extra:
            rejected.append(RowError(line, extra[0] + 1, "", f"value '{row[extra[0]]}' beyond "
                                     f"the last column ({width} columns; a stray separator?)"))
            continue
        cells = row + [""] * (width - len(row))
        try:
            cables.append(_cable(cells, cols, position, line))
        except _Bad as bad:
            rejected.append(bad.error)
    return EplanImport(path, delimiter, tuple(cables), tuple(rejected))


def load_eplan_csv(path: str | Path) -> EplanImport:
    """Read an EPLAN cable-list CSV (Fig. 1.34b). Raises EplanFormatError for a wrong file
    (missing, unreadable, or missing header rows / columns); rejected rows are reported in
    the result, not raised."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise EplanFormatError(f"{p}: cannot read the EPLAN cable list: {exc.strerror}") from None
    return parse_eplan_text(_decode(data), str(p))


def sample_csv_path() -> Path:
    """The shipped sample export (models/cells/eplan_sample.csv)."""
    import ura.models

    return Path(ura.models.__file__).resolve().parent / "cells" / "eplan_sample.csv"


__all__ = ["HEADER_ROW2", "IEC_COLOURS", "Cable", "EplanFormatError", "EplanImport",
           "RowError", "Terminal", "load_eplan_csv", "parse_eplan_text", "parse_number",
           "sample_csv_path", "sniff_delimiter"]
