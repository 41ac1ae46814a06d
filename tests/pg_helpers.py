"""A real PostgreSQL server for the capability maps' database tests, started by the tests.

``start_server()`` runs Debian's ``initdb`` + ``pg_ctl`` in a fresh /tmp directory, listening
on a Unix socket only (no TCP port, nothing outside the machine can reach it), trust
authentication, fsync off (a test server). PostgreSQL refuses to run as root: as root the
server runs as the ``postgres`` user if it exists, else ``nobody`` (through ``runuser``).
``pg_server`` is a session fixture (one server for all the tests that ask for it) and
``fresh_database(server)`` an empty database per test. Where no server binary exists (or no
unprivileged user to run it) the tests skip with the reason.
"""

from __future__ import annotations

import glob
import os
import pwd
import shutil
import subprocess
import tempfile
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest


@dataclass
class PgServer:
    """A running test server: its data folder, socket folder and superuser URL."""

    bindir: Path
    root: Path
    socket_dir: Path
    user: str | None  # the OS user running it (None: this process's user)

    def url(self, database: str = "postgres") -> str:
        return (f"postgresql+psycopg://postgres@/{database}?host={self.socket_dir}"
                f"&port=5432")


def pg_bindir() -> Path | None:
    """The folder of ``pg_ctl`` and ``initdb`` (PATH, then /usr/lib/postgresql/*/bin)."""
    for cand in [shutil.which("pg_ctl"), *sorted(glob.glob("/usr/lib/postgresql/*/bin/pg_ctl"),
                                                 reverse=True)]:
        if cand:
            real = Path(os.path.realpath(cand)).parent
            if (real / "initdb").exists():
                return real
    return None


def _server_user() -> str | None:
    if os.geteuid() != 0:
        return None
    for name in ("postgres", "nobody"):
        try:
            pwd.getpwnam(name)
        except KeyError:
            continue
        if shutil.which("runuser"):
            return name
    return ""  # root without a way to drop privileges


def _as_user(user: str | None, argv: list[str]) -> list[str]:
    return argv if user is None else ["runuser", "-u", user, "--", *argv]


def start_server() -> PgServer:
    """Start a server (see the module docstring); pytest.skip with the reason if impossible."""
    bindir = pg_bindir()
    if bindir is None:
        pytest.skip("no PostgreSQL server binaries (pg_ctl/initdb; Debian's postgresql "
                    "package, which .ci/run installs)")
    user = _server_user()
    if user == "":
        pytest.skip("running as root with no unprivileged user / runuser to start PostgreSQL")
    root = Path(tempfile.mkdtemp(prefix="ura-pg-"))
    data, sock = root / "data", root / "sock"
    sock.mkdir()
    if user is not None:
        pw = pwd.getpwnam(user)
        for p in (root, sock):
            os.chown(p, pw.pw_uid, pw.pw_gid)
    env = {**os.environ, "LC_ALL": "C", "LANG": "C"}
    subprocess.run(_as_user(user, [str(bindir / "initdb"), "-D", str(data), "-U", "postgres",
                                   "-A", "trust", "--no-sync", "-E", "UTF8"]),
                   check=True, capture_output=True, env=env, timeout=120)
    opts = f"-k {sock} -c listen_addresses='' -c fsync=off -c full_page_writes=off"
    proc = subprocess.run(_as_user(user, [str(bindir / "pg_ctl"), "-D", str(data), "-l",
                                          str(root / "log"), "-o", opts, "-w", "-t", "60",
                                          "start"]),
                          capture_output=True, text=True, env=env, timeout=90)
    if proc.returncode != 0:
        log = (root / "log").read_text() if (root / "log").exists() else ""
        raise RuntimeError(f"PostgreSQL did not start: {proc.stderr}\n{log}")
    return PgServer(bindir, root, sock, user)


def stop_server(server: PgServer) -> None:
    """Stop the server (immediate shutdown) and remove its folder."""
    subprocess.run(_as_user(server.user, [str(server.bindir / "pg_ctl"), "-D",
                                          str(server.root / "data"), "-m", "immediate",
                                          "-w", "stop"]),
                   capture_output=True, timeout=60)
    shutil.rmtree(server.root, ignore_errors=True)


def fresh_database(server: PgServer) -> str:
    """Create an empty database on ``server``; returns its SQLAlchemy URL."""
    import psycopg

    name = "t_" + uuid.uuid4().hex[:12]
    with psycopg.connect(host=str(server.socket_dir), port=5432, user="postgres",
                         dbname="postgres", autocommit=True) as conn:
        conn.execute(f'CREATE DATABASE "{name}"')
    return server.url(name)


@pytest.fixture(scope="session")
def pg_server() -> Iterator[PgServer]:
    """One PostgreSQL server for the session's tests that ask for it."""
    pytest.importorskip("psycopg", reason="psycopg 3 (the `postgres` extra) is not installed")
    server = start_server()
    try:
        yield server
    finally:
        stop_server(server)


def db_url(kind: str, tmp_path: Path, request: pytest.FixtureRequest) -> str:
    """A fresh database of ``kind`` ("sqlite": a file in tmp_path; "postgresql": a new
    database on the session's server)."""
    if kind == "sqlite":
        return str(tmp_path / f"map_{uuid.uuid4().hex[:6]}.sqlite")
    return fresh_database(request.getfixturevalue("pg_server"))


@pytest.fixture(autouse=False)
def one_numba_thread() -> Iterator[None]:
    """One numba thread for the test (restored after): the capability maps' tests run many
    small batches on a shared 2-core machine, where numba's thread team costs more than it
    gains (64 batches of 8 voxels: 0.04 s on 1 thread, 1.6 s on 2 under load, measured)."""
    import numba

    n = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        yield
    finally:
        numba.set_num_threads(n)
