"""Strict numbers (emtraj.support.parsing), bounded input files (emtraj.support.inputs), memory
estimates
(emtraj.support.memory): the building blocks of the hostile-input guarantees, tested one by one."""

from __future__ import annotations

import json
import os
import tomllib

import pytest

from emtraj.errors import TaskError
from emtraj.support import memory as budget
from emtraj.support.inputs import (
    MAX_NESTING,
    json_depth,
    load_json,
    load_toml,
    read_text,
    toml_depth,
)
from emtraj.support.parsing import check_integer, check_number, parse_float, parse_int


class Refused(Exception):
    pass


# -- numbers -----------------------------------------------------------------------------


@pytest.mark.parametrize("text, value", [("0.5", 0.5), ("-2", -2.0), ("1e-3", 1e-3),
                                         (".25", 0.25), ("+3.", 3.0), (" 7 ", 7.0)])
def test_plain_decimals_are_read(text, value):
    assert parse_float(text, "--x", Refused) == value


@pytest.mark.parametrize("text", ["1_0", "0x10", "inf", "-Infinity", "nan", "", "1,5", "1e",
                                  "--1", "0b1", "1e999", "½", "٣"])
def test_anything_else_is_refused_naming_the_flag(text):
    with pytest.raises(Refused, match="^--x: "):
        parse_float(text, "--x", Refused)


def test_minus_zero_is_zero_and_ranges_name_their_bounds():
    value = parse_float("-0", "--mu", Refused, low=0.0, high=1.0)
    assert value == 0.0 and str(value) == "0.0"
    with pytest.raises(Refused, match=r"--mu: got 1.5, outside the accepted range in \[0, 1\]"):
        parse_float("1.5", "--mu", Refused, low=0.0, high=1.0)
    with pytest.raises(Refused, match=r"in \(0, 10\] Hz"):
        parse_float("0", "--rate", Refused, low=0.0, high=10.0, low_open=True, unit="Hz")


def test_parsed_numbers_huge_integers_booleans_and_nan_are_refused():
    for value in (10**400, True, float("nan"), float("-inf"), "3", None):
        with pytest.raises(Refused, match="^field: "):
            check_number(value, "field", Refused)
    assert check_number(3, "field", Refused) == 3.0


def test_messages_name_the_quantity_and_a_one_sided_range():
    with pytest.raises(Refused, match=r"^bandwidth: got 0.0, expected a bandwidth > 0 Hz$"):
        check_number(0, "bandwidth", Refused, low=0.0, low_open=True, unit="Hz",
                     expected="a bandwidth")
    with pytest.raises(Refused, match=r"^payload: got 'x', expected a mass >= 0 kg$"):
        check_number("x", "payload", Refused, low=0.0, unit="kg", expected="a mass")
    with pytest.raises(Refused, match=r"^got nan, expected a width > 0 rad/s$"):
        check_number(float("nan"), "", Refused, low=0.0, low_open=True, unit="rad/s",
                     expected="a width")  # the error names the field itself
    with pytest.raises(Refused, match=r"got 1.0, expected a fraction in \(0, 1\)$"):
        check_number(1.0, "--x", Refused, low=0.0, high=1.0, low_open=True, high_open=True,
                     expected="a fraction")
    with pytest.raises(Refused, match=r"got 1e\+200, beyond the largest magnitude accepted \("):
        check_number(1e200, "--x", Refused)
    with pytest.raises(Refused, match=r"^--x: got 0.0, expected a number > 0 Hz$"):
        check_number(0, "--x", Refused, low=0.0, low_open=True, unit="Hz")


def test_parsed_integers_are_bounded_without_printing_400_digits():
    assert check_integer(3, "key 'n'", Refused, low=0, high=9) == 3
    for value, got in ((True, "True"), (2.0, "2.0"), (10, "10"),
                       (10**400, "an integer of 401 digits")):
        expected = rf"^key 'n': got {got}, expected an integer in \[0, 9\]$"
        with pytest.raises(Refused, match=expected):
            check_integer(value, "key 'n'", Refused, low=0, high=9)


def test_integers_are_decimal_and_bounded():
    assert parse_int("12", "--segments", Refused, low=1, high=100) == 12
    for text in ("1_2", "0x1", "1.0", "9" * 40, "-"):
        with pytest.raises(Refused, match="--segments: .* is not a whole number"):
            parse_int(text, "--segments", Refused, low=1, high=100)
    with pytest.raises(Refused, match=r"got 1000, expected an integer in \[1, 100\]"):
        parse_int("1000", "--segments", Refused, low=1, high=100)


# -- files -----------------------------------------------------------------------------


def error(path):
    return lambda problem: Refused(f"{path}: {problem}")


def test_a_latin1_byte_is_reported_with_its_offset(tmp_path):
    path = tmp_path / "t.toml"
    path.write_bytes(b"# ok\nname = \"caf\xe9\"\n")
    with pytest.raises(Refused, match=r"byte 0xe9 at offset 16 \(line 2\) is not valid UTF-8"):
        read_text(path, "the table", error(path))


def test_devices_folders_fifos_and_empty_names_are_refused_before_reading(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    for path, message in (("/dev/zero", "not a regular file"), (str(fifo), "not a regular file"),
                          (str(tmp_path), "is a folder"), ("", "an empty file name"),
                          (str(tmp_path / "none"), "cannot read")):
        with pytest.raises(Refused, match=message):
            read_text(path, "the table", error(path))


def test_an_oversized_file_is_refused_by_its_size(tmp_path):
    path = tmp_path / "big.json"
    path.write_text(" " * 2000)
    with pytest.raises(Refused, match="2000 bytes, more than the 1000 bytes"):
        read_text(path, "the file", error(path), max_bytes=1000)


def test_deep_nesting_is_refused_before_the_parser_recurses(tmp_path):
    deep_toml = tmp_path / "deep.toml"
    deep_toml.write_text("x = " + "[" * 100_000 + "]" * 100_000 + "\n")
    with pytest.raises(Refused, match=f"nested {MAX_NESTING + 1} or more levels deep"):
        load_toml(deep_toml, "the table", error(deep_toml))
    deep_json = tmp_path / "deep.json"
    deep_json.write_text('{"a": ' + "[" * 100_000 + "]" * 100_000 + "}")
    with pytest.raises(Refused, match="nested"):
        load_json(deep_json, "the file", error(deep_json))


def test_brackets_in_strings_and_comments_do_not_count_and_depths_agree_with_the_parsers():
    toml_text = (
        "[joints.a]  # [[[[[[\n"
        "s = \"[[[[{{{{\"\nt = '[[[['\nu = \"\"\"\n[[[[\n\"\"\"\n"
        "v = [[1, 2], [3, [4]]]\nw = {a = {b = [1]}}\n[[list]]\nx = 1\n"
    )
    tomllib.loads(toml_text)  # valid TOML
    assert toml_depth(toml_text)[0] == 3
    json_text = json.dumps({"a": ["[[[", {"b": [1, "\\\"]]"]}]})
    assert json_depth(json_text)[0] == 4


# -- memory -----------------------------------------------------------------------------


def test_sample_estimate_refuses_a_billion_seconds_and_says_how_much(monkeypatch):
    monkeypatch.setenv("EMTRAJ_MEMORY_LIMIT", str(2 * 1024**3))
    budget.check_samples(2.0, 1e5, 6, "--rate 1e5")  # 200 001 samples: fine
    with pytest.raises(TaskError, match=r"--rate 200: 1e\+09 s sampled at 200 Hz is "
                       r"200000000002 samples of 6 joints and needs about .* TiB of memory, more "
                       r"than the 2 GiB allowed"):
        budget.check_samples(1e9, 200.0, 6, "--rate 200")


def test_nlp_estimate_refuses_a_huge_jacobian(monkeypatch):
    monkeypatch.setenv("EMTRAJ_MEMORY_LIMIT", str(4 * 1024**3))
    budget.check_nlp(3606, 139, "--segments 24", "use fewer segments")
    with pytest.raises(TaskError, match=r"--segments 1000: .* needs about .* GiB of memory, "
                       r"more than the 4 GiB allowed .*; use at most 60 segments"):
        budget.check_nlp(150_000, 6000, "--segments 1000", "use at most 60 segments")
    monkeypatch.setenv("EMTRAJ_MEMORY_LIMIT", "lots")
    with pytest.raises(TaskError, match="EMTRAJ_MEMORY_LIMIT='lots'"):
        budget.memory_limit()
