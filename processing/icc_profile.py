"""An sRGB ICC profile (ICC.1:2001-04, version 2.1) built from the IEC 61966-2-1 definition.

Embedded in every archival TIFF so that colour-managed viewers show the restored document as
sRGB. Primaries are the sRGB ones chromatically adapted to the D50 profile connection space
(Bradford), the tone curves sample the sRGB transfer function.
"""

from __future__ import annotations

import struct

import numpy as np

D50 = (0.9642, 1.0, 0.8249)
SRGB_D50_PRIMARIES = {
    "rXYZ": (0.4361, 0.2225, 0.0139),
    "gXYZ": (0.3851, 0.7169, 0.0971),
    "bXYZ": (0.1431, 0.0606, 0.7141),
}
CURVE_SAMPLES = 1024


def srgb_to_linear(encoded: np.ndarray) -> np.ndarray:
    """The sRGB decoding function (IEC 61966-2-1), for values in [0, 1]."""
    encoded = np.asarray(encoded, dtype=np.float64)
    return np.where(encoded <= 0.04045, encoded / 12.92, ((encoded + 0.055) / 1.055) ** 2.4)


def _s15fixed16(value: float) -> bytes:
    return struct.pack(">i", round(value * 65536))


def _xyz_tag(xyz: tuple[float, float, float]) -> bytes:
    return b"XYZ " + bytes(4) + b"".join(_s15fixed16(v) for v in xyz)


def _curve_tag() -> bytes:
    samples = srgb_to_linear(np.linspace(0.0, 1.0, CURVE_SAMPLES))
    table = np.round(samples * 65535).astype(">u2").tobytes()
    return b"curv" + bytes(4) + struct.pack(">I", CURVE_SAMPLES) + table


def _description_tag(text: str) -> bytes:
    ascii_text = text.encode("ascii") + b"\0"
    return (
        b"desc" + bytes(4) + struct.pack(">I", len(ascii_text)) + ascii_text
        + struct.pack(">II", 0, 0) + struct.pack(">HB", 0, 0) + bytes(67)
    )


def _text_tag(text: str) -> bytes:
    return b"text" + bytes(4) + text.encode("ascii") + b"\0"


def _pad4(data: bytes) -> bytes:
    return data + bytes(-len(data) % 4)


def srgb_icc_profile() -> bytes:
    """The bytes of a display-class sRGB profile with matrix/TRC tags."""
    curve = _curve_tag()
    tags: list[tuple[bytes, bytes]] = [
        (b"desc", _description_tag("sRGB IEC61966-2.1")),
        (b"cprt", _text_tag("No copyright, use freely")),
        (b"wtpt", _xyz_tag(D50)),
        *((name.encode(), _xyz_tag(xyz)) for name, xyz in SRGB_D50_PRIMARIES.items()),
        (b"rTRC", curve),
        (b"gTRC", curve),
        (b"bTRC", curve),
    ]
    table_size = 4 + 12 * len(tags)
    offset = 128 + table_size
    entries, body, placed = [], b"", {}
    for signature, data in tags:
        if data not in placed:  # identical tone curves share one copy, as the ICC spec allows
            placed[data] = offset + len(body)
            body += _pad4(data)
        entries.append(struct.pack(">4sII", signature, placed[data], len(data)))
    size = 128 + table_size + len(body)
    header = (
        struct.pack(">I", size) + bytes(4) + struct.pack(">I", 0x02100000)
        + b"mntr" + b"RGB " + b"XYZ " + struct.pack(">6H", 2000, 1, 1, 0, 0, 0)
        + b"acsp" + bytes(4) + struct.pack(">I", 0) + bytes(4) + bytes(4) + bytes(8)
        + struct.pack(">I", 0) + b"".join(_s15fixed16(v) for v in D50) + bytes(4) + bytes(44)
    )
    assert len(header) == 128
    return header + struct.pack(">I", len(tags)) + b"".join(entries) + body
