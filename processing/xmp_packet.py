"""An XMP packet (ISO 16684-1) with the provenance of a restored master, for the TIFF's
XMLPacket tag (700): title, creator, identifier, description, creating software and date, and
the still camera that captured it (tiff:Make, tiff:Model, exifEX:BodySerialNumber of CIPA
DC-010) with its own capture time (exif:DateTimeOriginal)."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime
from xml.sax.saxutils import escape

XMP_TAG = 700


@dataclass(frozen=True)
class CameraRecord:
    """The capturing camera as it reported itself; empty fields are left out."""

    make: str = ""
    model: str = ""
    serial: str = ""
    captured: str = ""  # its own capture time, ISO 8601


def _camera_xml(camera: CameraRecord | None) -> str:
    if camera is None:
        return ""
    return "".join(f"<{tag}>{escape(value)}</{tag}>" for tag, value in (
        ("tiff:Make", camera.make), ("tiff:Model", camera.model),
        ("exifEX:BodySerialNumber", camera.serial),
        ("exif:DateTimeOriginal", camera.captured)) if value)


def xmp_packet(*, title: str, identifier: str, description: str, software: str,
               created: datetime, creator: str | None = None,
               camera: CameraRecord | None = None) -> bytes:
    """The packet as UTF-8 bytes."""
    def alt(text: str) -> str:
        return f'<rdf:Alt><rdf:li xml:lang="x-default">{escape(text)}</rdf:li></rdf:Alt>'
    creator_xml = (f"<dc:creator><rdf:Seq><rdf:li>{escape(creator)}</rdf:li></rdf:Seq>"
                   "</dc:creator>") if creator else ""
    return (
        '<?xpacket begin="\ufeff" id="W5M0MpCehiHzreSzNTczkc9d"?>'
        '<x:xmpmeta xmlns:x="adobe:ns:meta/">'
        '<rdf:RDF xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#">'
        '<rdf:Description rdf:about="" xmlns:dc="http://purl.org/dc/elements/1.1/" '
        'xmlns:xmp="http://ns.adobe.com/xap/1.0/" xmlns:tiff="http://ns.adobe.com/tiff/1.0/" '
        'xmlns:exif="http://ns.adobe.com/exif/1.0/" xmlns:exifEX="http://cipa.jp/exif/1.0/">'
        f"<dc:title>{alt(title)}</dc:title>"
        f"<dc:description>{alt(description)}</dc:description>"
        f"<dc:identifier>{escape(identifier)}</dc:identifier>"
        f"{creator_xml}"
        f"<xmp:CreatorTool>{escape(software)}</xmp:CreatorTool>"
        f"<xmp:CreateDate>{created.isoformat(timespec='seconds')}</xmp:CreateDate>"
        f"{_camera_xml(camera)}"
        "</rdf:Description></rdf:RDF></x:xmpmeta>"
        '<?xpacket end="r"?>'
    ).encode()
