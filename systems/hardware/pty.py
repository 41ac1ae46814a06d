"""A pseudo-terminal that emulated serial devices sit on (tests and `ura emulate`).

The host opens ``PtyLink.path``, a symlink to the pty's slave that stays valid across
unplug/replug (like /dev/serial/by-id), so reconnect logic is exercised for real.
"""

from __future__ import annotations

import os
import select
import shutil
import tempfile
import threading
import tty


class PtyLink:
    """A pty whose slave is reached through a symlink that survives unplug/replug."""

    def __init__(self, link_name: str, poll_events: int = select.POLLIN) -> None:
        self._dir = tempfile.mkdtemp(prefix="ura-pty-")
        self.path = os.path.join(self._dir, link_name)
        self.master: int | None = None
        self.slave_name: str | None = None
        self._poll: select.poll | None = None
        self._poll_events = poll_events

    def plug(self) -> None:
        if self.master is not None:
            return
        master, slave = os.openpty()
        tty.setraw(slave)  # no echo, no newline translation before the host configures it
        name = os.ttyname(slave)
        os.close(slave)
        os.set_blocking(master, False)
        tmp = self.path + ".new"
        if os.path.lexists(tmp):
            os.unlink(tmp)
        os.symlink(name, tmp)
        os.replace(tmp, self.path)
        self.master, self.slave_name = master, name
        self._poll = select.poll()
        self._poll.register(master, self._poll_events)

    def unplug(self) -> None:
        if os.path.lexists(self.path):
            os.unlink(self.path)
        if self.master is not None:
            os.close(self.master)
        self.master, self.slave_name, self._poll = None, None, None

    def host_attached(self) -> bool:
        """Whether a host holds the slave open (a pty master reports POLLHUP otherwise)."""
        if self._poll is None:
            return False
        events = self._poll.poll(0)
        return not (events and events[0][1] & select.POLLHUP)

    def close(self) -> None:
        self.unplug()
        shutil.rmtree(self._dir, ignore_errors=True)


class PtyDevice:
    """An emulated serial device on a :class:`PtyLink`: a daemon thread runs the subclass's
    ``_run()`` until ``_stop`` is set. ``start()`` plugs the link and starts the thread,
    ``stop()`` (alias ``close()``) joins it and removes the link; usable as a context manager.
    ``port``: the path the host opens."""

    THREAD_NAME = "pty-device"

    def __init__(self, link_name: str) -> None:
        self.link = PtyLink(link_name)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def port(self) -> str:
        return self.link.path

    def _run(self) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def start(self):  # -> the subclass
        self.link.plug()
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name=self.THREAD_NAME, daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self.link.close()

    close = stop

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
