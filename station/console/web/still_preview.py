"""The last still image for the web console's camera row: the newest scan bundle's, reduced."""

from __future__ import annotations

import cv2

from station.runtime.home import StationHome

STILL_PREVIEW_PX = 1024


def latest_still_jpeg(home: StationHome) -> bytes | None:
    """The still image of the newest scan bundle, at most STILL_PREVIEW_PX wide, as JPEG."""
    bundles = home.root / "bundles"
    if not bundles.is_dir():
        return None
    stills = sorted((p for p in bundles.glob("*/still.*") if p.suffix.lower() in
                     (".png", ".jpg", ".jpeg", ".tif", ".tiff")),
                    key=lambda p: p.stat().st_mtime)
    for path in reversed(stills):
        image = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if image is None:
            continue
        scale = min(1.0, STILL_PREVIEW_PX / image.shape[1])
        if scale < 1.0:
            image = cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        ok, encoded = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 85])
        if ok:
            return encoded.tobytes()
    return None
