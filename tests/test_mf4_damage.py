"""Damaged MF4 bus logs (truncations and byte flips of the shared CSS Electronics recordings): stdout
holds only the JSON document, nothing of asammdf reaches stderr, a truncation keeps the frames before
the damage and says how many were lost."""

from __future__ import annotations

import json

import pytest

from monitor.cli import main
from tests.conftest import TESTDATA, shared_data

pytest.importorskip("asammdf", reason="MF4 is read through asammdf (the mf4 extra)")

MF4 = sorted(p.relative_to(TESTDATA).as_posix() for p in (TESTDATA / "extra").rglob("*.MF4"))[:2] if TESTDATA.is_dir() else []
DAMAGE = ["cut-9-bytes", "cut-10-percent", "cut-half", "flip-at-30-percent", "flip-at-70-percent"]


def _damaged(raw: bytes, how: str) -> bytes:
    if how == "cut-9-bytes":
        return raw[:-9]
    if how == "cut-10-percent":
        return raw[: int(len(raw) * 0.9)]
    if how == "cut-half":
        return raw[: len(raw) // 2]
    at = int(len(raw) * (0.3 if how.endswith("30-percent") else 0.7))
    return raw[:at] + bytes([raw[at] ^ 0xFF]) + raw[at + 1 :]


@pytest.mark.parametrize("name", MF4 or ["(no shared test data)"])
@pytest.mark.parametrize("how", DAMAGE)
def test_a_damaged_mf4_keeps_stdout_json_clean(name, how, tmp_path, capsys):
    src = shared_data(*name.split("/"))
    raw = src.read_bytes()
    path = tmp_path / "damaged.MF4"
    path.write_bytes(_damaged(raw, how))
    assert main(["inspect", str(src), "--json"]) == 0
    whole = json.loads(capsys.readouterr().out)["messages"]
    code = main(["inspect", str(path), "--json"])
    captured = capsys.readouterr()
    report = json.loads(captured.out)  # exactly one JSON document, nothing of asammdf before it
    assert "MDF ====" not in captured.err and "Traceback" not in captured.err and "asammdf - " not in captured.err
    q = report["quality"]
    if code == 1:  # nothing readable is a failure, named on stderr
        assert report["messages"] == 0 and "nothing readable" in captured.err
        return
    assert code == 0
    if how.startswith("cut"):
        assert q["truncated"] and q["errors"], "a truncation must be reported"
        lost = q["skipped_by_reason"].get("MF4 frames lost at the damage", 0)
        if how == "cut-9-bytes":  # the last record's bytes: the frames before it are all kept
            assert report["messages"] == whole - lost and 0 < lost <= 2
    if report["messages"] < whole:
        assert q["truncated"] or q["errors"], "frames went missing without a word"
