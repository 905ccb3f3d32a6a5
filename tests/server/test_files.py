"""What `faea.server.files` writes: JSON whole into a new folder, a meta.json one field a line."""

from __future__ import annotations

import json
from pathlib import Path

from faea.server.files import json_fields, write_json


def test_json_is_written_whole_into_a_new_folder(tmp_path: Path):
    path = tmp_path / "a" / "b" / "meta.json"
    write_json(path, {"t": 3, "path": Path("x")})
    assert json.loads(path.read_text()) == {"t": 3, "path": "x"}


def test_a_meta_json_has_one_field_a_line_and_reads_back_as_written():
    meta = {"benchmark": "metaworld", "tries": [{"try": 1, "seed": 0}], "safety": {"hits": {}}, "note": "é"}
    text = json_fields(meta)
    assert json.loads(text) == meta
    assert text.splitlines()[1:-1] == [
        '  "benchmark": "metaworld",',
        '  "tries": [{"try": 1, "seed": 0}],',
        '  "safety": {"hits": {}},',
        '  "note": "\\u00e9"',
    ]
    assert json_fields({}) == "{}\n"
