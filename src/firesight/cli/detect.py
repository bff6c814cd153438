"""``firesight detect SOURCE --out DIR``: run one method over a video, folder, camera or stream."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from ..config import Config, load_config
from ..errors import InputError
from ..io.sinks import JsonlSink, MaskSink, Sink, VideoSink
from ..io.sources import Source, open_source
from ..methods.registry import make_detector
from ..pipeline.run import run_detection

__all__ = ["register", "detect"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "detect",
        help="detect fire/smoke in a video, frame folder, camera or stream",
        description="Detect fire (or smoke) in SOURCE and write detections.jsonl, optional "
        "masks/<frame>.png and annotated.mp4 to --out.",
    )
    p.add_argument("source", help="video file, folder of frames, camera index or stream URL")
    p.add_argument("--out", required=True, type=Path, help="output folder (created)")
    p.add_argument("--method", default="colour",
                   help="detection method (see `firesight methods`); default: colour")
    p.add_argument("--config", type=Path, help="TOML file overriding detector settings")
    p.add_argument("--save-masks", action="store_true", help="write masks/<frame>.png")
    p.add_argument("--no-video", action="store_true", help="do not write annotated.mp4")
    p.add_argument("--fps", type=float, default=25.0,
                   help="frame rate of a folder of frames (sets t); default 25")
    p.add_argument("--skip-bad-frames", action="store_true",
                   help="skip undecodable frames of files instead of stopping (always on for "
                   "live streams)")
    p.add_argument("--max-frames", type=int, help="stop after this many frames")
    p.add_argument("--stills", action="store_true",
                   help="the source's images are unrelated photos, not a video: the detector "
                   "is reset before each (no tracking, alarm persistence or hold in time "
                   "carried from one image to the next)")
    p.add_argument("--ir", metavar="THERMAL",
                   help="thermal video, folder or image paired with SOURCE (visible) for "
                   "--method fusion (or ir); 8-bit, 16-bit counts, float °C TIFF or "
                   "colour-mapped. With a thermal method (ir, ir-otsu, ir-plus) and no --ir, "
                   "SOURCE itself is thermal")
    p.add_argument("--calib", type=Path, metavar="FILE",
                   help="calibration TOML with H visible→IR (`firesight calibrate`), for "
                   "--method fusion")
    p.add_argument("--align", choices=["index", "time"], default="index",
                   help="pair visible and thermal frames by index (default; lengths must match) "
                   "or by nearest time stamp")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--gcs", metavar="URL",
                   help="post one alarm per newly alarmed track (with evidence) to this ground "
                   "station, through a durable outbox")
    p.add_argument("--token", help="ground-station upload token (with --gcs)")
    p.add_argument("--uav-id", help="vehicle id in the alarms (default: host name)")
    p.add_argument("--outbox", type=Path,
                   help="outbox file for --gcs (default: OUT/gcs-outbox.sqlite)")
    p.add_argument("--gcs-wait", type=float, default=15.0, metavar="S",
                   help="at the end, wait up to S seconds for the ground station to acknowledge "
                   "queued alarms (the rest stay in the outbox for the next run); default 15")
    p.add_argument("--mavlink", metavar="URL",
                   help="also announce alarms as MAVLink (STATUSTEXT, CAMERA_TRACKING_GEO_STATUS, "
                   "CAMERA_IMAGE_CAPTURED, HEARTBEAT), e.g. udpout:127.0.0.1:14550")
    p.add_argument("--origin", metavar="LAT,LON",
                   help="WGS84 origin of the local (east, north) frame: alarm positions are sent "
                   "to --gcs as lat/lon")
    p.add_argument("--mavlink-key", metavar="FILE",
                   help="MAVLink 2 signing key (64 hex digits) shared with the ground station; "
                   "the station ingests only signed messages")
    p.add_argument("--mavlink-system", type=int, default=1, metavar="ID",
                   help="MAVLink system id of this vehicle (default 1)")
    p.set_defaults(func=detect)


def detect(args: argparse.Namespace) -> int:
    config = load_config(args.config)
    if args.calib is not None:
        config = dataclasses.replace(
            config, fusion=dataclasses.replace(config.fusion, calibration=str(args.calib)))
    detector = make_detector(args.method, config)
    source = _open_source(args, config, detector.modality)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    sinks: list[Sink] = [JsonlSink(out / "detections.jsonl")]
    if args.save_masks:
        sinks.append(MaskSink(out / "masks"))
    if not args.no_video:
        sinks.append(VideoSink(out / "annotated.mp4", fps=source.fps))
    if args.gcs:
        from ..errors import InputError
        from ..gcs.sink import gcs_sink

        if not args.token:
            raise InputError("--token", "--gcs needs an upload token")
        from ..gcs.geo import parse_georef

        sinks.append(gcs_sink(args.gcs, args.token, args.outbox or out / "gcs-outbox.sqlite",
                              args.uav_id, config.alarm.min_area, args.gcs_wait,
                              georef=parse_georef(args.origin)))
    if args.mavlink:
        from ..gcs.mavlink import MavlinkEmitter, read_key
        from ..gcs.sink import AlarmSink

        key = read_key(args.mavlink_key) if args.mavlink_key else None
        from ..gcs.geo import parse_georef

        emitter = MavlinkEmitter(args.mavlink, system_id=args.mavlink_system, key=key,
                                 georef=parse_georef(args.origin))
        emitter.start_heartbeat()
        sinks.append(AlarmSink(emitter, args.uav_id, config.alarm.min_area,
                               on_close=emitter.close))
    summary = run_detection(source, detector, sinks, progress=not args.no_progress,
                            max_frames=args.max_frames, stills=args.stills)
    print(summary.line())
    if detector.needs_motion and summary.frames <= summary.sequences:  # also with --stills
        print(f"note: method {args.method!r} compares each frame with the previous one; a "
              "single still (or one frame per sequence) has no motion evidence, so nothing is "
              "detected by construction — for stills use "
              + ("ir-otsu or ir-plus" if detector.modality == "thermal" else
                 "colour or a rule:<name> method"), file=sys.stderr)
    print(f"outputs in {out}/")
    return 130 if summary.interrupted else 0


def _open_source(args: argparse.Namespace, config: Config, modality: str = "visible") -> Source:
    """SOURCE as given; paired with ``--ir``; opened as thermal for a thermal method (``ir``,
    ``ir-otsu``, ``ir-plus``: ``Detector.modality == "thermal"``)."""
    ir = getattr(args, "ir", None)
    if args.method == "fusion" and not ir:
        raise InputError("--ir", "method fusion needs a thermal source (--ir THERMAL) and a "
                         "calibration (--calib FILE)")
    if ir or modality == "thermal":
        from ..ir.thermal import PairedSource, open_thermal

        pal = config.ir.palette
        if not ir:
            if not Path(args.source).exists():  # camera / stream: RGB frames, grey or palette
                return open_source(args.source, fps=args.fps, skip_bad=args.skip_bad_frames)
            return open_thermal(args.source, fps=args.fps, palette=pal,
                                skip_bad=args.skip_bad_frames)
        visible = open_source(args.source, fps=args.fps, skip_bad=args.skip_bad_frames)
        thermal = open_thermal(ir, fps=args.fps, palette=pal, skip_bad=args.skip_bad_frames)
        return PairedSource(visible, thermal, align=args.align)
    return open_source(args.source, fps=args.fps, skip_bad=args.skip_bad_frames)
