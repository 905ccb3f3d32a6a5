"""Atomic writes (`faea.server.files`): what a reader sees is the old file or the new one, never half;
a file replaced keeps its mode (a user's 0600 settings stay private)."""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path

from faea.server.files import write_json, write_text


def test_a_replaced_file_keeps_its_mode_and_leaves_no_temporary_file(tmp_path: Path):
    settings = tmp_path / "home" / "settings.json"
    settings.parent.mkdir()
    settings.write_text("{}\n")
    os.chmod(settings, 0o600)
    write_text(settings, '{"mcpServers": {}}\n')
    assert settings.read_text() == '{"mcpServers": {}}\n'
    assert stat.S_IMODE(settings.stat().st_mode) == 0o600
    assert sorted(p.name for p in settings.parent.iterdir()) == ["settings.json"]


def test_json_is_written_whole_into_a_new_folder(tmp_path: Path):
    path = tmp_path / "a" / "b" / "meta.json"
    write_json(path, {"t": 3, "path": Path("x")})
    assert json.loads(path.read_text()) == {"t": 3, "path": "x"}
