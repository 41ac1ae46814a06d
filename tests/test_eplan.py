"""EPLAN cable-list import (thesis Fig. 1.34b): the quirks of real exports, malformed rows and
wrong files. Malformed variants are written to tmp; the shipped sample stays valid."""

from __future__ import annotations

from pathlib import Path

import pytest

from ura.systems.cells.eplan import (
    HEADER_ROW2,
    EplanFormatError,
    load_eplan_csv,
    parse_number,
    sample_csv_path,
)

ROW1 = ["ORIGINE", "", "Marking END 1", "DESTINAZIONE", "", "Marking END 2", "Section (mm ²)",
        "", "Color", "", "", "Lenght", ""]
ROWS = [
    ["=FF100+04", "PUL1", "-XC0422.00:PE", "=FF100+80", "PUL1", "-X50:100:b1", "0422.01PE",
     "1,5", "BU", "PE", "PE", "367", ""],
    ["=FF100+03", "PUL1", "-SB0300.00:14", "=FF100+03", "PUL1", "-X50:31.2:b2", "0300.01", "1",
     "WH", "+", "24VDC", "999", "=-167;=-168;=-174;=-2"],
    ["=FF100+03", "PUL1", "-SB0300.00:13", "=FF100+03", "PUL1", "-SB0300.00:23", "12L+", "0,75",
     "RD", "+", "24VDC", "98,5", "=-173"],
]


def _write(tmp_path: Path, rows: list[list[str]], sep: str = "\t", *, bom: bool = True,
           crlf: bool = True, encoding: str = "utf-8", header2: list[str] | None = None,
           name: str = "export.csv") -> Path:
    def cell(c: str) -> str:
        return f'"{c}"' if sep in c else c

    lines = [sep.join(cell(c) for c in r) for r in [ROW1, header2 or list(HEADER_ROW2), *rows]]
    text = ("\r\n" if crlf else "\n").join(lines) + "\r\n"
    data = text.encode(encoding)
    path = tmp_path / name
    path.write_bytes((b"\xef\xbb\xbf" if bom else b"") + data)
    return path


def test_sample_imports_every_row_in_order():
    result = load_eplan_csv(sample_csv_path())
    assert result.rejected == ()
    assert len(result.cables) == 22
    assert [c.index for c in result.cables] == list(range(22))
    first = result.cables[0]
    # Fig. 1.34b first row: -XC0422.00:PE -> -X50:100:b1, 1,5 mm², BU, 367 mm
    assert (first.origin.component, first.origin.pin) == ("-XC0422.00", "PE")
    assert (first.destination.component, first.destination.pin) == ("-X50", "100:b1")
    assert first.origin.page == "=FF100+04" and first.destination.page == "=FF100+80"
    assert first.section_mm2 == pytest.approx(1.5, abs=1e-12)  # decimal comma
    assert first.length_m == pytest.approx(0.367, abs=1e-12)  # mm -> m
    assert first.route == ()  # empty trailing cell
    assert result.cables[1].route == ("=-167", "=-168", "=-174", "=-2")
    assert result.cables[-1].colour == "GNYE"


@pytest.mark.parametrize("sep", ["\t", ";"])
@pytest.mark.parametrize("bom,crlf,encoding", [(True, True, "utf-8"), (False, False, "utf-8"),
                                                (False, True, "cp1252")])
def test_delimiters_and_encodings(tmp_path, sep, bom, crlf, encoding):
    result = load_eplan_csv(_write(tmp_path, ROWS, sep, bom=bom, crlf=crlf, encoding=encoding))
    assert result.delimiter == sep
    assert result.rejected == ()
    assert [c.wire_number for c in result.cables] == ["0422.01PE", "0300.01", "12L+"]
    # the quoted semicolon list survives a semicolon separator
    assert result.cables[1].route == ("=-167", "=-168", "=-174", "=-2")
    assert result.cables[2].length_m == pytest.approx(0.0985, abs=1e-12)
    assert result.cables[2].section_m2 == pytest.approx(0.75e-6, rel=1e-12)


def test_title_lines_above_the_header_are_skipped(tmp_path):
    path = _write(tmp_path, ROWS)
    data = path.read_bytes()[3:]  # without the BOM
    path.write_bytes(b"Lista cavi\tProgetto FF100\r\n\r\n" + data)
    result = load_eplan_csv(path)
    assert [c.line for c in result.cables] == [5, 6, 7]
    assert result.rejected == ()


def test_malformed_rows_are_reported_and_the_rest_imported(tmp_path):
    bad = [
        ROWS[0],
        ROWS[1][:7] + ["1,5,0"] + ROWS[1][8:],  # section not a number
        ROWS[2][:2] + ["-SB0300.00"] + ROWS[2][3:],  # no ':pin'
        ROWS[0][:11] + [""] + ROWS[0][12:],  # empty length
        ROWS[0][:8] + ["XX"] + ROWS[0][9:],  # unknown colour
        ROWS[0][:11] + ["-5"] + ROWS[0][12:],  # negative length
        ROWS[0] + ["", "stray"],  # a value beyond the last column
        [""] * 13,  # a blank row: skipped, not an error
        ROWS[2],
    ]
    result = load_eplan_csv(_write(tmp_path, bad))
    assert [c.wire_number for c in result.cables] == ["0422.01PE", "12L+"]
    assert [c.line for c in result.cables] == [3, 11]
    # the CSV row position (rejected rows counted, the blank row not a row): a rejected row
    # leaves a gap, it does not shift the production order of the rows after it
    assert [c.index for c in result.cables] == [0, 7]
    got = [(e.line, e.column, e.column_name) for e in result.rejected]
    assert got == [(4, 8, "Sezione"), (5, 3, "ORIGINE Componente:pin"), (6, 12, "L filo (mm)"),
                   (7, 9, "Colore"), (8, 12, "L filo (mm)"), (9, 15, "")]
    assert "line 4, column 8 (Sezione)" in result.report()
    assert "1,5,0" in str(result.rejected[0])


def test_wrong_files_raise_one_error_naming_file_and_what(tmp_path):
    header = list(HEADER_ROW2)
    header[11] = "Lunghezza"
    path = _write(tmp_path, ROWS, header2=header, name="nolen.csv")
    with pytest.raises(EplanFormatError, match=r"nolen\.csv.*L filo \(mm\)"):
        load_eplan_csv(path)
    other = tmp_path / "inventory.csv"
    other.write_text("part;qty\nbolt;4\n", encoding="utf-8")
    with pytest.raises(EplanFormatError, match=r"inventory\.csv.*ORIGINE"):
        load_eplan_csv(other)
    with pytest.raises(EplanFormatError, match=r"missing\.csv.*cannot read"):
        load_eplan_csv(tmp_path / "missing.csv")
    empty = tmp_path / "empty.csv"
    empty.write_bytes(b"\xef\xbb\xbf\r\n")
    with pytest.raises(EplanFormatError, match="fewer than the two header rows"):
        load_eplan_csv(empty)


def test_a_stray_quote_in_a_tab_file_stays_in_its_cell(tmp_path):
    """Tab exports are read without quoting: a lone '"' opening a cell (a typo) neither
    swallows the rows after it nor shifts their columns."""
    rows = [ROWS[0], ROWS[1][:12] + ['"=-167'], ROWS[2], ROWS[0][:6] + ["X9"] + ROWS[0][7:]]
    result = load_eplan_csv(_write(tmp_path, rows))
    assert [c.wire_number for c in result.cables] == ["0422.01PE", "0300.01", "12L+", "X9"]
    assert result.cables[1].route == ('"=-167',) and result.rejected == ()


def test_a_thousands_dot_is_refused_with_its_line_and_column(tmp_path):
    rows = [ROWS[0], ROWS[1][:11] + ["1.012"] + ROWS[1][12:], ROWS[2]]
    result = load_eplan_csv(_write(tmp_path, rows))
    assert [(e.line, e.column, e.column_name) for e in result.rejected] == [
        (4, 12, "L filo (mm)")]
    assert "ambiguous" in result.rejected[0].message
    assert [c.index for c in result.cables] == [0, 2]


def test_parse_number():
    assert parse_number("1,5") == pytest.approx(1.5, abs=1e-15)
    assert parse_number(" 2.25 ") == pytest.approx(2.25, abs=1e-15)
    # a decimal point that cannot be a thousands dot is fine
    assert parse_number("0.012") == pytest.approx(0.012, abs=1e-15)
    assert parse_number("1.0125") == pytest.approx(1.0125, abs=1e-15)
    for text in ("", "1,5,0", "abc", "1e3", "1 000", "1.012", "999.500"):
        with pytest.raises(ValueError):
            parse_number(text)
