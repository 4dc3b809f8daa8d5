import numpy as np
import pytest

from checkvalve.errors import DatasetError
from checkvalve.io.delimited import read_delimited, read_delimited_text, split_header


def write(tmp_path, content, name="t.csv"):
    p = tmp_path / name
    if isinstance(content, bytes):
        p.write_bytes(content)
    else:
        p.write_text(content, encoding="utf-8")
    return p


@pytest.mark.parametrize(
    ("delimiter", "decimal"), [(",", "."), (";", ","), (";", "."), ("\t", ","), ("\t", ".")], ids=repr
)
def test_each_delimiter_and_decimal_separator(tmp_path, delimiter, decimal):
    rows = [["run", "opening [mm]", "flow_rate [L/min]"], ["a", "0.25", "1.5e-1"], ["b", "1", "-2.75"]]
    text = "\n".join(delimiter.join(c.replace(".", decimal) for c in row) for row in rows) + "\n"
    t = read_delimited_text(write(tmp_path, text))
    assert (t.delimiter, t.decimal) == (delimiter, decimal)
    assert list(t.frame.columns) == rows[0]
    assert t.frame["opening [mm]"].dtype == np.float64 and t.frame["flow_rate [L/min]"].dtype == np.float64
    np.testing.assert_array_equal(t.frame["opening [mm]"], [0.25, 1.0])
    np.testing.assert_array_equal(t.frame["flow_rate [L/min]"], [0.15, -2.75])
    assert list(t.frame["run"]) == ["a", "b"]


def test_a_decimal_comma_after_integer_only_first_lines(tmp_path):
    text = "x [m];y [m]\n" + "1;2\n" * 60 + "3;4,5\n"
    t = read_delimited_text(write(tmp_path, text))
    assert t.decimal == "," and t.frame["y [m]"].iloc[-1] == 4.5


def test_bom_latin1_and_utf8(tmp_path):
    bom = read_delimited(write(tmp_path, b"\xef\xbb\xbfopening [mm],Q [L/min]\n1,2\n"))
    assert list(bom.columns) == ["opening [mm]", "Q [L/min]"]  # no BOM in the first name
    latin = write(tmp_path, "Öffnung (mm);Durchfluss (L/min)\n0,5;2\n".encode("latin-1"), "latin.csv")
    t = read_delimited_text(latin)
    assert list(t.frame.columns) == ["Öffnung (mm)", "Durchfluss (L/min)"] and t.encoding == "cp1252"
    assert t.frame["Öffnung (mm)"].iloc[0] == 0.5
    utf8 = read_delimited_text(write(tmp_path, "Öffnung (mm);x [m]\n1;2\n", "utf8.csv"))
    assert list(utf8.frame.columns)[0] == "Öffnung (mm)" and utf8.encoding == "utf-8"


def test_comments_blank_lines_and_line_numbers(tmp_path):
    text = "# exported by the rig\n\nrun,x [m]\na,1\n  # a note\n\n\t\nb,2\n# end\n"
    t = read_delimited_text(write(tmp_path, text))
    assert t.header_line == 3 and list(t.lines) == [4, 8] and list(t.frame["x [m]"]) == [1.0, 2.0]


def test_windows_line_ends_and_spaces_around_cells(tmp_path):
    t = read_delimited(write(tmp_path, "run , x [m]\r\n a ,1\r\nb, 2 \r\n"))
    assert list(t.columns) == ["run", "x [m]"] and list(t["run"]) == ["a", "b"] and list(t["x [m]"]) == [1.0, 2.0]


def test_non_numeric_columns_stay_strings_as_written(tmp_path):
    p = write(tmp_path, "run,flag,x [m]\n007,True,1\n010,false,nan\n")
    frame = read_delimited(p)
    assert list(frame["flag"]) == ["True", "false"]  # not booleans
    assert list(frame["x [m]"]) == ["1", "nan"]  # pandas does not read nan as a number here: left to the caller
    kept = read_delimited_text(p, text=lambda cell: cell == "run").frame
    assert list(kept["run"]) == ["007", "010"]


@pytest.mark.parametrize(
    ("cell", "expected"),
    [
        ("opening [mm]", ("opening", "mm")),
        ("Öffnung (mm)", ("Öffnung", "mm")),
        ("run", ("run", None)),
        ("flow_rate [L/min]", ("flow_rate", "L/min")),
        ("  flow (total) [ L/min ] ", ("flow (total)", "L/min")),
        ("x []", ("x", "")),
    ],
)
def test_split_header(cell, expected):
    assert split_header(cell) == expected


@pytest.mark.parametrize("cell", ["", "[mm]", "a [mm", "a ] b"])
def test_split_header_rejects_what_it_cannot_read(cell):
    with pytest.raises(ValueError, match="cannot read the header cell"):
        split_header(cell)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("", "the file is empty (no header and no data)"),
        ("# only a comment\n\n", "the file is empty"),
        ("a [m],b [m]\n1,2,3\n", "line 2: 3 cells, the header has 2"),
        ("a [m],b [m]\n1,2\n3\n", "line 3: 1 cells, the header has 2"),
        ("a [m],b [m]\n" + "1,2\n" * 80 + "1,2,3\n", "line 82: 3 cells, the header has 2"),  # beyond the sample
        ("a [m],b [m]\n" + "1,2\n" * 80 + "1\n", "line 82: 1 cells, the header has 2"),
        ("a [m],a [m]\n1,2\n", "line 1: duplicate column(s) 'a [m]'"),
        (b"a,b\n1,\x002\n", "not a text file (binary byte 0x00 at offset 6); expected CSV/TXT"),
        (b"PK\x03\x04\x14\x00\x06\x00", "not a text file (binary byte 0x03"),
    ],
)
def test_errors_are_one_line_naming_the_file_and_what_was_expected(tmp_path, content, message):
    p = write(tmp_path, content)
    with pytest.raises(DatasetError) as info:
        read_delimited(p)
    text = str(info.value)
    assert text.startswith(f"{p}: ") and message in text and "\n" not in text


def test_the_error_names_what_the_file_is(tmp_path):
    with pytest.raises(DatasetError, match="the flow-bench file is empty"):
        read_delimited(write(tmp_path, ""), what="flow-bench file")


def test_missing_file_directory_and_unreadable_file(tmp_path, monkeypatch):
    with pytest.raises(DatasetError, match="none.csv: no such file"):
        read_delimited(tmp_path / "none.csv")
    with pytest.raises(DatasetError, match=r"is a directory, expected a file \(CSV/TXT\)"):
        read_delimited(tmp_path)
    p = write(tmp_path, "a [m]\n1\n")

    def refuse(self):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(type(p), "read_bytes", refuse)  # as for a file without read permission (also as root)
    with pytest.raises(DatasetError, match=r"t.csv: cannot be read \(Permission denied\)$"):
        read_delimited(p)


def test_a_large_file_is_read_by_the_c_engine(tmp_path):
    n = 200_000
    p = tmp_path / "big.csv"
    p.write_text("run;x [m];y [m]\n" + "".join(f"r{i};{i},5;{i}\n" for i in range(n)))
    t = read_delimited_text(p)
    assert len(t.frame) == n and t.frame["x [m]"].iloc[-1] == n - 0.5 and t.lines[-1] == n + 1
