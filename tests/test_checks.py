"""The shared argument checks (superstat._checks, re-exported as dem.checks): the exception
hierarchy, numpy scalars as numbers, bools refused, and the message format."""

import math

import numpy as np
import pytest

import dem
import nldiffusion
import superstat
from dem import checks
from superstat import _checks
from superstat._checks import InputError, InputTypeError


def test_one_hierarchy_exported_by_the_three_packages():
    assert superstat.InputError is nldiffusion.InputError is dem.InputError is InputError
    assert issubclass(InputError, ValueError) and not issubclass(InputError, TypeError)
    assert issubclass(InputTypeError, InputError) and issubclass(InputTypeError, TypeError)
    for name in ("real", "finite", "positive", "integer", "flag", "real_array", "bool_array"):
        assert getattr(checks, name) is getattr(_checks, name)


@pytest.mark.parametrize(
    ("value", "expected"),
    [(np.float32(50), 50.0), (np.float64(0.25), 0.25), (np.int64(100), 100.0), (3, 3.0)],
)
def test_numpy_scalars_are_numbers(value, expected):
    result = checks.positive("f", "x", value)
    assert result == expected and type(result) is float


def test_numpy_integers_are_integers():
    result = checks.integer("f", "n", np.int64(100), 1)
    assert result == 100 and type(result) is int
    assert checks.choice("f", "d", np.int32(2), (1, 2, 3)) == 2


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (
            lambda: checks.positive("f", "x", np.float32(-50)),
            "f: x must be finite and > 0, got -50.0",
        ),
        (
            lambda: checks.integer("f", "n", np.int64(-100), 0),
            "f: n must be an integer >= 0, got -100",
        ),
        (lambda: checks.finite("f", "x", np.float64("nan")), "f: x must be finite, got nan"),
        (
            lambda: checks.in_range("f", "p", 1.5, 0.0, 1.0),
            "f: p must lie in (0, 1), got 1.5",
        ),
        (
            lambda: checks.in_range("f", "a", 90, 0.0, 90.0, inclusive=(True, False)),
            "f: a must lie in [0, 90), got 90",
        ),
        (
            lambda: checks.in_range("f", "q", 3.0, -math.inf, 3.0, note="normalisable"),
            "f: q must be finite and < 3 (normalisable), got 3.0",
        ),
        (
            lambda: checks.non_negative("f", "r", -1e-300),
            "f: r must be finite and >= 0, got -1e-300",
        ),
        (lambda: checks.choice("f", "d", 4, (1, 2, 3)), "f: d must be 1, 2 or 3, got 4"),
        (
            lambda: checks.real_array("f", "v", [1.0, np.inf, np.nan]),
            "f: v must be finite, got inf at index 1 (2 of 3 values non-finite)",
        ),
        (
            lambda: checks.real_array("f", "g", [0.0, 1.0, 2.0], (2,)),
            "f: g must have shape (2,), got (3,)",
        ),
    ],
)
def test_value_errors_name_the_parameter_the_range_and_the_value(call, message):
    with pytest.raises(InputError) as caught:
        call()
    assert not isinstance(caught.value, TypeError)
    assert str(caught.value) == message


@pytest.mark.parametrize("value", [True, np.bool_(False), "1.5", None, 1j, [1.0], np.array(1.0)])
def test_bools_strings_complex_and_sequences_are_not_numbers(value):
    for call in (checks.real, checks.finite, checks.positive, checks.non_negative):
        with pytest.raises(InputTypeError, match=r"^f: x must be a real number"):
            call("f", "x", value)


@pytest.mark.parametrize("value", [True, np.bool_(True), 2.0, 2.5, math.inf, "2", None])
def test_integers_refuse_bools_and_floats(value):
    with pytest.raises(InputTypeError, match=r"^f: n must be an integer >= 0, got "):
        checks.integer("f", "n", value, 0)


def test_flags_and_arrays_refuse_the_wrong_kind():
    with pytest.raises(InputTypeError, match="must be True or False, got int 1"):
        checks.flag("f", "b", 1)
    with pytest.raises(InputTypeError, match="must hold real numbers, got dtype bool"):
        checks.real_array("f", "v", [True, False])
    with pytest.raises(InputTypeError, match="must hold booleans, got dtype float64"):
        checks.bool_array("f", "m", [0.0, 1.0])
    with pytest.raises(InputError, match="must be a rectangular array"):
        checks.real_array("f", "v", [[1.0], [1.0, 2.0]])


def test_arrays_keep_their_shape_and_become_contiguous_float64():
    strided = np.arange(12).reshape(3, 4)[:, ::2]
    array = checks.real_array("f", "v", strided, (-1, 2))
    assert array.dtype == np.float64 and array.flags.c_contiguous
    np.testing.assert_array_equal(array, strided)
    assert checks.real_array("f", "t", 3.0).shape == ()  # a scalar stays 0-d
    assert checks.real_values("f", "x", np.nan).shape == ()  # nan allowed (scipy's contract)


def test_same_file_sees_links_and_missing_paths(tmp_path):
    first = tmp_path / "a.h5"
    first.write_bytes(b"run")
    (tmp_path / "hard.h5").hardlink_to(first)
    (tmp_path / "soft.h5").symlink_to(first)
    (tmp_path / "other.h5").write_bytes(b"run")
    assert checks.same_file(first, tmp_path / "hard.h5")
    assert checks.same_file(tmp_path / "soft.h5", first)
    assert checks.same_file(first, tmp_path / "sub" / ".." / "a.h5")
    assert not checks.same_file(first, tmp_path / "other.h5")  # equal bytes, another file
    assert not checks.same_file(first, tmp_path / "missing.h5")
    assert checks.same_file(tmp_path / "missing.h5", tmp_path / "missing.h5")


def test_report_folder_takes_back_only_the_empty_folders_it_made(tmp_path):
    kept = tmp_path / "kept"
    kept.mkdir()
    with pytest.raises(RuntimeError), checks.report_folder("w", "out", kept / "a" / "b"):
        raise RuntimeError
    assert kept.is_dir() and not (kept / "a").exists()
    with pytest.raises(RuntimeError), checks.report_folder("w", "out", kept / "c" / "d") as out:
        (out.parent / "note.txt").write_text("kept")
        raise RuntimeError
    assert (kept / "c" / "note.txt").exists() and not (kept / "c" / "d").exists()
    with checks.report_folder("w", "out", kept / "e") as out:
        pass
    assert out.is_dir()
    # ".." through a missing folder: the folder that existed stays, none is made beside it
    empty = kept / "empty"
    empty.mkdir()
    with pytest.raises(RuntimeError), checks.report_folder("w", "out", kept / "x" / ".." / "empty"):
        raise RuntimeError
    assert empty.is_dir() and not (kept / "x").exists()
    # a leaf the system refuses (its name too long) after its parents were made: taken back
    with pytest.raises(InputError, match="cannot be an output folder"):
        with checks.report_folder("w", "out", kept / "f" / ("n" * 300)):
            pass
    assert not (kept / "f").exists()
    with pytest.raises(InputError, match=r"w: out = .* is a file"):
        with checks.report_folder("w", "out", kept / "c" / "note.txt"):
            pass
