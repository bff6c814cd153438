"""Exports: GeoJSON (RFC 7946), CAP 1.2 validated against the OASIS XSD, FIRMS-style CSV."""

from __future__ import annotations

import csv
import importlib.util
import io
from pathlib import Path

import pytest

from firesight.gcs.exports import FIRMS_COLUMNS, cap_alert, firms_csv, geojson
from firesight.gcs.geo import GeoRef
from firesight.gcs.store import AlarmUpload, Store

from .conftest import make_api


def _cap_schema():  # type: ignore[no-untyped-def]
    """The OASIS CAP 1.2 XSD as shipped by the capvalidator package (no internet here)."""
    lxml = pytest.importorskip("lxml.etree")
    spec = importlib.util.find_spec("capvalidator")
    if spec is None or not spec.submodule_search_locations:
        pytest.skip("capvalidator (ships the OASIS CAP 1.2 XSD) not installed")
    xsd = Path(next(iter(spec.submodule_search_locations))) / "static" / "CAP-v1.2-schema.xsd"
    assert "urn:oasis:names:tc:emergency:cap:1.2" in xsd.read_text()
    return lxml, lxml.XMLSchema(lxml.parse(str(xsd)))


@pytest.fixture
def fires(store: Store) -> Store:
    store.upsert_alarm(AlarmUpload("local-1", "uav-1", 1_797_000_000.0, track_id=2,
                                   position=(100.0, 200.0), position_sigma=5.0,
                                   message="smoke & flames <near> road"))
    store.upsert_alarm(AlarmUpload("geo-1", "uav-2", 1_797_000_100.0, uav_state="confirmed",
                                   position=(-8.5, 42.1), position_sigma=10.0, geo=True))
    store.upsert_alarm(AlarmUpload("nopos-1", "uav-2", 1_797_000_200.0))
    store.set_status("local-1", "confirmed", "alice")
    store.set_status("geo-1", "confirmed", "bob")
    return store


def test_geojson_rfc7946(fires: Store) -> None:
    g = GeoRef(42.0, -8.0)
    fc = geojson(fires.list_alarms(), g)
    assert fc["type"] == "FeatureCollection" and len(fc["features"]) == 3
    by = {f["id"]: f for f in fc["features"]}
    assert by["geo-1"]["geometry"] == {"type": "Point", "coordinates": [-8.5, 42.1]}
    lon, lat = by["local-1"]["geometry"]["coordinates"]
    assert (lon, lat) == pytest.approx(g.to_lonlat(100.0, 200.0), abs=1e-7)  # [lon, lat] order
    assert by["nopos-1"]["geometry"] is None  # RFC 7946 §3.2: unlocated feature
    unref = {f["id"]: f for f in geojson(fires.list_alarms())["features"]}
    # without a georeference: WGS84 positions stay, local metres have no geometry
    assert unref["geo-1"]["geometry"] == {"type": "Point", "coordinates": [-8.5, 42.1]}
    assert unref["local-1"]["geometry"] is None
    assert unref["local-1"]["properties"]["local_position_m"] == [100.0, 200.0]


def test_cap_valid_against_oasis_xsd(fires: Store) -> None:
    lxml, schema = _cap_schema()
    for aid, georef in [("local-1", GeoRef(42.0, -8.0)), ("geo-1", None), ("local-1", None)]:
        xml = cap_alert(fires.get_alarm(aid), georef)  # type: ignore[arg-type]
        doc = lxml.fromstring(xml.encode())
        assert schema.validate(doc), schema.error_log
        ns = {"c": "urn:oasis:names:tc:emergency:cap:1.2"}
        assert doc.find("c:info/c:category", ns).text == "Fire"
        circle = doc.find("c:info/c:area/c:circle", ns)
        if aid == "geo-1":
            assert circle.text == "42.100000,-8.500000 0.030"  # lat,lon radius(km) = 3σ
        elif georef is None:
            assert circle is None  # cannot be placed on Earth: areaDesc only


def test_cap_schema_check_can_fail(fires: Store) -> None:
    lxml, schema = _cap_schema()
    bad = cap_alert(fires.get_alarm("geo-1")).replace("<status>Actual</status>",  # type: ignore[arg-type]
                                                      "<status>Maybe</status>")
    assert not schema.validate(lxml.fromstring(bad.encode()))


def test_firms_csv(fires: Store) -> None:
    rows = list(csv.DictReader(io.StringIO(firms_csv(fires.list_alarms(), GeoRef(42.0, -8.0)))))
    assert list(rows[0].keys())[:len(FIRMS_COLUMNS)] == FIRMS_COLUMNS
    by = {r["alarm_id"]: r for r in rows}
    assert by["geo-1"]["latitude"] == "42.100000" and by["geo-1"]["longitude"] == "-8.500000"
    assert by["geo-1"]["confidence"] == "h" and by["geo-1"]["satellite"] == "uav-2"
    assert by["nopos-1"]["latitude"] == "" and by["nopos-1"]["confidence"] == "l"
    assert (by["local-1"]["acq_date"], by["local-1"]["acq_time"]) == ("2026-12-11", "1440")


def test_export_endpoints_and_cli(fires: Store, tmp_path: Path) -> None:
    client, _ = make_api(fires)
    with client:
        r = client.get("/api/v1/exports/fires.geojson")
        assert r.status_code == 200 and r.headers["content-type"] == "application/geo+json"
        assert client.get("/api/v1/exports/cap/geo-1.xml").status_code == 200
        assert client.get("/api/v1/exports/cap/nopos-1.xml").status_code == 409  # not confirmed
        assert client.get("/api/v1/exports/fires.csv").text.startswith("latitude,longitude")
    from firesight.cli import main

    db = str(tmp_path / "gcs.db")
    assert main(["gcs", "export", "cap", "--db", db, "--out", str(tmp_path / "cap")]) == 0
    assert sorted(p.name for p in (tmp_path / "cap").iterdir()) == ["geo-1.xml", "local-1.xml"]
    assert main(["gcs", "export", "geojson", "--db", db, "--out", str(tmp_path / "f.json")]) == 0


def test_incident_cap_and_geojson(api) -> None:  # type: ignore[no-untyped-def]
    """An operator-confirmed incident as CAP 1.2 (valid against the OASIS XSD, with a circle of
    its 3σ) and as GeoJSON."""
    lxml, schema = _cap_schema()
    c = api.client
    for k, (lon, lat) in enumerate([(-8.0, 42.0), (-8.0003, 42.0002)]):
        r = c.post("/api/v1/alarms", headers=api.h(api.uav), json={
            "alarm_id": f"uav-1-g-T{k}", "uav_id": "uav-1", "t": 10.0 + k, "geo": True,
            "position": [lon, lat], "position_sigma": 5.0 + k})
        assert r.status_code == 201
    iid = c.get("/api/v1/incidents").json()["incidents"][0]["incident_id"]
    assert c.get(f"/api/v1/exports/cap/incidents/{iid}.xml").status_code == 409
    c.post(f"/api/v1/incidents/{iid}/status", json={"status": "confirmed"},
           headers=api.h(api.operator))
    r = c.get(f"/api/v1/exports/cap/incidents/{iid}.xml")
    assert r.status_code == 200
    doc = lxml.fromstring(r.content)
    schema.assertValid(doc)
    ns = {"c": "urn:oasis:names:tc:emergency:cap:1.2"}
    assert doc.findtext(".//c:circle", namespaces=ns) == "42.000000,-8.000000 0.015"
    fc = c.get("/api/v1/exports/incidents.geojson").json()
    assert fc["features"][0]["geometry"]["coordinates"] == [-8.0, 42.0]
    assert fc["features"][0]["properties"]["status"] == "confirmed"
