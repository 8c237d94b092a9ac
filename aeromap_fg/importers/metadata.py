"""Photo metadata: EXIF (GPS, capture time, focal length) and the XMP packet, read and written.

EXIF is read and written with Pillow (``PIL.Image.getexif``, ``Image.Exif``), a maintained
library the package already has through matplotlib. The XMP packet is taken from the JPEG
by Pillow (``Image.info["xmp"]``) and parsed with the standard library's ElementTree:
Pillow's own ``getxmp()`` needs defusedxml and drops the namespaces (so a DJI tag and
another maker's tag of the same name could not be told apart), and python-xmp-toolkit
needs the Exempi C library. Parsing is namespace-aware and accepts a tag as an
attribute of ``rdf:Description`` (as DJI writes them) or as a child element.
"""

from __future__ import annotations

import datetime as dt
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

from aeromap_fg.errors import InputError

DJI_NS = "http://www.dji.com/drone-dji/1.0/"
XMP_NS = {"x": "adobe:ns:meta/", "rdf": "http://www.w3.org/1999/02/22-rdf-syntax-ns#", "drone-dji": DJI_NS}

# EXIF tag numbers (CIPA DC-008)
_GPS_IFD, _EXIF_IFD = 0x8825, 0x8769
_MAKE, _MODEL = 0x010F, 0x0110
_DATETIME_ORIGINAL, _OFFSET_TIME_ORIGINAL, _SUBSEC_ORIGINAL = 0x9003, 0x9011, 0x9291
_FOCAL_LENGTH, _FOCAL_35MM = 0x920A, 0xA405
_FOCAL_PLANE_XRES, _FOCAL_PLANE_YRES, _FOCAL_PLANE_UNIT = 0xA20E, 0xA20F, 0xA210
_PIXEL_X, _PIXEL_Y = 0xA002, 0xA003
_GPS_LAT_REF, _GPS_LAT, _GPS_LON_REF, _GPS_LON, _GPS_ALT_REF, _GPS_ALT = 1, 2, 3, 4, 5, 6
_GPS_IMG_DIRECTION_REF, _GPS_IMG_DIRECTION = 16, 17


@dataclass
class PhotoMetadata:
    """What the importers use from one photo; None where the photo lacks the field."""

    path: Path
    width: int
    height: int
    make: str | None = None
    model: str | None = None
    lat: float | None = None
    lon: float | None = None
    gps_altitude: float | None = None  # EXIF GPSAltitude (datum unknown: the user says, --height-datum)
    time_utc: dt.datetime | None = None  # aware when the photo gives an offset, else naive
    has_subseconds: bool = False
    focal_length_mm: float | None = None
    focal_35mm: float | None = None
    focal_plane_px_per_mm: tuple[float, float] | None = None
    image_direction_deg: float | None = None  # EXIF GPSImgDirection (true or magnetic: GPSImgDirectionRef)
    image_direction_ref: str | None = None
    xmp: dict[str, str] = field(default_factory=dict)  # "{namespace}LocalName" -> text

    def tag(self, ns: str, name: str) -> str | None:
        """The text of XMP property ``name`` in namespace ``ns``, None when absent."""
        return self.xmp.get(f"{{{ns}}}{name}")


def _ratio(v) -> float:
    if isinstance(v, tuple) and len(v) == 2:  # (num, den) as some writers leave them
        return float(v[0]) / float(v[1])
    return float(v)


def _dms(v) -> float:
    d, m, s = (_ratio(x) for x in v)
    return d + m / 60.0 + s / 3600.0


def _text(v) -> str | None:
    if v is None:
        return None
    if isinstance(v, bytes):
        v = v.decode("ascii", "replace")
    v = str(v).strip("\x00 ").strip()
    return v or None


def parse_xmp(packet: bytes | str | None, where: str) -> dict[str, str]:
    """Every simple property of an XMP packet as {"{ns}Name": text}; a broken packet is an error."""
    if not packet:
        return {}
    if isinstance(packet, str):
        packet = packet.encode("utf-8")
    start = packet.find(b"<x:xmpmeta")
    end = packet.rfind(b"</x:xmpmeta>")
    if start < 0 or end < 0:
        start, end = packet.find(b"<rdf:RDF"), packet.rfind(b"</rdf:RDF>")
        if start < 0 or end < 0:
            raise InputError(f"{where}: XMP packet has no x:xmpmeta or rdf:RDF element")
        end += len(b"</rdf:RDF>")
    else:
        end += len(b"</x:xmpmeta>")
    try:
        root = ET.fromstring(packet[start:end])
    except ET.ParseError as exc:
        raise InputError(f"{where}: unparsable XMP packet ({exc})") from None
    out: dict[str, str] = {}
    for desc in root.iter(f"{{{XMP_NS['rdf']}}}Description"):
        for k, v in desc.attrib.items():
            out.setdefault(k, v.strip())
        for child in desc:
            if child.text and child.text.strip() and len(child) == 0:
                out.setdefault(child.tag, child.text.strip())
    return out


def _capture_time(exif_ifd: dict, where: str) -> tuple[dt.datetime | None, bool]:
    raw = _text(exif_ifd.get(_DATETIME_ORIGINAL))
    if raw is None:
        return None, False
    try:
        t = dt.datetime.strptime(raw[:19], "%Y:%m:%d %H:%M:%S")
    except ValueError:
        raise InputError(f"{where}: EXIF DateTimeOriginal {raw!r} is not 'YYYY:MM:DD HH:MM:SS'") from None
    sub = _text(exif_ifd.get(_SUBSEC_ORIGINAL))
    has_sub = False
    if sub:
        digits = "".join(c for c in sub if c.isdigit())
        if not digits:
            raise InputError(f"{where}: EXIF SubSecTimeOriginal {sub!r} is not a digit string")
        # SubSecTime is the decimal fraction's digits: "25" = 0.25 s, "250" = 0.250 s
        t += dt.timedelta(seconds=int(digits) / 10 ** len(digits))
        has_sub = True
    off = _text(exif_ifd.get(_OFFSET_TIME_ORIGINAL))
    if off:
        try:
            sign = -1 if off[0] == "-" else 1
            hh, mm = off.lstrip("+-").split(":")
            t = t.replace(tzinfo=dt.timezone(sign * dt.timedelta(hours=int(hh), minutes=int(mm))))
        except (ValueError, IndexError):
            raise InputError(f"{where}: EXIF OffsetTimeOriginal {off!r} is not '+HH:MM'") from None
    return t, has_sub


def read_photo_metadata(path: str | Path) -> PhotoMetadata:
    """EXIF + XMP of one JPEG; InputError naming the file for an unreadable image."""
    from PIL import Image, UnidentifiedImageError

    path = Path(path)
    try:
        with Image.open(path) as im:
            width, height = im.size
            exif = im.getexif()
            xmp_raw = im.info.get("xmp")
            gps = dict(exif.get_ifd(_GPS_IFD))
            ex = dict(exif.get_ifd(_EXIF_IFD))
    except (UnidentifiedImageError, OSError) as exc:
        raise InputError(f"{path}: not a readable image ({exc})") from None
    md = PhotoMetadata(path=path, width=int(width), height=int(height), make=_text(exif.get(_MAKE)), model=_text(exif.get(_MODEL)))
    try:
        if _GPS_LAT in gps and _GPS_LON in gps:
            lat, lon = _dms(gps[_GPS_LAT]), _dms(gps[_GPS_LON])
            if (_text(gps.get(_GPS_LAT_REF)) or "N").upper().startswith("S"):
                lat = -lat
            if (_text(gps.get(_GPS_LON_REF)) or "E").upper().startswith("W"):
                lon = -lon
            md.lat, md.lon = lat, lon
        if _GPS_ALT in gps:
            alt = _ratio(gps[_GPS_ALT])
            ref = gps.get(_GPS_ALT_REF, 0)
            ref = ref[0] if isinstance(ref, (bytes, bytearray)) and ref else ref
            md.gps_altitude = -alt if int(ref or 0) == 1 else alt  # 1 = below the reference
        if _GPS_IMG_DIRECTION in gps:
            md.image_direction_deg = _ratio(gps[_GPS_IMG_DIRECTION])
            md.image_direction_ref = _text(gps.get(_GPS_IMG_DIRECTION_REF)) or "T"
        if _FOCAL_LENGTH in ex:
            md.focal_length_mm = _ratio(ex[_FOCAL_LENGTH])
        if _FOCAL_35MM in ex and int(ex[_FOCAL_35MM]) > 0:
            md.focal_35mm = float(ex[_FOCAL_35MM])
        if _FOCAL_PLANE_XRES in ex and _FOCAL_PLANE_YRES in ex:
            unit = int(ex.get(_FOCAL_PLANE_UNIT, 2))
            mm = {2: 25.4, 3: 10.0, 4: 1.0, 5: 0.001}.get(unit)
            if mm:
                md.focal_plane_px_per_mm = (_ratio(ex[_FOCAL_PLANE_XRES]) / mm, _ratio(ex[_FOCAL_PLANE_YRES]) / mm)
    except (TypeError, ValueError, ZeroDivisionError, IndexError) as exc:
        raise InputError(f"{path}: malformed EXIF GPS or focal-length tag ({exc})") from None
    md.time_utc, md.has_subseconds = _capture_time(ex, str(path))
    md.xmp = parse_xmp(xmp_raw, str(path))
    return md


def xmp_number(md: PhotoMetadata, ns: str, name: str) -> float | None:
    """A numeric XMP tag ("+12.30" as DJI writes them), None when absent; an error when not a number."""
    raw = md.tag(ns, name)
    if raw is None:
        return None
    try:
        return float(raw)
    except ValueError:
        raise InputError(f"{md.path}: XMP {name} {raw!r} is not a number") from None


# ------------------------------------------------------------------------------ writing (simulator)
def _rational(x: float, den: int = 1_000_000):
    from PIL.TiffImagePlugin import IFDRational

    f = Fraction(round(float(x) * den), den)
    return IFDRational(f.numerator, f.denominator)


def _to_dms(value: float):
    value = abs(float(value))
    d = int(value)
    m = int((value - d) * 60)
    s = (value - d - m / 60.0) * 3600.0
    return (_rational(d, 1), _rational(m, 1), _rational(s, 1_000_000))


def build_exif(*, make: str, model: str, lat: float | None, lon: float | None, altitude: float, time: dt.datetime,
               focal_length_mm: float | None = None, focal_35mm: int | None = None,
               focal_plane_px_per_mm: float | None = None, width: int | None = None,
               height: int | None = None) -> "Image.Exif":  # noqa: F821
    """A Pillow ``Image.Exif`` with the tags a drone camera writes (GPS, time with sub-seconds, focal length)."""
    from PIL import Image

    exif = Image.Exif()
    exif[_MAKE] = make
    exif[_MODEL] = model
    if lat is not None and lon is not None:  # None: a photo without a fix (the importers' refusal is tested)
        gps = exif.get_ifd(_GPS_IFD)
        gps[0] = b"\x02\x03\x00\x00"  # GPSVersionID 2.3
        gps[_GPS_LAT_REF] = "N" if lat >= 0 else "S"
        gps[_GPS_LAT] = _to_dms(lat)
        gps[_GPS_LON_REF] = "E" if lon >= 0 else "W"
        gps[_GPS_LON] = _to_dms(lon)
        gps[_GPS_ALT_REF] = 0 if altitude >= 0 else 1
        gps[_GPS_ALT] = _rational(abs(altitude), 1000)
    ex = exif.get_ifd(_EXIF_IFD)
    local = time.replace(tzinfo=None)
    ex[_DATETIME_ORIGINAL] = local.strftime("%Y:%m:%d %H:%M:%S")
    ex[_SUBSEC_ORIGINAL] = f"{local.microsecond // 1000:03d}"
    if time.tzinfo is not None:
        off = time.utcoffset().total_seconds() / 60
        ex[_OFFSET_TIME_ORIGINAL] = f"{'+' if off >= 0 else '-'}{int(abs(off)) // 60:02d}:{int(abs(off)) % 60:02d}"
    if focal_length_mm is not None:
        ex[_FOCAL_LENGTH] = _rational(focal_length_mm, 1_000_000)
    if focal_35mm is not None:
        ex[_FOCAL_35MM] = int(focal_35mm)
    if focal_plane_px_per_mm is not None:
        ex[_FOCAL_PLANE_UNIT] = 4  # mm
        ex[_FOCAL_PLANE_XRES] = _rational(focal_plane_px_per_mm, 1000)
        ex[_FOCAL_PLANE_YRES] = _rational(focal_plane_px_per_mm, 1000)
    if width is not None and height is not None:
        ex[_PIXEL_X], ex[_PIXEL_Y] = int(width), int(height)
    return exif


def build_dji_xmp(tags: dict[str, float | str]) -> bytes:
    """An XMP packet with ``drone-dji:`` attributes, formatted as DJI does (signed, six decimals as on current models)."""
    from xml.sax.saxutils import quoteattr

    def fmt(v):
        return f"{v:+.6f}" if isinstance(v, float) else str(v)

    attrs = "\n    ".join(f"drone-dji:{k}={quoteattr(fmt(v))}" for k, v in tags.items())
    return (
        '<?xpacket begin="\ufeff" id="W5M0MpCehiHzreSzNTczkc9d"?>\n'
        '<x:xmpmeta xmlns:x="adobe:ns:meta/">\n <rdf:RDF xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#">\n'
        f'  <rdf:Description rdf:about="" xmlns:drone-dji="{DJI_NS}"\n    {attrs}/>\n'
        ' </rdf:RDF>\n</x:xmpmeta>\n<?xpacket end="w"?>'
    ).encode("utf-8")
