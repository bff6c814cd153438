"""``firesight gcs``: the ground station — ``serve``, ``token create|list|revoke``, ``export``,
and ``load`` (a simulated UAV fleet for load tests)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

__all__ = ["register"]

DEFAULT_DB = "firesight-gcs.db"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("gcs", help="ground station: alarm server, dashboard, tokens, exports",
                       description="The ground station: HTTP API + live dashboard backed by SQL.")
    gsub = p.add_subparsers(dest="gcs_command", metavar="ACTION")
    gsub.required = True

    s = gsub.add_parser("serve", help="run the ground station (API, dashboard, MAVLink ingest)")
    _db(s)
    s.add_argument("--host", default="127.0.0.1", help="listen address (default 127.0.0.1)")
    s.add_argument("--port", type=int, default=8600, help="listen port (default 8600)")
    s.add_argument("--images", help="evidence image folder (default: <db>.images/)")
    s.add_argument("--max-image-mb", type=float, default=8.0, help="largest image (default 8)")
    s.add_argument("--private", action="store_true",
                   help="reads need a viewer token too (default: reads are public)")
    s.add_argument("--mavlink", action="append", default=[], metavar="URL",
                   help="ingest a MAVLink stream, e.g. udpin:127.0.0.1:14550 (repeatable); "
                   "needs --mavlink-key and --mavlink-system")
    s.add_argument("--mavlink-key", metavar="FILE",
                   help="MAVLink 2 signing key: a file of 64 hex digits (openssl rand -hex 32); "
                   "only messages signed with it are ingested")
    s.add_argument("--mavlink-system", action="append", type=int, default=[], metavar="ID",
                   help="MAVLink system id to accept (repeatable)")
    s.add_argument("--allowed-host", action="append", default=None, metavar="NAME",
                   help="Host header to answer (repeatable; '*' for any). Default: localhost, "
                   "127.0.0.1, ::1 and --host")
    s.add_argument("--tiles", default=None, metavar="URL",
                   help="map tile URL template with {z}/{x}/{y} (default: OpenStreetMap's), "
                   "or 'none' for the built-in offline layer only")
    s.add_argument("--tiles-attribution", default=None, help="attribution shown on the map")
    s.add_argument("--origin", metavar="LAT,LON",
                   help="WGS84 origin of local (east, north) coordinates, for maps/exports")
    s.add_argument("--notify", action="append", default=[], metavar="APPRISE_URL",
                   help="send alarms to phones through an Apprise URL (repeatable)")
    s.add_argument("--notify-interval", type=float, default=300.0,
                   help="at most one notification per fire per this many seconds (default 300)")
    s.set_defaults(func=_serve)

    t = gsub.add_parser("token", help="manage access tokens (stored hashed)")
    tsub = t.add_subparsers(dest="token_command", metavar="ACTION")
    tsub.required = True
    tc = tsub.add_parser("create", help="create a token and print it once")
    tc.add_argument("name")
    tc.add_argument("--role", default="uav", choices=["viewer", "uav", "operator", "admin"],
                    help="viewer: read; uav: + upload; operator: + confirm/dismiss (default uav)")
    tc.add_argument("--uav-id", help="the one vehicle a uav token may post as (default: NAME)")
    _db(tc)
    tc.set_defaults(func=_token_create)
    tl = tsub.add_parser("list", help="list token names and roles")
    _db(tl)
    tl.set_defaults(func=_token_list)
    tr = tsub.add_parser("revoke", help="delete a token")
    tr.add_argument("name")
    _db(tr)
    tr.set_defaults(func=_token_revoke)

    e = gsub.add_parser("export", help="export fires: geojson, csv (FIRMS-style) or cap")
    e.add_argument("format", choices=["geojson", "csv", "cap"])
    _db(e)
    e.add_argument("--out", type=Path, help="file (geojson/csv) or folder (cap); default stdout")
    e.add_argument("--origin", metavar="LAT,LON", help="origin of local coordinates")
    e.set_defaults(func=_export)

    ld = gsub.add_parser("load", help="simulate a fleet of UAVs posting alarms (load test)")
    ld.add_argument("--url", default="http://127.0.0.1:8600")
    ld.add_argument("--token", help="one operator/admin token for the whole fleet")
    ld.add_argument("--db", help="create one bound uav token per simulated UAV in this store "
                    "(the station's SQLite file or postgresql:// URL) instead of --token")
    ld.add_argument("--uavs", type=int, default=50)
    ld.add_argument("--alarms", type=int, default=10_000, help="total alarms over all UAVs")
    ld.add_argument("--outbox-dir", type=Path, default=Path("gcs-load-outboxes"))
    ld.set_defaults(func=_load)

    th = gsub.add_parser("thumb-load", help="upload the largest accepted image and fetch its "
                         "thumbnail with many concurrent requests (memory probe)")
    th.add_argument("--url", default="http://127.0.0.1:8600")
    th.add_argument("--token", required=True, help="a uav (or stronger) token")
    th.add_argument("--requests", type=int, default=100)
    th.set_defaults(func=_thumb_load)


def _db(p: argparse.ArgumentParser) -> None:
    p.add_argument("--db", default=DEFAULT_DB,
                   help=f"SQLite file or postgresql:// URL (default {DEFAULT_DB})")


def _serve(args: argparse.Namespace) -> int:
    from ..gcs.geo import parse_georef
    from ..gcs.mavlink import read_key
    from ..gcs.server import DEFAULT_TILES, ServerSettings, serve

    serve(ServerSettings(
        db=args.db, host=args.host, port=args.port, image_dir=args.images,
        max_image_bytes=int(args.max_image_mb * 1024 * 1024),
        read_access="token" if args.private else "public", mavlink=list(args.mavlink),
        mavlink_key=read_key(args.mavlink_key) if args.mavlink_key else None,
        mavlink_systems=list(args.mavlink_system),
        georef=parse_georef(args.origin), notify_urls=list(args.notify),
        notify_interval_s=args.notify_interval, allowed_hosts=args.allowed_host,
        tiles=args.tiles or DEFAULT_TILES,
        tiles_attribution=args.tiles_attribution or "© OpenStreetMap contributors"))
    return 0


def _token_create(args: argparse.Namespace) -> int:
    from ..gcs.store import Store

    store = Store(args.db)
    print(store.create_token(args.name, args.role, args.uav_id))
    store.close()
    return 0


def _token_list(args: argparse.Namespace) -> int:
    from ..gcs.store import Store

    store = Store(args.db)
    for t in store.list_tokens():
        print(f"{t['name']}\t{t['role']}" + (f"\t{t['uav_id']}" if t["uav_id"] else ""))
    store.close()
    return 0


def _token_revoke(args: argparse.Namespace) -> int:
    from ..gcs.store import Store

    store = Store(args.db)
    ok = store.revoke_token(args.name)
    store.close()
    print("revoked (a running station stops accepting it within 5 s)" if ok
          else f"no token {args.name!r}")
    return 0 if ok else 1


def _export(args: argparse.Namespace) -> int:
    from ..gcs.exports import cap_alert, firms_csv, geojson
    from ..gcs.geo import parse_georef
    from ..gcs.store import Store

    store = Store(args.db)
    geo = parse_georef(args.origin)
    alarms = store.list_alarms(limit=10**9)
    if args.format == "cap":
        confirmed = [store.get_alarm(a["alarm_id"]) for a in alarms if a["status"] == "confirmed"]
        if args.out is None:
            for a in confirmed:
                sys.stdout.write(cap_alert(a, geo) + "\n")
        else:
            args.out.mkdir(parents=True, exist_ok=True)
            for a in confirmed:
                (args.out / f"{a['alarm_id']}.xml").write_text(cap_alert(a, geo), "utf-8")
            print(f"{len(confirmed)} CAP alerts in {args.out}/")
    else:
        text = json.dumps(geojson(alarms, geo), indent=1) if args.format == "geojson" \
            else firms_csv(alarms, geo)
        if args.out is None:
            sys.stdout.write(text)
        else:
            args.out.write_text(text, "utf-8")
    store.close()
    return 0


def _load(args: argparse.Namespace) -> int:
    from ..errors import InputError
    from ..gcs.loadgen import run_load

    token: str | dict[str, str]
    if args.db:
        from ..gcs.loadgen import fleet_uav_id
        from ..gcs.store import Store

        store = Store(args.db)
        names = {t["name"] for t in store.list_tokens()}
        token = {}
        for k in range(args.uavs):
            uav = fleet_uav_id(k)
            if f"load-{uav}" in names:
                store.revoke_token(f"load-{uav}")
            token[uav] = store.create_token(f"load-{uav}", "uav", uav_id=uav)
        store.close()
    elif args.token:
        token = args.token
    else:
        raise InputError("--token", "give --token (operator) or --db (per-UAV tokens)")
    report = run_load(args.url, token, uavs=args.uavs, alarms=args.alarms,
                      outbox_dir=args.outbox_dir)
    print(report.line())
    return 0 if report.ok else 1


def _thumb_load(args: argparse.Namespace) -> int:
    from ..gcs.loadgen import thumb_load

    print(thumb_load(args.url, args.token, args.requests))
    return 0
