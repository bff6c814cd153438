"""Group commit: concurrent writers hand their transaction bodies to one writer thread, which runs
a *batch* of them in one database transaction and commits it once (one fsync of SQLite's WAL for
the whole batch instead of one per alarm); each caller is answered only after that commit.

Why: SQLite has one writer. With ``synchronous=FULL`` every commit waits for an fsync, so alarms
committed one by one queue behind each other's fsyncs; committed together, the fsync is shared.
Batches form by themselves — while one batch commits, the next requests queue, and the writer
takes all of them (at most ``max_batch``) at once; an idle station commits each alarm alone with
no added delay.

Durability and isolation are those of one transaction per request:

- :meth:`GroupWriter.submit` returns (or raises) only after the batch holding the job has been
  committed, so nothing is acknowledged that is not committed. :meth:`GroupWriter.submit_async`
  is the same for an event loop: its future is resolved (through one
  ``call_soon_threadsafe`` per loop and batch) after the commit, so an ``async`` route waits
  for its write without holding a worker thread.
- A job that raises (409 ``Conflict``, 404 ``NotFound``, a database error of its own) gets its
  own error and stores nothing; the other jobs of the batch are unaffected — as when each had
  its own transaction. Errors are rare, so instead of a SAVEPOINT per job (two more statements
  per alarm in the one writer) the batch is rolled back and run again without that job. Jobs
  are functions of the database state and their input, so the re-run gives each remaining job
  the result it would have had alone. Jobs see the uncommitted work of the jobs before them in
  the batch, as serialised transactions would.
- When the batch cannot be committed (the commit fails, the database file is gone, the
  transaction was rolled back under us), it is rolled back as a whole and *every* job gets
  :class:`~.store_base.StoreError` (503, retry) — also those whose own result was an error,
  since it may have been computed from the batch's uncommitted work.

On SQLite the batch starts with ``BEGIN IMMEDIATE``: it takes SQLite's write lock up front,
waiting on the busy timeout, instead of failing with ``SQLITE_BUSY`` on a later upgrade from read
to write when another process writes the same file (Python's ``sqlite3`` module would otherwise
open the transaction lazily, at the first write).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import queue
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

from sqlalchemy.engine import Connection, Engine

from .store_base import StoreError, one_line

__all__ = ["GroupWriter", "WriterStats"]

log = logging.getLogger(__name__)

T = TypeVar("T")


@dataclass
class _Job(Generic[T]):
    fn: Callable[[Connection], T]
    done: threading.Event = field(default_factory=threading.Event)
    result: T | None = None
    error: BaseException | None = None
    future: asyncio.Future[T] | None = None
    """Set for :meth:`GroupWriter.submit_async` (resolved on its loop after the batch)."""


def _resolve(jobs: list[_Job[Any]]) -> None:
    """On the jobs' event loop: hand each awaiting route its result or error."""
    for job in jobs:
        fut = job.future
        if fut is None or fut.done():  # the route was cancelled (client gone): nothing to do
            continue
        if job.error is not None:
            fut.set_exception(job.error)
        else:
            fut.set_result(job.result)


@dataclass
class WriterStats:
    """What the writer did: committed batches and jobs, failed batches, the largest batch."""

    batches: int = 0
    jobs: int = 0
    failed_batches: int = 0
    largest: int = 0


_STOP = object()


class _JobFailed(Exception):
    """One job of the attempt raised: roll the attempt back (internal)."""


class GroupWriter:
    """One writer thread committing queued jobs in batches (see the module docstring).

    Parameters
    ----------
    engine:
        The store's SQLAlchemy engine.
    lock:
        Held for each batch (the store's per-process SQLite write lock, so the store's other,
        unbatched writes stay serialised with the batches); ``None`` for none.
    before_batch:
        Called (under ``lock``) before each batch; raising fails the batch (e.g. the store's
        check that its SQLite file still exists).
    begin_sql:
        Statement opening the batch's transaction at the driver level (``BEGIN IMMEDIATE`` for
        SQLite, see the module docstring); ``None`` when the driver opens it (PostgreSQL).
    max_batch:
        Most jobs in one transaction.
    """

    def __init__(self, engine: Engine, lock: threading.Lock | None = None,
                 before_batch: Callable[[], None] | None = None,
                 begin_sql: str | None = None, max_batch: int = 64,
                 name: str = "gcs-group-commit"):
        if max_batch < 1:
            raise ValueError("max_batch must be at least 1")
        self.engine = engine
        self.lock = lock
        self.before_batch = before_batch
        self.begin_sql = begin_sql
        self.max_batch = int(max_batch)
        self.name = name
        self.stats = WriterStats()
        self._q: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._thread: threading.Thread | None = None
        self._state = threading.Lock()
        self._closed = False

    # --- callers ---------------------------------------------------------------------------

    def submit(self, fn: Callable[[Connection], T]) -> T:
        """Run ``fn(connection)`` in the next batch; returns its result once the batch is
        committed, or raises its error (or :class:`StoreError` when the batch failed)."""
        job: _Job[T] = _Job(fn)
        self._enqueue(job)
        job.done.wait()
        if job.error is not None:
            raise job.error
        return job.result  # type: ignore[return-value]

    async def submit_async(self, fn: Callable[[Connection], T]) -> T:
        """:meth:`submit` for a coroutine on an event loop: awaits the batch's commit without
        blocking the loop or a worker thread."""
        job: _Job[T] = _Job(fn, future=asyncio.get_running_loop().create_future())
        self._enqueue(job)
        assert job.future is not None
        return await job.future  # a cancelled route leaves the write queued (it is idempotent)

    def _enqueue(self, job: _Job[Any]) -> None:
        with self._state:
            if self._closed:
                raise StoreError("the ground-station store is closed; writes are refused")
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name=self.name, daemon=True)
                self._thread.start()
            self._q.put(job)

    def close(self, timeout: float = 30.0) -> None:
        """Commit what is queued, then stop the writer thread (later submits are refused)."""
        with self._state:
            if self._closed:
                return
            self._closed = True
            thread = self._thread
            if thread is not None:
                self._q.put(_STOP)
        if thread is not None:
            thread.join(timeout)

    # --- the writer thread -----------------------------------------------------------------

    def _run(self) -> None:
        while True:
            first = self._q.get()
            if first is _STOP:
                return
            batch: list[_Job[Any]] = [first]
            stop = False
            while len(batch) < self.max_batch:
                try:
                    nxt = self._q.get_nowait()
                except queue.Empty:
                    break
                if nxt is _STOP:
                    stop = True
                    break
                batch.append(nxt)
            self._commit_batch(batch)
            if stop:
                return

    def _commit_batch(self, batch: list[_Job[Any]]) -> None:
        try:
            if self.lock is not None:
                with self.lock:
                    self._transaction(batch)
            else:
                self._transaction(batch)
        except BaseException as exc:  # the batch is rolled back: nothing of it is stored
            self.stats.failed_batches += 1
            kind = type(exc) if isinstance(exc, StoreError) else StoreError
            msg = str(exc) if isinstance(exc, StoreError) else \
                f"the write could not be committed: {one_line(exc)}"
            log.error("group commit of %d writes failed (none stored): %s", len(batch), msg)
            for job in batch:  # one exception object per caller (each thread raises its own)
                job.result, job.error = None, kind(msg)
                job.error.__cause__ = exc
        else:
            self.stats.batches += 1
            self.stats.jobs += len(batch)
            self.stats.largest = max(self.stats.largest, len(batch))
        finally:
            loops: dict[asyncio.AbstractEventLoop, list[_Job[Any]]] = {}
            for job in batch:
                job.done.set()
                if job.future is not None:
                    loops.setdefault(job.future.get_loop(), []).append(job)
            for loop, jobs in loops.items():
                with contextlib.suppress(RuntimeError):  # the loop is closed: nobody waits
                    loop.call_soon_threadsafe(_resolve, jobs)

    def _transaction(self, batch: list[_Job[Any]]) -> None:
        if self.before_batch is not None:
            self.before_batch()
        todo = list(batch)
        while todo:
            failed = self._attempt(todo)
            if failed is None:
                return
            todo.remove(failed)  # it has its error; the others run again without it

    def _attempt(self, todo: list[_Job[Any]]) -> _Job[Any] | None:
        """Run ``todo`` in one transaction and commit it; or, at the first job that raises, roll
        everything back and return that job (with its error set)."""
        failed: _Job[Any] | None = None
        with self.engine.connect() as conn:
            try:
                with conn.begin():  # commits on leaving the block, rolls back on an error
                    if self.begin_sql is not None:
                        conn.exec_driver_sql(self.begin_sql)
                    for job in todo:
                        try:
                            job.result = job.fn(conn)
                        except Exception as exc:
                            job.result, job.error, failed = None, exc, job
                            raise _JobFailed from exc
                    self._check_open(conn)
            except _JobFailed:
                return failed
            except BaseException:
                # the commit (or the transaction) failed: never hand this connection, which may
                # still hold the batch's uncommitted writes, back to the pool
                conn.invalidate()
                raise
        return None

    def _check_open(self, conn: Connection) -> None:
        """Refuse to "commit" a transaction the database already rolled back (SQLite rolls back
        by itself on some errors; committing then would silently commit nothing)."""
        if self.begin_sql is None:
            return
        dbapi = conn.connection.driver_connection
        if not getattr(dbapi, "in_transaction", True):
            raise StoreError("the database rolled the write transaction back")
