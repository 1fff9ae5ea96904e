"""The campaign folder: its parts, checked before they are used, and its lock.

A campaign folder holds ``campaign.json``, ``spec.yaml``, ``environments/``,
``flights.parquet/`` and the report.  Files are written atomically
(:mod:`quadlab.io.writing`: a symlink planted at a file's name is replaced,
never followed).  The folders ``environments`` and ``flights.parquet`` are
used only when they are real folders: a symlink there (planted to make the
campaign write into its target), a file, a FIFO or a device is refused with a
one-line :class:`CampaignError` naming it.  One run at a time holds the
folder's lock (``.campaign.lock``), so two ``resume`` runs cannot both fly the
missing rows.

Messages name the library's parameters (``resume=True``); the command shows
the same message in its own words (``--resume``).
"""

from __future__ import annotations

import errno
import json
import os
import stat
from pathlib import Path

from quadlab.errors import CampaignError

__all__ = ["CampaignError", "FolderLock", "check_out", "make_part", "read_metadata"]

#: How the library and the command name the same settings.
LOCK_NAME = ".campaign.lock"


def _kind(mode: int | None) -> str:
    if mode is None:
        return "missing"
    for test, name in ((stat.S_ISLNK, "a symlink"), (stat.S_ISDIR, "a folder"), (stat.S_ISREG, "a file"),
                       (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket"), (stat.S_ISCHR, "a device"),
                       (stat.S_ISBLK, "a device")):
        if test(mode):
            return name
    return "not a folder"


def _lstat_mode(path: Path) -> int | None:
    try:
        return os.lstat(path).st_mode
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise CampaignError(f"{path}: cannot read: {exc.strerror or exc}") from None


def make_part(path: Path) -> Path:
    """The folder ``path`` inside the campaign folder, created if missing;
    anything there that is not a real folder (a symlink above all) is refused."""
    mode = _lstat_mode(path)
    if mode is None:
        try:
            os.mkdir(path)
        except FileExistsError:  # created meanwhile: check it like any other
            return make_part(path)
        except OSError as exc:
            raise CampaignError(f"{path}: cannot create the folder: {exc.strerror or exc}") from None
        return path
    check_part(path, mode)
    return path


def check_part(path: Path, mode: int | None = None) -> None:
    """Refuse ``path`` unless it is missing or a real folder (not a symlink)."""
    mode = _lstat_mode(path) if mode is None else mode
    if mode is not None and not stat.S_ISDIR(mode):
        raise CampaignError(f"{path}: is {_kind(mode)}, not a folder of the campaign; refusing to use it "
                            "(remove it, or give another folder)")


def check_out(out: Path) -> None:
    """Refuse an output folder that cannot be one, before anything runs: a
    dangling symlink, a file, or a folder that is not writable (/proc, /sys)."""
    from quadlab.io.writing import OutputError, check_output_folder

    if os.path.islink(out) and not out.exists():
        raise CampaignError(f"{out}: is a symlink to nothing; give a folder")
    try:
        check_output_folder(out)
    except OutputError as exc:
        raise CampaignError(str(exc)) from None
    for part in ("environments", "flights.parquet"):
        check_part(out / part)


def read_metadata(out: Path) -> dict:
    """``campaign.json`` as a mapping with a text ``digest``, or a CampaignError naming it."""
    from quadlab.io.reading import InputFileError, read_text

    meta = out / "campaign.json"
    try:
        data = json.loads(read_text(meta, max_bytes=1 << 20))
    except (InputFileError, ValueError):
        data = None
    if not isinstance(data, dict) or not isinstance(data.get("digest"), str):
        raise CampaignError(f"{meta}: unreadable (expected the mapping quadlab wrote, with a digest); "
                            "cannot tell whether the campaign changed")
    return data


class FolderLock:
    """An exclusive, non-blocking lock on the campaign folder for one run
    (``flock`` on ``.campaign.lock``, opened without following a symlink)."""

    def __init__(self, out: Path):
        self.path = out / LOCK_NAME
        self.fd: int | None = None

    def __enter__(self) -> FolderLock:
        import fcntl

        flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
        try:
            fd = os.open(self.path, flags | getattr(os, "O_NONBLOCK", 0), 0o644)
        except OSError as exc:
            raise CampaignError(f"{self.path}: cannot lock the campaign folder: {exc.strerror or exc}") from None
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.close(fd)
            raise CampaignError(f"{self.path}: is not a regular file; cannot lock the campaign folder")
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise CampaignError(f"{self.path.parent}: another run of the campaign is using this folder; "
                                    "wait for it to end") from None
            raise CampaignError(f"{self.path}: cannot lock the campaign folder: {exc.strerror or exc}") from None
        self.fd = fd
        return self

    def __exit__(self, *exc) -> None:
        if self.fd is not None:
            os.close(self.fd)  # closing the descriptor releases the lock
            self.fd = None
