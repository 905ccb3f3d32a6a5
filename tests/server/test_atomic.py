"""Atomic writes (`faea.server.atomic`): what a reader sees is the old file or the new one, never half;
a file replaced keeps its mode (a user's 0600 settings stay private); a replaced version kept for the
remover is gone once settled."""

from __future__ import annotations

import itertools
import os
import signal
import stat
from pathlib import Path

from faea.server import atomic
from faea.server.atomic import settle_replaced, write_text


def test_a_replaced_file_keeps_its_mode_and_leaves_no_temporary_file(tmp_path: Path):
    settings = tmp_path / "home" / "settings.json"
    settings.parent.mkdir()
    settings.write_text("{}\n")
    os.chmod(settings, 0o600)
    write_text(settings, '{"mcpServers": {}}\n')
    assert settings.read_text() == '{"mcpServers": {}}\n'
    assert stat.S_IMODE(settings.stat().st_mode) == 0o600
    assert sorted(p.name for p in settings.parent.iterdir()) == ["settings.json"]


def test_a_version_replaced_later_stays_whole_for_its_reader_and_is_removed_once_settled(tmp_path: Path):
    meta = tmp_path / "session" / "meta.json"
    write_text(meta, "first\n")
    os.chmod(meta, 0o640)
    with open(meta) as reader:  # a reader that opened the file before it was replaced
        for text in ("second\n", "third\n"):
            write_text(meta, text, free_replaced_later=True)
        assert reader.read() == "first\n"
    assert meta.read_text() == "third\n"
    assert stat.S_IMODE(meta.stat().st_mode) == 0o640
    settle_replaced()
    assert sorted(p.name for p in meta.parent.iterdir()) == ["meta.json"]


def test_where_hard_links_are_refused_the_file_is_replaced_as_usual(tmp_path: Path, monkeypatch):
    # A file system without hard links (FAT, some network mounts) cannot be mounted here: os.link is
    # made to refuse as one does.
    def refused(source: object, target: object) -> None:
        raise PermissionError(1, "Operation not permitted")

    meta = tmp_path / "meta.json"
    write_text(meta, "first\n")
    monkeypatch.setattr(os, "link", refused)
    write_text(meta, "second\n", free_replaced_later=True)
    assert meta.read_text() == "second\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["meta.json"]


def test_a_forked_child_removes_the_versions_it_replaced(tmp_path: Path):
    meta = tmp_path / "meta.json"
    write_text(meta, "0\n", free_replaced_later=True)
    write_text(meta, "1\n", free_replaced_later=True)  # the parent's thread runs now
    pid = os.fork()
    if pid == 0:  # the child: no thread of the parent's came with it
        code = 1
        signal.alarm(20)  # a child left waiting on the parent's thread is killed, and the test fails
        try:
            write_text(meta, "2\n", free_replaced_later=True)
            settle_replaced()
            code = 0
        finally:
            os._exit(code)
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0
    settle_replaced()
    assert meta.read_text() == "2\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["meta.json"]


def test_with_the_remover_behind_by_its_cap_a_file_is_replaced_at_once(tmp_path: Path, monkeypatch):
    linked: list[str] = []
    real_link = os.link

    def link(source: str, target: str) -> None:  # the real link, noted when it is made
        real_link(source, target)
        linked.append(os.path.basename(target))

    monkeypatch.setattr(os, "link", link)
    meta = tmp_path / "meta.json"
    write_text(meta, "first\n", free_replaced_later=True)
    write_text(meta, "second\n", free_replaced_later=True)
    assert len(linked) == 1, "under the cap, the replaced version is kept"
    monkeypatch.setattr(atomic, "MAX_KEPT", 0)  # the cap reached, as on a disk slower than the calls
    write_text(meta, "third\n", free_replaced_later=True)
    assert len(linked) == 1, "past the cap, nothing more is kept"
    settle_replaced()
    assert meta.read_text() == "third\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["meta.json"]


def test_a_temporary_name_someone_left_is_passed_over_and_not_written_through(tmp_path: Path, monkeypatch):
    meta, elsewhere = tmp_path / "meta.json", tmp_path / "elsewhere.txt"
    elsewhere.write_text("theirs\n")
    monkeypatch.setattr(atomic, "_serial", itertools.count(7))
    (tmp_path / f".meta.json.{os.getpid()}.7.tmp").symlink_to(elsewhere)  # a name left in the way
    write_text(meta, "ours\n")
    assert meta.read_text() == "ours\n"
    assert elsewhere.read_text() == "theirs\n"
