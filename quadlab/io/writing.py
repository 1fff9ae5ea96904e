"""Writing files safely: every file quadlab writes goes through here.

A write is atomic: the data goes to a temporary file created exclusively
(``O_CREAT | O_EXCL``, an unpredictable name) in the target's own directory,
which is then renamed over the target.  A reader sees the old file or the new
one, never half of one; a failure leaves no temporary file behind; and a symlink
planted at the target, or at any predictable temporary name, is never followed:
``rename`` replaces the link itself.  The new file gets the usual mode
(``0o666`` less the umask), not ``mkstemp``'s ``0o600``.

Errors are :class:`OutputError`, one line naming the file.

Examples
--------
>>> import tempfile, os
>>> d = tempfile.mkdtemp()
>>> p = write_text(os.path.join(d, "policy.m"), "% a policy\\n")
>>> open(p).read()
'% a policy\\n'
>>> with atomic_path(os.path.join(d, "fig.png")) as tmp:
...     _ = open(tmp, "wb").write(b"png")
>>> sorted(os.listdir(d))
['fig.png', 'policy.m']
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from pathlib import Path

from quadlab.errors import OutputError

__all__ = ["FIGURE_FORMATS", "OutputError", "atomic_path", "check_figure_path", "check_output_folder", "check_output_path",
           "write_bytes", "write_text"]



def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def check_output_path(path: str | os.PathLike) -> Path:
    """Check that ``path`` can be written as a file, before any work is done.

    Raises :class:`OutputError` when it names a directory or an existing file
    that is not a regular file (a device such as ``/dev/null``, a FIFO, a
    socket: the atomic rename would replace it), when its folder does not
    exist or is not a folder, or when the folder is not writable.
    """
    p = Path(path)
    if str(path) == "" or p.name in ("", ".", ".."):
        raise OutputError(f"{path!s}: not a file name")
    if p.is_dir():
        raise OutputError(f"{p}: is a directory, expected a file name")
    try:
        mode = os.lstat(p).st_mode
    except OSError:
        mode = None
    if mode is not None and not (stat.S_ISREG(mode) or stat.S_ISLNK(mode)):
        # renaming over a device, FIFO or socket would replace it (as root:
        # /dev/null) with a regular file
        raise OutputError(f"{p}: is not a regular file ({_kind(mode)}); give a file name to write")
    parent = p.parent
    if not parent.exists():
        raise OutputError(f"{p}: the folder {parent} does not exist")
    if not parent.is_dir():
        raise OutputError(f"{p}: {parent} is not a folder")
    _check_writable_folder(p, parent)
    return p


#: The image formats a figure can be written in, by the file's suffix (none: PNG).
FIGURE_FORMATS = ("png", "pdf", "svg")


def check_figure_path(path: str | os.PathLike) -> Path:
    """:func:`check_output_path`, and a suffix naming one of :data:`FIGURE_FORMATS`
    (checked before any figure is drawn)."""
    p = check_output_path(path)
    suffix = p.suffix.lstrip(".").lower()
    if suffix and suffix not in FIGURE_FORMATS:
        raise OutputError(f"{p}: unknown image format {suffix!r}; give a file name ending in "
                          + ", ".join(f".{f}" for f in FIGURE_FORMATS))
    return p


def check_output_folder(path: str | os.PathLike) -> Path:
    """Check that ``path`` is a writable folder, or can be created as one
    (with its missing parents), before any work is done.

    Raises :class:`OutputError` when it is a file, or when the folder (or its
    nearest existing ancestor) is not a writable folder.
    """
    p = Path(path)
    if str(path) == "":
        raise OutputError("'': not a folder name")
    if p.exists():
        if not p.is_dir():
            raise OutputError(f"{p}: exists and is not a folder")
        _check_writable_folder(p, p)
        return p
    ancestor = p.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise OutputError(f"{p}: {ancestor} is not a folder")
    _check_writable_folder(p, ancestor)
    return p


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a regular file"


def _check_writable_folder(p: Path, folder: Path) -> None:
    """Create and remove a file in ``folder``: ``os.access`` says yes to root on
    read-only pseudo file systems (``/sys``, ``/proc``), a real create does not."""
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"{p}: the folder {folder} is not writable")
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".quadlab-probe.")
    except OSError as exc:
        raise OutputError(f"{p}: the folder {folder} is not writable: {exc.strerror or exc}") from None
    os.close(fd)
    _remove(probe)


def _temporary(p: Path) -> tuple[int, str]:
    """A new file next to ``p``, created exclusively under an unpredictable name."""
    try:
        return tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".part")
    except OSError as exc:
        raise OutputError(f"{p}: cannot write: {exc.strerror or exc}") from None


@contextlib.contextmanager
def _renamed_over(tmp: str, p: Path):
    """Rename ``tmp`` over ``p`` once the block succeeds; remove it on any failure."""
    try:
        yield
        os.replace(tmp, p)
    except OSError as exc:
        _remove(tmp)
        raise OutputError(f"{p}: cannot write: {exc.strerror or exc}") from None
    except BaseException:
        _remove(tmp)
        raise


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, mode: int | None = None):
    """A context manager yielding a fresh temporary path to write; on success it
    is renamed over ``path``, on failure it is removed.

    For libraries that write to a file name themselves (``savefig``,
    ``to_parquet``).  ``mode`` defaults to ``0o666`` less the umask.
    """
    p = check_output_path(path)
    fd, tmp = _temporary(p)
    os.close(fd)
    with _renamed_over(tmp, p):
        yield tmp
        os.chmod(tmp, (0o666 & ~_umask()) if mode is None else mode)


def write_bytes(path: str | os.PathLike, data: bytes, mode: int | None = None) -> Path:
    """Write ``data`` to ``path`` atomically (see the module docstring).

    The data goes through the descriptor that created the temporary file, so
    nothing can swap the file between its creation and the write.
    """
    p = check_output_path(path)
    fd, tmp = _temporary(p)
    with _renamed_over(tmp, p):
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
            os.fchmod(fh.fileno(), (0o666 & ~_umask()) if mode is None else mode)
    return p


def write_text(path: str | os.PathLike, text: str, mode: int | None = None) -> Path:
    """Write ``text`` as UTF-8 to ``path`` atomically (see the module docstring)."""
    return write_bytes(path, text.encode("utf-8"), mode)


def _remove(tmp: str) -> None:
    with contextlib.suppress(OSError):
        os.unlink(tmp)
