"""byogg.io.atomic: the target is replaced only by a complete file; a failed write leaves it as it was."""

import pytest

from byogg.io.atomic import atomic_path, write_text_atomic


def test_atomic_path_replaces_on_success(tmp_path):
    target = tmp_path / "metrics.csv"
    target.write_text("old\n")
    with atomic_path(target) as tmp:
        assert tmp.parent == tmp_path and tmp.name == ".metrics.csv.partial"
        tmp.write_text("new\n")
        assert target.read_text() == "old\n"  # not visible before the block ends
    assert target.read_text() == "new\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["metrics.csv"]


def test_atomic_path_failure_keeps_old_file_and_removes_partial(tmp_path):
    target = tmp_path / "last.pt"
    target.write_bytes(b"complete")
    with pytest.raises(RuntimeError, match="boom"):
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"half")
            raise RuntimeError("boom")
    assert target.read_bytes() == b"complete"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["last.pt"]
    with pytest.raises(KeyboardInterrupt):  # also for BaseException (Ctrl-C during a long write)
        with atomic_path(tmp_path / "new.bin") as tmp:
            tmp.write_bytes(b"x")
            raise KeyboardInterrupt
    assert sorted(p.name for p in tmp_path.iterdir()) == ["last.pt"]


def test_write_text_atomic(tmp_path):
    p = write_text_atomic(tmp_path / "a.txt", "héllo\n", encoding="utf-8")
    assert p == tmp_path / "a.txt" and p.read_bytes() == "héllo\n".encode()
    write_text_atomic(p, "second\n")
    assert p.read_text() == "second\n" and len(list(tmp_path.iterdir())) == 1
