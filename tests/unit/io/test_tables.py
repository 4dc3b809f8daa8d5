import numpy as np
import pytest

from checkvalve.errors import DatasetError
from checkvalve.io.tables import Column, duplicate_rows, parse_column_mapping, read_table

SCHEMA = (
    Column("opening", "m", positive=True),
    Column("flow_rate", "m^3/s", positive=True),
    Column("temperature", "K", required=False),
    Column("run", required=False, identifier=True),
)


def write(tmp_path, text, name="t.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_units_comments_and_identifiers(tmp_path):
    p = write(
        tmp_path,
        "# a comment\nrun,opening [mm],flow_rate [L/min],temperature [degC]\n\na,0.5,6,40\n# mid\nb,1.0,3,20\n",
    )
    t = read_table(p, SCHEMA)
    np.testing.assert_allclose(t.data["opening"], [5e-4, 1e-3])
    np.testing.assert_allclose(t.data["flow_rate"], [1e-4, 5e-5])
    np.testing.assert_allclose(t.data["temperature"], [313.15, 293.15])
    assert t.ids["run"] == ["a", "b"] and list(t.lines) == [4, 6]


def test_column_mapping(tmp_path):
    p = write(tmp_path, "x [mm],Q [m^3/s]\n1,1e-5\n2,2e-5\n")
    t = read_table(p, SCHEMA, parse_column_mapping("opening=x,flow_rate=Q"))
    np.testing.assert_allclose(t.data["flow_rate"], [1e-5, 2e-5])


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "the file is empty"),
        ("# only comments\n", "the file is empty"),
        ("opening [mm],flow_rate [L/min]\n", "no data rows after the header"),
        (
            "opening [mm],Q [L/min]\n1,2\n",
            r"missing column\(s\) flow_rate \(columns found: opening, Q\); map other names",
        ),
        (
            "opening,flow_rate [L/min]\n1,2\n",
            r"column 'opening' has no unit \(write it as 'opening \[unit\]', e.g. 'opening \[m\]'\)",
        ),
        ("opening [mm],flow_rate [L/min],note\n1,2,x\n", "column 'note' has no unit"),
        ("opening [mm],flow_rate [blorps]\n1,2\n", "column 'flow_rate' has unknown unit"),
        ("opening [kg],flow_rate [L/min]\n1,2\n", "column 'opening' is in 'kg', which is not convertible to 'm'"),
        ("opening [mm],flow_rate [L/min]\n1,abc\n", "line 2, column 'flow_rate': 'abc' is not a number"),
        ("opening [mm],flow_rate [L/min]\n1,nan\n", "line 2, column 'flow_rate': nan is not finite"),
        ("opening [mm],flow_rate [L/min]\n1,inf\n", "line 2, column 'flow_rate': inf is not finite"),
        ("opening [mm],flow_rate [L/min]\n0,2\n", "line 2, column 'opening': 0 must be positive"),
        ("opening [mm],flow_rate [L/min]\n1,-2\n", "line 2, column 'flow_rate': -2 must be positive"),
        ("opening [mm],flow_rate [L/min]\n1,2,3\n", "line 2: 3 cells, the header has 2"),
        ("opening [mm],opening [m],flow_rate [L/min]\n1,2,3\n", r"duplicate column\(s\) opening"),
    ],
)
def test_bad_tables_are_one_line_errors_naming_file_column_and_line(tmp_path, text, message):
    p = write(tmp_path, text)
    with pytest.raises(DatasetError, match=message) as info:
        read_table(p, SCHEMA)
    assert str(p) in str(info.value) and "\n" not in str(info.value)


def test_drop_invalid_lists_the_rows(tmp_path):
    p = write(tmp_path, "opening [mm],flow_rate [L/min]\n1,2\n0,2\n1,nan\n2,3\n")
    t = read_table(p, SCHEMA, drop_invalid=True)
    assert list(t.lines) == [2, 5] and len(t.dropped) == 2 and "line 3" in t.dropped[0]


def test_bad_mapping_and_missing_file(tmp_path):
    with pytest.raises(DatasetError, match="expected NAME=COLUMN"):
        parse_column_mapping("flow_rate")
    with pytest.raises(DatasetError, match="'speed' is not a column of this table"):
        read_table(write(tmp_path, "a [m]\n1\n"), SCHEMA, {"speed": "a"})
    with pytest.raises(DatasetError, match="no such file"):
        read_table(tmp_path / "none.csv", SCHEMA)


def test_name_unit_in_parentheses_and_german_headers_mapped_without_their_unit(tmp_path):
    p = tmp_path / "de.csv"
    p.write_text("# Prüfstand\nLauf;Öffnung (mm);Durchfluss (L/min)\nA1;0,25;6\nA2;1,5;3,5\n", encoding="latin-1")
    mapping = parse_column_mapping("opening=Öffnung,flow_rate=Durchfluss,run=Lauf")
    t = read_table(p, SCHEMA, mapping)
    np.testing.assert_allclose(t.data["opening"], [2.5e-4, 1.5e-3])
    np.testing.assert_allclose(t.data["flow_rate"], [1e-4, 3.5 / 60_000])
    assert t.ids["run"] == ["A1", "A2"] and list(t.lines) == [3, 4] and t.units["opening"] == "mm"
    # a mapping written with the unit names the same column
    assert read_table(p, SCHEMA, {**mapping, "opening": "Öffnung (mm)"}).data["opening"][0] == 2.5e-4


def test_decimal_comma_errors_keep_line_and_column(tmp_path):
    p = write(tmp_path, "opening [mm];flow_rate [L/min]\n1,5;2\n1,5;x\n")
    with pytest.raises(DatasetError, match=r"line 3, column 'flow_rate': 'x' is not a number$"):
        read_table(p, SCHEMA)


def test_identifiers_are_kept_as_written(tmp_path):
    t = read_table(write(tmp_path, "run,opening [mm],flow_rate [L/min]\n007,1,2\n010,1,3\n"), SCHEMA)
    assert t.ids["run"] == ["007", "010"]


def test_first_error_in_file_order_and_sheet_rejected_for_text(tmp_path):
    p = write(tmp_path, "opening [mm],flow_rate [L/min]\n1,2\n0,2\n1,abc\n")
    with pytest.raises(DatasetError, match=r"line 3, column 'opening': 0 must be positive \(use --drop-invalid"):
        read_table(p, SCHEMA)
    with pytest.raises(DatasetError, match=r"line 4, column 'flow_rate': 'abc' is not a number$"):
        read_table(p, SCHEMA, drop_invalid=True)  # a cell that is not a number is never dropped
    with pytest.raises(DatasetError, match="--sheet 'Bench' applies to .xlsx and .ods workbooks"):
        read_table(p, SCHEMA, sheet="Bench")


BENCH_SHEET = {"run": ["a", "b", "c"], "opening [mm]": [0.5, 1.0, 1.0], "flow_rate (L/min)": [6.0, 3.0, 1.5]}


def workbook(tmp_path, suffix, sheets, startrow=0):
    import pandas as pd

    p = tmp_path / f"bench{suffix}"
    with pd.ExcelWriter(p, engine={".xlsx": "openpyxl", ".ods": "odf"}[suffix]) as w:
        for name, frame in sheets.items():
            pd.DataFrame(frame).to_excel(w, sheet_name=name, index=False, startrow=startrow)
    return p


@pytest.mark.parametrize("suffix", [".xlsx", ".ods"])
def test_workbook_first_sheet_with_the_columns_and_sheet_selection(tmp_path, suffix):
    notes = {"remark": ["calibrated 2026-01-12"]}
    other = {"opening [mm]": [2.0, 3.0], "flow_rate [L/min]": [1.0, 1.0]}
    p = workbook(tmp_path, suffix, {"Notes": notes, "Bench": BENCH_SHEET, "Other": other}, startrow=2)
    t = read_table(p, SCHEMA)  # "Notes" has no bench columns: the first sheet that has them
    assert t.sheet == "Bench" and t.ids["run"] == ["a", "b", "c"]
    np.testing.assert_allclose(t.data["opening"], [5e-4, 1e-3, 1e-3])
    np.testing.assert_allclose(t.data["flow_rate"], [1e-4, 5e-5, 2.5e-5])
    assert list(t.lines) == [4, 5, 6]  # spreadsheet rows: two empty rows, the header in row 3
    assert t.where(5) == "sheet 'Bench', row 5"
    chosen = read_table(p, SCHEMA, sheet="Other")
    assert chosen.sheet == "Other" and chosen.data["opening"][0] == 2e-3
    with pytest.raises(DatasetError, match=r"no sheet 'Bnch' \(sheets: 'Notes', 'Bench', 'Other'\)$"):
        read_table(p, SCHEMA, sheet="Bnch")
    with pytest.raises(DatasetError, match=r"sheet 'Notes': missing column\(s\) opening, flow_rate"):
        read_table(p, SCHEMA, sheet="Notes")


@pytest.mark.parametrize("suffix", [".xlsx", ".ods"])
def test_workbook_errors_name_sheet_row_and_column(tmp_path, suffix):
    bad = {**BENCH_SHEET, "flow_rate (L/min)": [6.0, "n/a", 1.5]}
    p = workbook(tmp_path, suffix, {"Bench": bad})
    with pytest.raises(DatasetError) as info:
        read_table(p, SCHEMA)
    assert str(info.value) == f"{p}: sheet 'Bench', row 3, column 'flow_rate': 'n/a' is not a number"
    p = workbook(tmp_path, suffix, {"Bench": {**BENCH_SHEET, "opening [mm]": [0.5, 0.0, 1.0]}})
    t = read_table(p, SCHEMA, drop_invalid=True)
    assert list(t.lines) == [2, 4] and t.dropped == ("sheet 'Bench', row 3, column 'opening': 0 must be positive",)


def test_workbook_without_the_columns_anywhere_and_broken_workbooks(tmp_path):
    p = workbook(tmp_path, ".xlsx", {"A": {"x [m]": [1.0]}, "B": {"opening [mm]": [1.0]}})
    with pytest.raises(
        DatasetError, match=r"no sheet has the column\(s\) opening, flow_rate \(sheet 'A': x; sheet 'B'"
    ):
        read_table(p, SCHEMA)
    fake = write(tmp_path, "opening [mm],flow_rate [L/min]\n1,2\n", name="fake.xlsx")
    with pytest.raises(DatasetError, match=r"fake.xlsx: cannot be read as a .xlsx workbook"):
        read_table(fake, SCHEMA)
    with pytest.raises(DatasetError, match="none.ods: no such file"):
        read_table(tmp_path / "none.ods", SCHEMA)


def test_duplicate_rows_name_the_repeat_and_the_first(tmp_path):
    p = write(tmp_path, "opening [mm],flow_rate [L/min]\n1,2\n1,3\n# c\n1,2\n2,3\n1,3\n1,2\n")
    t = read_table(p, SCHEMA)
    assert duplicate_rows(t, ("opening", "flow_rate")) == [(5, 2), (7, 3), (8, 2)]
    assert duplicate_rows(t, ("opening", "flow_rate", "temperature")[:1]) == [(3, 2), (5, 2), (7, 2), (8, 2)]
