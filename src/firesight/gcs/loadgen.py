"""A simulated UAV fleet for load tests: ``uavs`` clients, each with its own durable outbox,
posting ``alarms`` alarms in all, each with a unique evidence image, while a probe measures how
quickly the dashboard's list still answers.
"""

from __future__ import annotations

import threading
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

import httpx
import numpy as np

from ..types import Alarm, Detection
from .client import GcsClient

__all__ = ["LoadReport", "run_load", "percentile", "fleet_uav_id", "largest_image", "thumb_load"]


def percentile(values: list[float], q: float) -> float:
    """The ``q``-th percentile (0–100) of ``values`` (NaN when empty)."""
    return float(np.percentile(values, q)) if values else float("nan")


@dataclass
class LoadReport:
    """What a load run measured."""

    uavs: int
    queued: int
    delivered: int
    dead: int
    retries: int
    seconds: float
    upload_latency: list[float] = field(default_factory=list)
    dashboard_latency: list[float] = field(default_factory=list)
    alarm_ids: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.delivered == self.queued and self.dead == 0

    def line(self) -> str:
        ms = 1000.0
        return (f"{self.uavs} UAVs: {self.delivered}/{self.queued} alarms delivered in "
                f"{self.seconds:.1f} s ({self.delivered / max(self.seconds, 1e-9):.0f} alarms/s), "
                f"{self.retries} retries, {self.dead} refused; upload latency (image + alarm) "
                f"p50 {percentile(self.upload_latency, 50) * ms:.1f} ms, "
                f"p95 {percentile(self.upload_latency, 95) * ms:.1f} ms; dashboard list "
                f"p95 {percentile(self.dashboard_latency, 95) * ms:.1f} ms "
                f"({len(self.dashboard_latency)} probes)")


def _fleet_member(k: int, n: int, url: str, token: str, outbox: Path, seed: int,
                  ids: list[str], clients: list[GcsClient], ready: threading.Barrier) -> None:
    rng = np.random.default_rng(seed + k)
    client = GcsClient(url, token, outbox, backoff_min=0.1, backoff_max=2.0)
    clients[k] = client
    ready.wait()
    uav = fleet_uav_id(k)
    for i in range(n):
        img = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
        aid = f"{uav}-{uuid.uuid4().hex[:12]}"
        x, y = float(rng.uniform(-500, 500)), float(rng.uniform(-500, 500))
        det = Detection("fire", i, (10, 8, 20, 16), 200, 0.9, (20.0, 16.0))
        alarm = Alarm(aid, uav, t=1000.0 + i, track_id=i, position=(x, y), position_sigma=4.0,
                      detections=(det,), evidence=(img,), message=f"load test {i}")
        client.send(alarm, uav_position=(x + 20, y - 30, 60.0))
        ids.append(aid)


def fleet_uav_id(k: int) -> str:
    """The vehicle id of simulated UAV ``k``."""
    return f"uav-{k:03d}"


def run_load(url: str, token: str | dict[str, str], uavs: int = 50, alarms: int = 10_000,
             outbox_dir: str | Path = "gcs-load-outboxes", seed: int = 0,
             timeout: float = 600.0) -> LoadReport:
    """Post ``alarms`` alarms from ``uavs`` concurrent simulated UAVs and wait for delivery.

    ``token``: one operator/admin token for all (it may post for any vehicle), or
    ``{uav_id: uav token}`` with a token bound to each :func:`fleet_uav_id` (as real UAVs)."""
    outbox_dir = Path(outbox_dir)
    outbox_dir.mkdir(parents=True, exist_ok=True)
    per = [alarms // uavs + (1 if k < alarms % uavs else 0) for k in range(uavs)]
    ids: list[str] = []
    clients: list[GcsClient] = [None] * uavs  # type: ignore[list-item]
    ready = threading.Barrier(uavs + 1)
    stop = threading.Event()
    dash: list[float] = []

    def probe() -> None:
        with httpx.Client(timeout=30) as h:
            while not stop.is_set():
                t0 = time.perf_counter()
                try:
                    h.get(f"{url.rstrip('/')}/api/v1/alarms", params={"limit": 50})
                    dash.append(time.perf_counter() - t0)
                except httpx.HTTPError:
                    pass
                stop.wait(0.25)

    def tok(k: int) -> str:
        return token if isinstance(token, str) else token[fleet_uav_id(k)]

    threads = [threading.Thread(target=_fleet_member, args=(
        k, per[k], url, tok(k), outbox_dir / f"uav-{k:03d}.outbox", seed, ids, clients, ready))
        for k in range(uavs)]
    for th in threads:
        th.start()
    ready.wait()
    t0 = time.perf_counter()
    pth = threading.Thread(target=probe, daemon=True)
    pth.start()
    for th in threads:
        th.join()
    end = time.monotonic() + timeout
    for c in clients:
        c.flush(max(0.0, end - time.monotonic()))
    seconds = time.perf_counter() - t0
    stop.set()
    pth.join()
    rep = LoadReport(uavs, len(ids), 0, 0, 0, seconds, dashboard_latency=dash, alarm_ids=ids)
    for c in clients:
        rep.delivered += c.stats.delivered
        rep.dead += c.stats.dead
        rep.retries += c.stats.retries
        rep.upload_latency += c.stats.request_latency
        c.close()
    return rep


def largest_image(width: int = 6000, height: int = 6600) -> bytes:
    """A PNG of ``width`` × ``height`` 8-bit RGB (39.6 Mpx, 119 MB decoded: just under the 40 Mpx
    and 128 MiB limits) whose smooth content compresses below the 8 MB upload limit."""
    import cv2

    y = (np.arange(height, dtype=np.uint32)[:, None] // 64) % 256
    x = (np.arange(width, dtype=np.uint32)[None, :] // 64) % 256
    img = np.empty((height, width, 3), np.uint8)
    img[..., 0] = x
    img[..., 1] = y
    img[..., 2] = (x + y) // 2
    ok, buf = cv2.imencode(".png", img, [cv2.IMWRITE_PNG_COMPRESSION, 9])
    if not ok:  # pragma: no cover
        raise RuntimeError("PNG encoding failed")
    return buf.tobytes()


def thumb_load(url: str, token: str, requests: int = 100) -> str:
    """Upload :func:`largest_image`, then fetch its thumbnail with ``requests`` concurrent
    requests; returns a one-line report (measure the server's peak memory outside, e.g.
    ``grep VmHWM /proc/<pid>/status``)."""
    import hashlib
    from concurrent.futures import ThreadPoolExecutor

    data = largest_image()
    sha = hashlib.sha256(data).hexdigest()
    base = url.rstrip("/")
    with httpx.Client(timeout=300) as h:
        r = h.put(f"{base}/api/v1/images/{sha}", content=data,
                  headers={"Authorization": f"Bearer {token}", "Content-Type": "image/png"})
        if r.status_code >= 300:
            return f"upload refused: HTTP {r.status_code} {r.text[:200]}"

    def one(_k: int) -> tuple[int, float]:
        t0 = time.perf_counter()
        with httpx.Client(timeout=300) as c:
            code = c.get(f"{base}/api/v1/images/{sha}", params={"thumb": "true"}).status_code
        return code, time.perf_counter() - t0

    t0 = time.perf_counter()
    with ThreadPoolExecutor(requests) as ex:
        res = list(ex.map(one, range(requests)))
    codes: dict[int, int] = {}
    for c, _ in res:
        codes[c] = codes.get(c, 0) + 1
    return (f"{len(data)} byte PNG 6000×6600 RGB uploaded; {requests} concurrent thumbnail "
            f"requests in {time.perf_counter() - t0:.2f} s, status {codes}, p95 "
            f"{percentile([d for _, d in res], 95) * 1000:.0f} ms")
