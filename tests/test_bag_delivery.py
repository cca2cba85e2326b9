"""BagIt delivery into the watch folder: valid, atomic, exactly once, nothing partial."""

from __future__ import annotations

import json
import os
from pathlib import Path

import bagit
import cv2
import numpy as np
import pytest
import tifffile

from station.formats.bag import PROFILE_ID, STAGING, bag_profile, deliver

SCAN = {"scan_id": "20261214T120000-abcd1234", "title": "Folded map", "operator": "A. Archivist",
        "notes": "corner torn", "created": "2026-12-14T12:00:00Z"}


@pytest.fixture
def outputs(tmp_path: Path) -> tuple[Path, Path]:
    bundle = tmp_path / "bundle"
    bundle.mkdir()
    (bundle / "scan.json").write_text('{"format": "scanstation-scan/1"}')
    (bundle / "cloud.ply").write_bytes(b"ply\n")
    tifffile.imwrite(bundle / "still.tif", np.zeros((40, 60, 3), np.uint8))
    restored = tmp_path / "restored"
    (restored / "intermediates").mkdir(parents=True)
    tifffile.imwrite(restored / "restored.tif", np.full((30, 20, 4), 200, np.uint8))
    (restored / "report.json").write_text("{}")
    return bundle, restored


def test_a_delivered_bag_validates_and_holds_the_scan(outputs, tmp_path: Path) -> None:
    bundle, restored = outputs
    watch = tmp_path / "watch"
    watch.mkdir()
    bag_path = deliver(SCAN, bundle, restored, watch)
    assert bag_path == watch / SCAN["scan_id"]
    bag = bagit.Bag(str(bag_path))
    bag.validate()
    assert bag.info["Title"] == "Folded map" and bag.info["Contact-Name"] == "A. Archivist"
    assert "sha256" in bag.algorithms
    payload = sorted(bag.payload_files())
    assert "data/restored.tif" in payload and "data/raw/cloud.ply" in payload
    assert "data/previews/input.png" in payload and "data/previews/restored.png" in payload
    assert [p.name for p in watch.iterdir() if not p.name.startswith(".")] == [SCAN["scan_id"]]


def test_a_bag_declares_bagit_1_0_and_passes_the_stations_profile(outputs, tmp_path: Path) -> None:
    """BagIt 1.0 (RFC 8493) and the station's profile, checked by an independent validator
    (bagit-profile), with the scan's owner, rights and batch in their reserved fields."""
    import bagit_profile

    bundle, restored = outputs
    (bundle / "scan.json").write_text(json.dumps({
        "format": "scanstation-scan/1", "rights": "© Archives départementales, CC BY 4.0",
        "batch": "Fonds Lefèvre 1908",
        "archive": {"institution": "Bibliothèque de l'Île", "address": "1 rue Zoë, Paris",
                    "contact_email": "numerisation@example.org"}}, ensure_ascii=False),
        encoding="utf-8")
    bag_path = deliver(SCAN, bundle, restored, tmp_path / "watch")
    assert (bag_path / "bagit.txt").read_text() == (
        "BagIt-Version: 1.0\nTag-File-Character-Encoding: UTF-8\n")
    bag = bagit.Bag(str(bag_path))
    bag.validate()
    assert bag.version_info == (1, 0)
    profile = bagit_profile.Profile(PROFILE_ID, profile=bag_profile())
    assert profile.validate(bag), [str(e) for e in profile.report.errors]
    assert profile.validate_serialization(str(bag_path))
    info = bag.info
    assert info["BagIt-Profile-Identifier"] == PROFILE_ID
    assert info["External-Description"] == "Folded map"
    assert info["Source-Organization"] == "Bibliothèque de l'Île"
    assert info["Organization-Address"] == "1 rue Zoë, Paris"
    assert info["Contact-Email"] == "numerisation@example.org"
    assert info["Contact-Name"] == "A. Archivist"
    assert info["Rights"] == "© Archives départementales, CC BY 4.0"
    assert info["Bag-Group-Identifier"] == "Fonds Lefèvre 1908"


def test_a_bag_without_its_profile_identifier_fails_the_profile(outputs, tmp_path: Path) -> None:
    """The validator is not a rubber stamp: a bag-info without the identifier is refused."""
    import bagit_profile

    bundle, restored = outputs
    bag_path = deliver(SCAN, bundle, restored, tmp_path / "watch")
    info = (bag_path / "bag-info.txt").read_text(encoding="utf-8")
    (bag_path / "bag-info.txt").write_text(
        "".join(line for line in info.splitlines(keepends=True)
                if not line.startswith("BagIt-Profile-Identifier")), encoding="utf-8")
    profile = bagit_profile.Profile(PROFILE_ID, profile=bag_profile())
    assert not profile.validate(bagit.Bag(str(bag_path)))


def test_a_restoration_that_wants_a_look_is_flagged_in_the_bag(outputs, tmp_path: Path) -> None:
    """The report's ``review`` (a correction its own check refused) reaches bag-info.txt,
    where archivists search for the scans to look at, and so does the resolution the page was
    really captured at; a clean one has no flag."""
    bundle, restored = outputs
    (restored / "report.json").write_text(
        '{"review": ["the lighting model was not applied: it would clip 3.1 % of the page '
        'to white (the input: 0.2 %)"], "native_ppi": {"min": 201.5, "median": 220.0, '
        '"max": 231.2}, "output_ppi": 400.0}')
    bag = bagit.Bag(str(deliver(SCAN, bundle, restored, tmp_path / "watch")))
    assert bag.info["Native-PPI"] == "220 (from 201.5 to 231.2)"
    assert bag.info["Output-PPI"] == "400"
    assert bag.info["Review-Required"] == "yes"
    assert bag.info["Review-Reason"].startswith("the lighting model was not applied: it would")
    (restored / "report.json").write_text("{}")
    clean = bagit.Bag(str(deliver({**SCAN, "scan_id": "other"}, bundle, restored,
                                  tmp_path / "watch")))
    assert "Review-Required" not in clean.info


def test_a_scan_is_delivered_once(outputs, tmp_path: Path) -> None:
    bundle, restored = outputs
    watch = tmp_path / "watch"
    watch.mkdir()
    first = deliver(SCAN, bundle, restored, watch)
    stamp = os.stat(first / "bagit.txt").st_mtime_ns
    (restored / "restored.tif").write_bytes(b"changed")
    assert deliver(SCAN, bundle, restored, watch) == first
    assert os.stat(first / "bagit.txt").st_mtime_ns == stamp
    bagit.Bag(str(first)).validate()


def test_a_failed_delivery_leaves_nothing_in_the_watch_folder(outputs, tmp_path: Path) -> None:
    bundle, restored = outputs
    watch = tmp_path / "watch"
    watch.mkdir()
    (restored / "restored.tif").unlink()  # as if the restoration output were lost
    with pytest.raises(FileNotFoundError):
        deliver(SCAN, bundle, restored, watch)
    assert [p.name for p in watch.iterdir()] == [STAGING]
    assert list((watch / STAGING).iterdir()) == []
    # A stale staging copy from a worker that died is cleared on the next attempt.
    (watch / STAGING / f".{SCAN['scan_id']}.99999.partial").mkdir()
    tifffile.imwrite(restored / "restored.tif", np.zeros((4, 4, 4), np.uint8))
    deliver(SCAN, bundle, restored, watch)
    assert list((watch / STAGING).iterdir()) == []


@pytest.mark.skipif(os.geteuid() == 0, reason="root can write to read-only folders")
def test_an_unwritable_watch_folder_fails_cleanly(outputs, tmp_path: Path) -> None:
    bundle, restored = outputs
    watch = tmp_path / "watch"
    watch.mkdir(mode=0o500)
    with pytest.raises(PermissionError):
        deliver(SCAN, bundle, restored, watch)
    assert list(watch.iterdir()) == []


def test_the_mesh_and_previews_of_a_real_restoration_are_in_the_bag(tmp_path: Path) -> None:
    import trimesh

    from processing.pipeline import RestoreOptions
    from sim.bundle import write_bundle
    from station.restoration.restore_bundle import restore_bundle

    bundle = write_bundle("checker-curl", tmp_path / "bundle", still_size=(384, 256))
    restore_bundle(bundle, tmp_path / "restored", RestoreOptions(), save_intermediates=True)
    watch = tmp_path / "watch"
    watch.mkdir()
    bag = deliver(SCAN, bundle, tmp_path / "restored", watch)
    mesh = trimesh.load(bag / "data" / "mesh.ply", process=False)
    assert len(mesh.faces) > 100 and mesh.vertices.shape[1] == 3
    for preview in ("illumination_edges", "mesh", "conformal_grid", "input", "restored",
                    "before_after"):
        assert (bag / "data" / "previews" / f"{preview}.png").exists()
    pair = cv2.imread(str(bag / "data" / "previews" / "before_after.png"))
    before = cv2.imread(str(bag / "data" / "previews" / "input.png"))
    assert pair.shape[0] == min(before.shape[0], cv2.imread(
        str(bag / "data" / "previews" / "restored.png")).shape[0]) and pair.shape[1] > pair.shape[0]
    bagit.Bag(str(bag)).validate()


def test_a_page_the_still_cannot_tell_from_the_table_is_flagged_for_review(tmp_path: Path) -> None:
    """The still shows nothing but grey (the page the table's colour): the page keeps the
    cloud's outline, and report.json, the TIFF and bag-info say an archivist should look."""
    from processing.pipeline import RestoreOptions
    from sim.bundle import write_bundle
    from station.restoration.restore_bundle import restore_bundle

    bundle = write_bundle("checker-curl", tmp_path / "bundle", still_size=(384, 256))
    grey = np.full((256, 384, 3), 90, np.uint8)
    cv2.imwrite(str(bundle / "still.png"), grey)
    restore_bundle(bundle, tmp_path / "restored", RestoreOptions(shading=False))
    report = json.loads((tmp_path / "restored" / "report.json").read_text(encoding="utf-8"))
    assert report["page_outline"]["source"] == "cloud"
    assert [r.split(":")[0] for r in report["review"]] == ["page outline"]
    with tifffile.TiffFile(tmp_path / "restored" / "restored.tif") as tif:
        assert "Review: page outline: along" in tif.pages[0].tags["ImageDescription"].value
    watch = tmp_path / "watch"
    watch.mkdir()
    info = (deliver(SCAN, bundle, tmp_path / "restored", watch) / "bag-info.txt").read_text(
        encoding="utf-8")
    assert "Review-Required: yes" in info
    assert "Review-Reason: page outline: along" in info


def test_a_bundle_with_a_jpeg_still_is_processed_and_delivered(tmp_path: Path) -> None:
    """A real camera's native file is a JPEG: the bundle keeps it as still.jpg, and it is
    restored and delivered like any other."""
    from processing.pipeline import RestoreOptions
    from sim.bundle import write_bundle
    from station.restoration.restore_bundle import restore_bundle

    bundle = write_bundle("checker-curl", tmp_path / "bundle", still_size=(384, 256))
    png = cv2.imread(str(bundle / "still.png"))
    (bundle / "still.png").unlink()
    ok, jpeg = cv2.imencode(".jpg", png, [cv2.IMWRITE_JPEG_QUALITY, 95])
    assert ok
    (bundle / "still.jpg").write_bytes(jpeg.tobytes())
    result = restore_bundle(bundle, tmp_path / "restored", RestoreOptions())
    restored = tifffile.imread(result.restored)
    assert restored.shape[2] == 3
    mask = cv2.imread(str(tmp_path / "restored" / "mask.png"), cv2.IMREAD_GRAYSCALE)
    assert mask.shape == restored.shape[:2] and (mask > 127).mean() > 0.5
    watch = tmp_path / "watch"
    watch.mkdir()
    bag = deliver(SCAN, bundle, tmp_path / "restored", watch)
    assert (bag / "data" / "raw" / "still.jpg").read_bytes() == jpeg.tobytes()
    assert (bag / "data" / "mask.png").read_bytes() == (
        tmp_path / "restored" / "mask.png").read_bytes()
    bagit.Bag(str(bag)).validate()
