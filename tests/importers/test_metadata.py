"""EXIF and XMP reading: hemispheres, altitude below the reference, sub-seconds, XMP attribute and element forms."""

from __future__ import annotations

import datetime as dt

import numpy as np
import pytest

from aeromap_fg.errors import InputError
from aeromap_fg.flight import Camera
from aeromap_fg.importers.metadata import DJI_NS, build_exif, parse_xmp, read_photo_metadata


def _jpeg(path, exif=None, xmp=None):
    from PIL import Image

    kw = {}
    if exif is not None:
        kw["exif"] = exif
    if xmp is not None:
        kw["xmp"] = xmp
    Image.fromarray(np.zeros((8, 12, 3), np.uint8)).save(path, "JPEG", **kw)
    return path


def test_southern_western_hemisphere_and_below_sea_level(tmp_path):
    t = dt.datetime(2026, 1, 2, 3, 4, 5, 678000, tzinfo=dt.timezone(dt.timedelta(hours=-3)))
    exif = build_exif(make="X", model="Y", lat=-33.912345678, lon=-70.654321987, altitude=-12.345, time=t)
    md = read_photo_metadata(_jpeg(tmp_path / "a.jpg", exif))
    assert md.lat == pytest.approx(-33.912345678, abs=1e-9) and md.lon == pytest.approx(-70.654321987, abs=1e-9)
    assert md.gps_altitude == pytest.approx(-12.345, abs=1e-3)
    assert md.time_utc == t and md.has_subseconds
    assert (md.width, md.height) == (12, 8)


def test_subseconds_are_a_decimal_fraction(tmp_path):
    from PIL import Image

    exif = Image.Exif()
    ifd = exif.get_ifd(0x8769)
    ifd[0x9003] = "2026:01:02 03:04:05"
    ifd[0x9291] = "25"  # 0.25 s, not 25 ms
    md = read_photo_metadata(_jpeg(tmp_path / "a.jpg", exif))
    assert md.time_utc == dt.datetime(2026, 1, 2, 3, 4, 5, 250000) and md.lat is None


def test_xmp_attribute_and_element_forms():
    attr = (b'<x:xmpmeta xmlns:x="adobe:ns:meta/"><rdf:RDF xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#">'
            b'<rdf:Description xmlns:drone-dji="http://www.dji.com/drone-dji/1.0/" drone-dji:GimbalYawDegree="-12.50"/>'
            b"</rdf:RDF></x:xmpmeta>")  # fmt: skip
    elem = (b'<?xpacket begin=""?><x:xmpmeta xmlns:x="adobe:ns:meta/"><rdf:RDF xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#">'
            b'<rdf:Description xmlns:drone-dji="http://www.dji.com/drone-dji/1.0/"><drone-dji:GimbalYawDegree>+7.25'
            b"</drone-dji:GimbalYawDegree></rdf:Description></rdf:RDF></x:xmpmeta><?xpacket end=\"w\"?>")  # fmt: skip
    assert parse_xmp(attr, "a")[f"{{{DJI_NS}}}GimbalYawDegree"] == "-12.50"
    assert parse_xmp(elem, "b")[f"{{{DJI_NS}}}GimbalYawDegree"] == "+7.25"
    # another maker's tag of the same name is not DJI's
    other = attr.replace(b"http://www.dji.com/drone-dji/1.0/", b"http://example.com/other/")
    assert f"{{{DJI_NS}}}GimbalYawDegree" not in parse_xmp(other, "c")


def test_broken_xmp_names_the_file(tmp_path):
    with pytest.raises(InputError, match="photo.jpg: unparsable XMP"):
        parse_xmp(b'<x:xmpmeta xmlns:x="adobe:ns:meta/"><rdf:RDF></x:xmpmeta>', str(tmp_path / "photo.jpg"))


def test_non_numeric_dji_tag_names_the_field(tmp_path, small_site):
    from aeromap_fg.importers.photos import import_photos
    from aeromap_fg.sim.photos import SIM_EPOCH, write_photo

    d = tmp_path / "p"
    d.mkdir()
    write_photo(d / "A.JPG", np.zeros((8, 12, 3), np.uint8), lat=47.3769, lon=8.5417, absolute_altitude=540.0,
                relative_altitude=80.0, time=SIM_EPOCH, camera_ypr_deg=(0, -90, 0), extra_xmp={"GimbalYawDegree": "north"},
                camera=Camera(12, 8, np.array([[10.0, 0, 5.5], [0, 10.0, 3.5], [0, 0, 1]])))
    with pytest.raises(InputError, match=r"A.JPG: XMP GimbalYawDegree 'north' is not a number"):
        import_photos(d, small_site, tmp_path / "f", height_datum="ellipsoid")


def test_not_an_image(tmp_path):
    (tmp_path / "x.jpg").write_text("hello")
    with pytest.raises(InputError, match="x.jpg: not a readable image"):
        read_photo_metadata(tmp_path / "x.jpg")
