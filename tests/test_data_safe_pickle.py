"""Reading pickled arrays from data this project did not write: arrays load, code is refused."""

from __future__ import annotations

import os
import pickle
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from vpec_skills.data.safe_pickle import MAX_PICKLE_BYTES, load_array, loads_array
from vpec_skills.errors import InvalidInputError


class _Touch:
    """A pickle that, loaded with ``pickle.load``, creates a marker file through os.system."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[Any, ...]:
        return (os.system, (f"touch {self.marker}",))


@pytest.mark.parametrize("protocol", [2, 3, 4, 5])
@pytest.mark.parametrize(
    "array",
    [
        np.arange(105 * 185, dtype=np.float32).reshape(105, 185),
        np.linspace(0, 1, 12).reshape(3, 4),
        np.asfortranarray(np.arange(6, dtype=np.int64).reshape(2, 3)),
        np.array([True, False]),
        np.arange(10, dtype=np.uint16)[::3],
        np.zeros((0, 4)),
    ],
    ids=["sensel-f32", "f64", "fortran-i64", "bool", "strided-u16", "empty"],
)
def test_an_array_pickled_by_python3_loads(array: np.ndarray, protocol: int) -> None:
    back = loads_array(pickle.dumps(array, protocol=protocol))
    assert back.shape == array.shape and back.dtype == array.dtype
    assert np.array_equal(back, array)


@pytest.mark.parametrize("protocol", [2, 5])
def test_a_code_running_pickle_is_refused_without_running(tmp_path: Path, protocol: int) -> None:
    marker = tmp_path / "ran"
    evil = tmp_path / "00000.pkl"
    evil.write_bytes(pickle.dumps(_Touch(marker), protocol=protocol))
    with pytest.raises(InvalidInputError, match=r"00000\.pkl.*refused global posix\.system"):
        load_array(evil)
    assert not marker.exists()


def test_code_hidden_inside_an_object_array_is_refused(tmp_path: Path) -> None:
    marker = tmp_path / "ran"
    arr = np.empty(1, dtype=object)
    arr[0] = _Touch(marker)
    with pytest.raises(InvalidInputError, match="refused global"):
        loads_array(pickle.dumps(arr, protocol=2), "x.pkl")
    assert not marker.exists()


@pytest.mark.parametrize(
    ("obj", "named"),
    [
        ([1.0, 2.0], "holds a list"),
        (np.array(["a"]), "dtype <U1"),
        (np.array([1, None], dtype=object), "dtype object"),
        (np.zeros(2, dtype=[("a", "f4")]), "not of numbers"),
        (np.array([1 + 2j]), "complex128"),
    ],
)
def test_anything_but_an_array_of_numbers_is_refused(obj: Any, named: str) -> None:
    with pytest.raises(InvalidInputError, match=named):
        loads_array(pickle.dumps(obj, protocol=4), "x.pkl")


def test_garbage_truncation_and_size_are_named(tmp_path: Path) -> None:
    with pytest.raises(InvalidInputError, match=r"g\.pkl"):
        loads_array(b"not a pickle", "g.pkl")
    with pytest.raises(InvalidInputError, match="truncated"):
        loads_array(pickle.dumps(np.ones(8))[:-4], "t.pkl")
    big = tmp_path / "big.pkl"
    with open(big, "wb") as f:
        f.truncate(MAX_PICKLE_BYTES + 1)
    with pytest.raises(InvalidInputError, match="more than"):
        load_array(big)
    with pytest.raises(InvalidInputError, match="cannot read"):
        load_array(tmp_path / "missing.pkl")


_UNSAFE = re.compile(
    r"pickle\.loads?\(|yaml\.(?:load|unsafe_load|full_load)\(|Unpickler\(|"
    r"allow_pickle\s*=\s*True|torch\.load\((?![^)]*weights_only=True)"
)


def test_no_loader_in_the_code_base_can_run_code() -> None:
    """Everything the project reads goes through safe loaders: this module's unpickler,
    ``yaml.safe_load``, ``json``, and ``torch.load(..., weights_only=True)``."""
    root = Path(__file__).resolve().parents[1]
    hits = []
    for folder in ("vpec_skills", "plugins", "drivers"):
        for py in (root / folder).rglob("*.py"):
            if py.name == "safe_pickle.py":
                continue
            for n, line in enumerate(py.read_text(encoding="utf-8").splitlines(), 1):
                if _UNSAFE.search(line):
                    hits.append(f"{py.relative_to(root)}:{n}: {line.strip()}")
    assert hits == []
