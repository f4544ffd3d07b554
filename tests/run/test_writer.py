"""``coevo.run.writer.Writer``: run files written on one thread, in order, errors not lost."""

from __future__ import annotations

import threading
from pathlib import Path

import pytest

from coevo.files import append_line
from coevo.run.writer import Writer


def test_writes_happen_in_order_off_the_calling_thread(tmp_path: Path):
    threads = set()
    w = Writer(depth=2)  # a shallow queue: put waits, nothing is dropped

    def write(k: int) -> None:
        threads.add(threading.current_thread().name)
        append_line(tmp_path / "log", f"{k}\n")

    for k in range(50):
        w.put(write, k)
    w.close()
    assert (tmp_path / "log").read_text().split() == [str(k) for k in range(50)]
    assert threads == {"coevo-writer"}


def test_a_failed_write_stops_the_later_ones_and_is_raised(tmp_path: Path):
    w = Writer()
    w.put(append_line, tmp_path / "a", "first\n")
    w.put(append_line, tmp_path / "no" / "such" / "dir", "x\n")  # FileNotFoundError on the writer's thread
    w.put(append_line, tmp_path / "a", "after\n")
    with pytest.raises(FileNotFoundError):
        w.close()
    assert (tmp_path / "a").read_text() == "first\n"  # nothing after the failure
    with pytest.raises(FileNotFoundError):
        w.put(append_line, tmp_path / "a", "later\n")
