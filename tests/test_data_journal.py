"""Append-only journals: whole records come back, a torn or garbled end is dropped."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from vpec_skills.data.journal import Journal, read_journal, write_json_atomic


def test_records_come_back_in_order_and_survive_without_close(tmp_path: Path) -> None:
    j = Journal(tmp_path / "j.jsonl", sync_every=0.0, default=float)
    for i in range(3):
        j.append({"i": i, "x": np.float32(0.5)})
    assert read_journal(tmp_path / "j.jsonl") == ([{"i": 0, "x": 0.5}, {"i": 1, "x": 0.5},
                                                    {"i": 2, "x": 0.5}], 0)
    j.close()
    j.close()


def test_a_torn_last_line_and_garbage_after_are_dropped(tmp_path: Path) -> None:
    p = tmp_path / "j.jsonl"
    with Journal(p) as j:
        for i in range(4):
            j.append({"i": i})
    p.write_text(p.read_text()[:-3])
    assert read_journal(p) == ([{"i": 0}, {"i": 1}, {"i": 2}], 1)
    lines = p.read_text().split("\n")
    lines[1] = "\x00\x00garbage"
    p.write_text("\n".join(lines))
    recs, dropped = read_journal(p)
    assert recs == [{"i": 0}] and dropped == 3
    assert read_journal(tmp_path / "missing.jsonl") == ([], 0)


def test_settle_keeps_a_whole_line_and_cuts_a_torn_one(tmp_path: Path) -> None:
    p = tmp_path / "j.jsonl"
    with Journal(p, sync_every=60.0) as j:
        mark = j.size
        assert j.settle(mark) is False
        j.append({"i": 0})
        assert j.settle(mark) is True and j.size > mark
        mark = j.size
        with open(p, "ab") as f:
            f.write(b'{"i": 1, "x"')
        assert j.settle(mark) is False and j.size == mark
        j.append({"i": 2})
    assert read_journal(p) == ([{"i": 0}, {"i": 2}], 0)
    assert os.path.getsize(p) == len(b'{"i":0}\n{"i":2}\n')


def test_json_written_atomically_leaves_no_temporary(tmp_path: Path) -> None:
    write_json_atomic(tmp_path / "a.json", {"k": [1, 2]})
    assert json.loads((tmp_path / "a.json").read_text()) == {"k": [1, 2]}
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]
