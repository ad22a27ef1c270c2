"""probskin.readers.csvfile: the one bounded reader of every CSV table probskin reads."""

import numpy as np
import pytest

from probskin.readers import csvfile
from probskin.readers.csvfile import MAX_FIELD_CHARS, MAX_LINE_CHARS, TableError, read_table
from probskin.storage.tables import read_csv, write_csv


def _write(tmp_path, text: str, name: str = "t.csv", encoding: str = "utf-8"):
    path = tmp_path / name
    path.write_bytes(text.encode(encoding))
    return path


def test_round_trip_of_write_csv_with_numbers_gaps_and_text(tmp_path):
    columns = {"frame": np.arange(1, 4), "time": np.array([0.0, 0.01, 0.02]), "flexion": np.array([1.5, np.nan, -2.25]),
               "status": np.array(["ok", "gap, filled", 'say "no"'], dtype=object)}
    write_csv(tmp_path / "a.csv", columns)
    back = read_csv(tmp_path / "a.csv")
    np.testing.assert_array_equal(back["frame"], [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(back["flexion"], [1.5, np.nan, -2.25])
    assert back["status"].dtype == object and back["status"].tolist() == ["ok", "gap, filled", 'say "no"']
    assert not back["time"].flags.writeable and not back["status"].flags.writeable


def test_a_column_that_turns_out_to_be_text_keeps_every_field_as_written(tmp_path, monkeypatch):
    # 'cycle' is "1", "01", ... for longer than a chunk, then "mean": the earlier fields are read
    # again from their lines, as written (not "1.0")
    monkeypatch.setattr(csvfile, "_CHUNK_ROWS", 7)
    labels = [str(k) if k % 3 else f"0{k}" for k in range(1, 20)] + ["mean"]
    path = _write(tmp_path, "cycle,value\n" + "".join(f"{c},{k}\n" for k, c in enumerate(labels)))
    table = read_table(path)
    assert table.columns["cycle"].tolist() == labels
    np.testing.assert_array_equal(table.columns["value"], np.arange(20.0))
    assert table.lines.tolist() == list(range(2, 22))


def test_lines_of_rows_after_blank_lines_and_quoted_line_breaks(tmp_path):
    path = _write(tmp_path, 'a,b\n\n1,"two\nlines"\n\n3,x\n')
    table = read_table(path)
    assert table.lines.tolist() == [3, 6] and table.columns["b"].tolist() == ["two\nlines", "x"]
    # a form feed inside a field is no line break in CSV (str.splitlines would break there)
    path = _write(tmp_path, "a,b\n1,x\x0cy\n2,z\n")
    assert read_table(path).columns["b"].tolist() == ["x\x0cy", "z"]


def test_short_rows_are_padded_and_long_ones_cut_unless_complete(tmp_path):
    path = _write(tmp_path, "a,b,c\n1,2\n4,5,6,7\n")
    table = read_table(path)
    np.testing.assert_array_equal(table.columns["c"], [np.nan, 6.0])
    with pytest.raises(TableError, match=r"^Expected every row of .*t\.csv to have the header's fields .* got a row cut "
                                         r"short at line 2; correct the file\.$") as err:
        read_table(path, complete=True)
    assert err.value.problem == "t.csv cut short (a row with missing fields or no final line end)"
    with pytest.raises(TableError, match="cut short at line 2"):
        read_table(_write(tmp_path, "a,b\n1,2"), complete=True)  # no final line end


def test_numbers_named_by_line_and_column(tmp_path):
    path = _write(tmp_path, "cycle,start_s\n1,0.5\n2,abc\n")
    with pytest.raises(TableError, match=r"^Expected a number in column start_s of .*t\.csv, got 'abc' at line 3; "
                                         r"sample again\.$") as err:
        read_table(path, advice="sample again", numbers=("start_s",))
    assert err.value.problem == "t.csv with 'abc' in its column start_s (line 3), which holds numbers"
    assert read_table(path).columns["start_s"].tolist() == ["0.5", "abc"]  # not declared numbers: text


@pytest.mark.parametrize("value", ["inf", "-Infinity", "nan", "1e999"])
def test_a_value_that_is_not_a_finite_number_is_refused(tmp_path, value):
    path = _write(tmp_path, f"t\n0.1\n{value}\n")
    with pytest.raises(TableError, match=rf"^Expected a finite number \(or an empty field for none\) in column t of "
                                         rf".*, got '{value}' at line 3; correct the file\.$"):
        read_table(path)


def test_bounds_before_anything_of_their_size_is_made(tmp_path):
    path = _write(tmp_path, "a\n" + "x" * (MAX_LINE_CHARS + 1) + "\n")
    with pytest.raises(TableError, match=rf"lines of at most {MAX_LINE_CHARS} characters .*, got {MAX_LINE_CHARS + 1} "
                                         r"characters on line 2"):
        read_table(path)
    path = _write(tmp_path, "a,b\n1," + "y" * (MAX_FIELD_CHARS + 1) + "\n")
    with pytest.raises(TableError, match=rf"fields of at most {MAX_FIELD_CHARS} characters .*, got one of "
                                         rf"{MAX_FIELD_CHARS + 1} characters at line 2, column 2"):
        read_table(path)
    path = _write(tmp_path, "a\n" + "1\n" * 50)
    with pytest.raises(TableError, match=r"^Expected at most 10 rows \(one per frame\) in .*, got more \(line 12 is row "
                                         r"11\); correct the file\.$"):
        read_table(path, max_rows=10, rows_why=" (one per frame)")
    with pytest.raises(TableError, match=r"^Expected a table of at most 10 bytes at .*, got 102 bytes; correct the file"):
        read_table(path, "a table", max_bytes=10)
    assert read_table(path, max_rows=50).n_rows == 50


def test_a_csv_error_is_one_sentence(tmp_path):
    path = _write(tmp_path, 'a\n"' + "z\n" * (70_000) + '"\n')  # one quoted field of 140,000 characters over many lines
    with pytest.raises(TableError, match=r"^Expected a CSV table in .*, got a row the CSV format cannot hold at line 2 "
                                         r"\(field larger than field limit"):
        read_table(path)


def test_encodings(tmp_path):
    path = _write(tmp_path, "side,event\nright,pi\u00e9d\n", encoding="latin-1")
    with pytest.raises(TableError, match=r"^Expected UTF-8 text in .*t\.csv, got the byte 0xe9 at byte offset 19 "
                                         r"\(line 2\), which is not UTF-8; save the file as UTF-8\.$"):
        read_table(path)
    path = _write(tmp_path, "a\n1\n", encoding="utf-16")  # every other byte NUL
    with pytest.raises(TableError, match=r"got a NUL byte at byte offset 3 \(line 1\), so the file is binary or UTF-16"):
        read_table(path)
    path = tmp_path / "nul.csv"
    path.write_bytes(b"a\n1\x002\n")
    with pytest.raises(TableError, match=r"^Expected text in .*nul\.csv, got a NUL byte at byte offset 3 \(line 2\), so "
                                         r"the file is binary or UTF-16; save it as UTF-8\.$"):
        read_table(path)
    path.write_bytes(b"\xef\xbb\xbfa,b\r\n1,2\r\n")  # Excel's UTF-8 with a byte-order mark and CRLF
    assert read_table(path).columns["a"].tolist() == [1.0]


def test_required_columns_and_an_empty_file(tmp_path):
    path = _write(tmp_path, "a,b\n1,2\n")
    with pytest.raises(TableError, match=r"^Expected the columns c, d in .*, got a table without them \(columns a, b\)"):
        read_table(path, required=("a", "c", "d"))
    with pytest.raises(TableError, match=r"^Expected a header line in .*empty\.csv, got an empty file"):
        read_table(_write(tmp_path, "\n\n", "empty.csv"))
    with pytest.raises(TableError, match=r"^Expected a CSV table at .*nowhere\.csv, got no such file"):
        read_table(tmp_path / "nowhere.csv")


def test_one_long_field_does_not_make_its_column_long(tmp_path):
    # a fixed-width string array would take rows × the longest field × 4 bytes (a 16 kB field
    # and 100,000 rows: 6.5 GB); as objects, each distinct label once
    rows = ["x" * MAX_FIELD_CHARS] + ["mean"] * 100_000
    path = _write(tmp_path, "label\n" + "\n".join(rows) + "\n")
    column = read_table(path).columns["label"]
    assert column.dtype == object and column.nbytes == 8 * len(rows)
    assert len({id(v) for v in column[1:]}) == 1
