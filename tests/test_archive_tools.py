"""A delivered bag checked by the tools archives use: exiftool -validate, libtiff's tiffinfo
and tiffdump, the bagit command and the BagIt profile validator, with no warning.

The tools come from the system's packages (`.ci/run` installs them for CI); where one is
missing its test is skipped, naming the package to install."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from processing.pipeline import RestoreOptions
from sim.bundle import write_bundle
from station.formats.bag import PROFILE_ID, PROFILE_PATH, deliver
from station.restoration.restore_bundle import restore_bundle

PACKAGES = {"exiftool": "libimage-exiftool-perl", "tiffinfo": "libtiff-tools",
            "tiffdump": "libtiff-tools"}
SCAN = {"scan_id": "20261217T180000-0a1b2c3d", "title": "Carte de l'Île — 東京 🗺️",
        "operator": "Zoë", "created": "2026-12-17T18:00:00Z", "rights": "© Archives, CC BY 4.0",
        "batch": "Lot 7", "archive": {"institution": "Bibliothèque de l'Île",
                                      "contact_email": "scan@example.org"},
        "devices": {"still": {"make": "Canon Inc.", "model": "Canon EOS 600D",
                              "serial": "0123456789"}},
        "still_captured": "2026-12-17T18:00:05+01:00"}


def tool(name: str) -> str:
    found = shutil.which(name)
    if found is None:
        pytest.skip(f"{name} is not installed (apt-get install {PACKAGES[name]})")
    return found


@pytest.fixture(scope="module", params=["none", "lzw"])  # TIFF 6 baseline encodings
def bag(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp(f"tools-{request.param}")
    bundle = write_bundle("checker-curl", root / "bundle", still_size=(384, 256), spacing=3.0)
    scan = json.loads((bundle / "scan.json").read_text(encoding="utf-8")) | SCAN
    (bundle / "scan.json").write_text(json.dumps(scan, ensure_ascii=False), encoding="utf-8")
    restored = root / "restored"
    restore_bundle(bundle, restored, RestoreOptions(compression=request.param),
                   save_intermediates=True)
    watch = root / "watch"
    watch.mkdir()
    return deliver({"scan_id": SCAN["scan_id"], "title": SCAN["title"]}, bundle, restored,
                   watch)


def run(*command: str) -> subprocess.CompletedProcess:
    return subprocess.run(command, capture_output=True, text=True, timeout=120, check=False)


def test_exiftool_validates_the_master_without_a_warning(bag: Path) -> None:
    result = run(tool("exiftool"), "-validate", "-warning", "-error", "-a",
                 str(bag / "data" / "restored.tif"))
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["Validate", ":", "OK"], result.stdout


def test_libtiff_reads_the_master_without_a_warning(bag: Path) -> None:
    master = str(bag / "data" / "restored.tif")
    for name in ("tiffinfo", "tiffdump"):
        result = run(tool(name), master)
        assert result.returncode == 0 and result.stderr == "", (name, result.stderr)
    info = run(tool("tiffinfo"), master).stdout
    assert "Samples/Pixel: 3" in info and "ICC Profile: <present>" in info


def test_the_bagit_command_and_the_profile_validator_accept_the_bag(bag: Path) -> None:
    bin_dir = Path(sys.executable).parent
    checked = run(str(bin_dir / "bagit.py"), "--validate", str(bag))
    assert checked.returncode == 0 and "is valid" in checked.stderr, checked.stderr
    profile = run(str(bin_dir / "bagit_profile.py"), "--no-logfile", "--file",
                  str(PROFILE_PATH), PROFILE_ID, str(bag))
    assert profile.returncode == 0, profile.stdout + profile.stderr
    assert profile.stdout.splitlines() == ["✓ Serialization validates",
                                           f"✓ Validates against {PROFILE_ID}"], profile.stdout
