"""Bad scan.json input to `station process`: each case is one line naming the file and what is
wrong (exit 2), never an internal error, and nothing is written."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from sim.bundle import write_bundle
from station.cli import main
from station.formats.scan_bundle import load_scan_json


@pytest.fixture(scope="module")
def bundle(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_bundle("checker-curl", tmp_path_factory.mktemp("good") / "bundle",
                        still_size=(192, 128), spacing=4.0)


def _scan(bundle: Path) -> dict:
    return json.loads((bundle / "scan.json").read_text())


CASES = {
    "nested too deeply": (lambda good: b'{"a": ' * 100000 + b"1" + b"}" * 100000,
                          "malformed JSON: nested too deeply"),
    "not UTF-8": (lambda good: json.dumps(good).replace("Simulated", "Simul\xe9").encode("latin-1"),
                  "not UTF-8 text (byte "),
    "lone surrogate in the title": (
        lambda good: json.dumps({**good, "title": "\ud800"}).encode("ascii"),
        "a lone surrogate in the string"),
    "non-finite number": (lambda good: json.dumps(good)[:-1].encode() + b', "x": NaN}',
                          "malformed JSON: non-finite number NaN"),
    "a scan_id with a parent folder": (
        lambda good: json.dumps({**good, "scan_id": "../../x"}).encode(),
        "scan_id: '../../x' is not a scan id"),
    "an absolute scan_id": (lambda good: json.dumps({**good, "scan_id": "/etc"}).encode(),
                            "scan_id: '/etc' is not a scan id"),
    "a scan_id with a newline": (lambda good: json.dumps({**good, "scan_id": "a\nb"}).encode(),
                                 "is not a scan id"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_scan_json_is_one_line_and_writes_nothing(case: str, bundle: Path, tmp_path: Path,
                                                     capsys) -> None:
    mutate, expected = CASES[case]
    broken = shutil.copytree(bundle, tmp_path / "bundle")
    (broken / "scan.json").write_bytes(mutate(_scan(bundle)))
    out = tmp_path / "out"
    assert main(["--home", str(tmp_path / "home"), "process", str(broken), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"station: {broken / 'scan.json'}: ")
    assert expected in err and "internal error" not in err
    assert not out.exists() and not (tmp_path / "home" / "logs").exists()


def test_a_title_in_any_script_is_accepted(bundle: Path, tmp_path: Path) -> None:
    good = shutil.copytree(bundle, tmp_path / "bundle")
    title = "Carte de l'Île — Ελλάδα, Москва, 東京, القاهرة, 🗺"
    (good / "scan.json").write_text(json.dumps({**_scan(bundle), "title": title}),
                                    encoding="utf-8")
    assert load_scan_json(good / "scan.json")["title"] == title
