"""Fixtures of the ground-station tests: stores (SQLite; PostgreSQL started by the suite), an
in-process API client with tokens, and a real server process that can be killed and restarted.
Only loopback addresses are used."""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import httpx
import numpy as np
import pytest

from firesight.gcs.images import encode_jpeg
from firesight.gcs.store import Store

ARTIFACTS = Path(__file__).with_name("artifacts")
CLI = [sys.executable, "-c", "import sys; from firesight.cli import main; sys.exit(main())"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def jpeg(seed: int = 0, h: int = 48, w: int = 64) -> bytes:
    rng = np.random.default_rng(seed)
    return encode_jpeg(rng.integers(0, 256, (h, w, 3), dtype=np.uint8))


@pytest.fixture
def store(tmp_path: Path) -> Store:
    s = Store(tmp_path / "gcs.db")
    yield s
    s.close()


@dataclass
class Api:
    client: object
    store: Store
    uav: str
    operator: str
    viewer: str

    def h(self, token: str) -> dict[str, str]:
        return {"Authorization": f"Bearer {token}"}


def make_api(store: Store, **settings: object) -> tuple[object, Api]:
    from fastapi.testclient import TestClient

    from firesight.gcs.server import ServerSettings, create_app

    settings.setdefault("allowed_hosts", ["testserver", "localhost", "127.0.0.1"])
    app = create_app(store, ServerSettings(**settings))  # type: ignore[arg-type]
    client = TestClient(app)
    api = Api(client, store, store.create_token("uav1", "uav", uav_id="uav-1"),
              store.create_token("op1", "operator"), store.create_token("view1", "viewer"))
    return client, api


@pytest.fixture
def api(store: Store) -> Api:
    client, a = make_api(store)
    with client:  # runs the lifespan
        yield a


@dataclass
class LiveServer:
    db: Path
    port: int
    uav: str
    operator: str
    proc: subprocess.Popen | None = None
    extra: tuple[str, ...] = ()

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def start(self) -> None:
        self.proc = subprocess.Popen(
            [*CLI, "gcs", "serve", "--db", str(self.db), "--port", str(self.port), *self.extra],
            stdout=subprocess.DEVNULL, stderr=open(self.db.with_suffix(".log"), "ab"))
        end = time.monotonic() + 30
        while time.monotonic() < end:
            try:
                if httpx.get(self.url + "/api/v1/health", timeout=1).status_code == 200:
                    return
            except httpx.HTTPError:
                time.sleep(0.1)
        raise RuntimeError("server did not start: " + self.db.with_suffix(".log").read_text())

    def kill(self) -> None:
        """SIGKILL: no graceful shutdown, as in a crash."""
        if self.proc is not None:
            self.proc.kill()
            self.proc.wait(10)
            self.proc = None

    def stop(self) -> None:
        if self.proc is not None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
            self.proc = None


def live_server(tmp_path: Path, *extra: str, uav_id: str = "uav-1") -> LiveServer:
    """A ``gcs serve`` process; its ``uav`` token is bound to vehicle ``uav_id``."""
    db = tmp_path / "live.db"
    s = Store(db)
    uav, op = s.create_token("uav1", "uav", uav_id=uav_id), s.create_token("op1", "operator")
    s.close()
    srv = LiveServer(db, free_port(), uav, op, extra=extra)
    srv.start()
    return srv


@pytest.fixture
def server(tmp_path: Path) -> LiveServer:
    srv = live_server(tmp_path)
    yield srv
    srv.stop()


# --- PostgreSQL, started by the suite ---------------------------------------------------------

def _pg_bin() -> Path | None:
    for name in ("initdb", "pg_ctl"):
        if shutil.which(name) is None:
            break
    else:
        return Path(shutil.which("initdb")).parent  # type: ignore[arg-type]
    cands = sorted(Path("/usr/lib/postgresql").glob("*/bin/initdb"))
    return cands[-1].parent if cands else None


@pytest.fixture(scope="session")
def pg_url() -> str:
    """A throw-away PostgreSQL server on a loopback port (skips when the binaries are absent)."""
    pgbin = _pg_bin()
    if pgbin is None:
        pytest.skip("PostgreSQL binaries absent (Debian package postgresql: initdb, pg_ctl)")
    # Debian's /usr/bin wrappers need a cluster config; call the versioned binaries directly.
    versioned = sorted(Path("/usr/lib/postgresql").glob("*/bin/initdb"))
    if versioned:
        pgbin = versioned[-1].parent
    root = Path(tempfile.mkdtemp(prefix="fs-pg-"))
    data, sock = root / "data", root / "sock"
    sock.mkdir()
    run_as: list[str] = []
    if os.geteuid() == 0:  # PostgreSQL refuses to run as root
        run_as = ["runuser", "-u", "postgres", "--"]
        shutil.chown(root, "postgres")
        shutil.chown(sock, "postgres")
    port = free_port()
    subprocess.run([*run_as, str(pgbin / "initdb"), "-D", str(data), "-A", "trust", "-U",
                    "firesight", "--no-sync"], check=True, capture_output=True)
    subprocess.run([*run_as, str(pgbin / "pg_ctl"), "-D", str(data), "-l", str(root / "log"),
                    "-w", "-o", f"-p {port} -k {sock} -c listen_addresses=127.0.0.1 -c fsync=off",
                    "start"], check=True, capture_output=True)
    try:
        yield f"postgresql://firesight@127.0.0.1:{port}/postgres"
    finally:
        subprocess.run([*run_as, str(pgbin / "pg_ctl"), "-D", str(data), "-m", "immediate",
                        "stop"], capture_output=True)
        shutil.rmtree(root, ignore_errors=True)


@pytest.fixture
def pg_store(pg_url: str, tmp_path: Path) -> Store:
    """A PostgreSQL store with empty tables."""
    from sqlalchemy import create_engine, text

    eng = create_engine(pg_url.replace("postgresql://", "postgresql+psycopg://"))
    with eng.begin() as c:
        c.execute(text("DROP SCHEMA public CASCADE"))
        c.execute(text("CREATE SCHEMA public"))
    eng.dispose()
    s = Store(pg_url, image_dir=tmp_path / "images")
    yield s
    s.close()
