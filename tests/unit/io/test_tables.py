import numpy as np
import pytest

from checkvalve.errors import DatasetError
from checkvalve.io.tables import Column, parse_column_mapping, read_table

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
