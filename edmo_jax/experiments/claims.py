"""Claims: independent workers sharing one results directory, cell by cell.

Several processes that know nothing of each other (the tasks of a SLURM job
array, two shells) run the same sweep into one directory on a shared filesystem
(`edmo bench --shared-dir`, `sweep.run(..., shared=True)`). Before computing a
cell a worker claims it: it creates `cells/<cell>.claim` with
`O_CREAT | O_EXCL`, which exactly one creator wins on POSIX filesystems (NFSv3+
included). The file names the worker (host, pid, a random token); while the cell
computes, a heartbeat thread touches it, so its mtime says the worker lives.

A claim expires (`stale`) when its mtime is older than `timeout_s`, or at once
when it names a pid of this host that no longer runs. An expired claim is taken
over under the directory lock, so that two workers never both take it. The
directory lock (`<root>/.lock`) is the same kind of file, held for the short
read-merge-write of the manifest; a lock whose holder died expires the same way.

Times are compared with this host's clock: hosts sharing a directory need clocks
within `timeout_s` of each other (NTP is enough for the default five minutes).

Workers are for separate machines, not for sharing one machine's cores: each
process runs XLA's CPU thread pool over all of them, so two workers on one machine
slow each other's cells down (docs/benchmarks.md).
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import threading
import time
import uuid
from typing import Iterator, Optional

HOST = socket.gethostname()
TIMEOUT_S = 300.0  # a claim without a heartbeat for this long is abandoned
LOCK = ".lock"


def alive(pid: int) -> bool:
    """Whether a process of this host with this pid runs."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # exists, not ours
        return True
    return True


def owner(path: str) -> Optional[dict]:
    """The JSON a claim file holds (host, pid, token), None if it is gone; a file
    being written (empty or partial) reads as `{}`."""
    try:
        with open(path) as fh:
            text = fh.read()
    except FileNotFoundError:
        return None
    try:
        data = json.loads(text)
    except ValueError:
        return {}
    return data if isinstance(data, dict) else {}


def stale(path: str, timeout_s: float = TIMEOUT_S) -> bool:
    """Whether the claim at `path` is abandoned (a dead pid of this host, or no
    heartbeat for `timeout_s`); a missing file is not stale (there is no claim)."""
    try:
        age = time.time() - os.stat(path).st_mtime
    except FileNotFoundError:
        return False
    who = owner(path)
    if who and who.get("host") == HOST and isinstance(who.get("pid"), int) \
            and who["pid"] != os.getpid() and not alive(who["pid"]):
        return True
    return age > timeout_s


class Claim:
    """A claim this process holds (see the module docstring)."""

    def __init__(self, path: str, token: str):
        self.path, self.token = path, token

    def held(self) -> bool:
        """Whether the file still names this claim (not taken over)."""
        who = owner(self.path)
        return bool(who) and who.get("token") == self.token

    def touch(self) -> None:
        with contextlib.suppress(FileNotFoundError):
            os.utime(self.path)

    def release(self) -> None:
        if self.held():
            with contextlib.suppress(FileNotFoundError):
                os.remove(self.path)

    @contextlib.contextmanager
    def heartbeat(self, every_s: float) -> Iterator["Claim"]:
        """Touch the claim every `every_s` seconds while the block runs."""
        stop = threading.Event()

        def beat():
            while not stop.wait(every_s):
                self.touch()

        thread = threading.Thread(target=beat, daemon=True)
        thread.start()
        try:
            yield self
        finally:
            stop.set()
            thread.join()


def _create(path: str) -> Optional[Claim]:
    """`O_CREAT | O_EXCL`: a Claim if this call created the file, else None."""
    token = uuid.uuid4().hex
    try:
        fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
    except FileExistsError:
        return None
    with os.fdopen(fd, "w") as fh:
        json.dump({"host": HOST, "pid": os.getpid(), "token": token,
                   "since": time.time()}, fh)
        fh.flush()
        os.fsync(fh.fileno())
    return Claim(path, token)


def try_claim(path: str, root: str, timeout_s: float = TIMEOUT_S) -> Optional[Claim]:
    """Claim `path` if nobody holds it or its claim expired; None if a live worker
    holds it. Taking over an expired claim happens under `root`'s lock."""
    claim = _create(path)
    if claim is not None or not stale(path, timeout_s):
        return claim
    with lock(root, timeout_s):
        if not stale(path, timeout_s):  # its owner came back, or another took it over
            return None
        with contextlib.suppress(FileNotFoundError):
            os.remove(path)
        return _create(path)


@contextlib.contextmanager
def lock(root: str, timeout_s: float = TIMEOUT_S, poll_s: float = 0.02) -> Iterator[None]:
    """The directory lock `<root>/.lock`, waited for; an abandoned one (see `stale`)
    is broken. Held only for short manifest updates and claim take-overs."""
    path = os.path.join(root, LOCK)
    while True:
        held = _create(path)
        if held is not None:
            break
        if stale(path, timeout_s):
            # Two breakers of one dead lock may both remove it; the lock's
            # holder died inside a millisecond-long section for that to happen.
            with contextlib.suppress(FileNotFoundError):
                os.remove(path)
            continue
        time.sleep(poll_s)
    try:
        yield
    finally:
        held.release()
