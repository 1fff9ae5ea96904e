"""Reading input files safely: bounded, strictly decoded, strictly parsed YAML.

Every file quadlab reads from a user goes through here, so that a careless or
hostile file gets one line naming the file (and the line, or the field) rather
than a traceback, a hang or a surprise:

* :func:`read_text` reads a **regular file only** (a FIFO, ``/dev/zero`` or a
  directory is refused without blocking), at most ``max_bytes`` of it (16 MiB by
  default, raised with ``--max-input-bytes``), and decodes it as **UTF-8** (a
  byte-order mark is dropped; a binary, UTF-16 or Latin-1 file is named as such).
* :func:`parse_yaml` reads one YAML document with :class:`StrictLoader`, a
  subclass of PyYAML's libyaml ``CSafeLoader`` (``SafeLoader`` where libyaml is
  absent) that builds the data from the parser's events without recursion:

  - a mapping that repeats a key is an error (PyYAML keeps the last one);
  - plain scalars follow YAML 1.2's core schema, not YAML 1.1: ``no``, ``on``,
    ``yes``, ``off`` and dates are strings, ``1e-3`` is a number, and ``1:30``
    is the string ``'1:30'`` (YAML 1.1 reads 90); only ``true``/``false`` are
    booleans and only ``null``, ``~`` or nothing is null;
  - nesting deeper than :data:`MAX_YAML_DEPTH` levels is one error naming the
    limit; an alias may not refer to a collection that is still open (no
    recursive data); only the standard tags (``!!str``, ``!!int``, ...) are
    accepted.

Errors are :class:`InputFileError`, one line ``SOURCE: WHERE: message``.

Examples
--------
>>> parse_yaml("names: [no, on, yes]\\nx: 1e-3\\nt: 1:30\\n", "demo")
{'names': ['no', 'on', 'yes'], 'x': 0.001, 't': '1:30'}
>>> parse_yaml("a: 1\\na: 2\\n", "demo")
Traceback (most recent call last):
...
quadlab.errors.InputFileError: demo: line 2, column 1: invalid YAML: duplicate key 'a' (first at line 1)
"""

from __future__ import annotations

import codecs
import os
import re
import stat
import sys

from quadlab.errors import InputError, InputFileError

__all__ = [
    "show_kind",
    "DEFAULT_MAX_INPUT_BYTES",
    "MAX_YAML_DEPTH",
    "InputFileError",
    "PurePythonStrictLoader",
    "StrictLoader",
    "check_max_bytes",
    "parse_yaml",
    "read_text",
    "show",
]

#: The largest input file read by default (16 MiB); ``--max-input-bytes`` raises it.
DEFAULT_MAX_INPUT_BYTES = 16 * 1024 * 1024
#: The deepest YAML nesting accepted (libyaml's own limit is the same).
MAX_YAML_DEPTH = 1000



def show_kind(value) -> str:
    """What ``value`` is, without any of its text: for a document that is not
    the mapping expected (a file that is no YAML of ours, such as /etc/passwd).

    >>> show_kind("root:x:0:0"), show_kind([1]), show_kind(3)
    ('text (10 characters)', 'a list of 1', 'a number')
    """
    if isinstance(value, str):
        return f"text ({len(value)} characters)"
    if value is None or isinstance(value, (bool, list, tuple, dict)):
        return show(value)
    if isinstance(value, (int, float)):
        return "a number"
    return f"a {type(value).__name__}"


def show(value, limit: int = 60) -> str:
    """A short, single-line, terminal-safe rendering of an input value for
    messages: ``repr`` (which escapes control characters) cut to ``limit``
    characters, and containers by their size only.

    Examples
    --------
    >>> show("a\x1b[2Jb"), show([[1, 2]] * 5), show(None), show("x" * 100).endswith("...' (100 characters)")
    ("'a\\\\x1b[2Jb'", 'a list of 5', 'nothing', True)
    """
    if value is None:
        return "nothing"
    if isinstance(value, (list, tuple)):
        return f"a list of {len(value)}"
    if isinstance(value, dict):
        return "a mapping"
    text = getattr(value, "text", None)  # an out-of-range number keeps its text
    if isinstance(value, str):
        r = repr(value)
        return r if len(r) <= limit else f"{r[: limit - 4]}...' ({len(value)} characters)"
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10**limit:
        text = str(value) if len(str(abs(value))) < sys.get_int_max_str_digits() else None
        if text is None:
            return f"an integer of about {value.bit_length() * 0.30103:.0f} digits"
    if text is not None:
        digits = sum(c.isdigit() for c in text)
        return text if len(text) <= limit else f"{text[:20]}...{text[-8:]} ({digits} digits)"
    r = repr(value)
    return r if len(r) <= limit else r[:limit] + "..."


def check_max_bytes(max_bytes) -> int:
    """``max_bytes`` as a positive int, or an :class:`InputError` naming the option."""
    if isinstance(max_bytes, bool) or not isinstance(max_bytes, int) or max_bytes < 1:
        raise InputError(f"--max-input-bytes (max_bytes): expected a positive number of bytes, got {show(max_bytes)}")
    return max_bytes


def _size(n: int) -> str:
    return f"{n / 2**20:g} MiB" if n % 2**20 == 0 else f"{n} bytes"


_KINDS = [(stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket")]


def read_text(path, *, max_bytes: int = DEFAULT_MAX_INPUT_BYTES, error=InputFileError) -> str:
    """The text of a regular UTF-8 file of at most ``max_bytes`` bytes.

    Never blocks and never reads more than ``max_bytes + 1`` bytes: the file is
    opened non-blocking and checked to be a regular file before it is read.
    ``error(source, where, message)`` builds the exception raised.

    Examples
    --------
    >>> read_text("/dev/zero")
    Traceback (most recent call last):
    ...
    quadlab.errors.InputFileError: /dev/zero: cannot read file: not a regular file (a character device)
    """
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"read_text: path must be a str or os.PathLike, got {type(path).__name__}")
    check_max_bytes(max_bytes)
    source = os.fsdecode(os.fspath(path))
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:
        raise error(source, "", "no such file") from None
    except OSError as exc:
        raise error(source, "", f"cannot read file: {exc.strerror or exc}") from None
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            kind = next((name for test, name in _KINDS if test(mode)), "not a regular file")
            raise error(source, "", f"cannot read file: not a regular file ({kind})")
        chunks, total = [], 0
        while total <= max_bytes:
            chunk = os.read(fd, min(max_bytes + 1 - total, 1 << 20))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
    except OSError as exc:
        raise error(source, "", f"cannot read file: {exc.strerror or exc}") from None
    finally:
        os.close(fd)
    if total > max_bytes:
        raise error(source, "", f"the file is larger than {_size(max_bytes)}, the input limit; raise it with --max-input-bytes")
    return decode_utf8(b"".join(chunks), source, error)


def decode_utf8(data: bytes, source: str, error=InputFileError) -> str:
    """Strict UTF-8 (a leading byte-order mark dropped), naming what else it is."""
    if data.startswith((codecs.BOM_UTF32_LE, codecs.BOM_UTF32_BE)):
        raise error(source, "", "the file is UTF-32 text; save it as UTF-8")
    if data.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)):
        raise error(source, "", "the file is UTF-16 text; save it as UTF-8")
    if data.startswith(codecs.BOM_UTF8):
        data = data[len(codecs.BOM_UTF8):]
    nul = data.find(b"\0")
    if nul >= 0:
        head = data[:4096]
        even, odd = head[0::2].count(0), head[1::2].count(0)
        if max(even, odd) > 0.4 * (len(head) / 2) and min(even, odd) < 0.1 * (len(head) / 2):
            raise error(source, "", "the file looks like UTF-16 text; save it as UTF-8")
        raise error(source, "", f"a binary file (a NUL byte at offset {nul}), not UTF-8 text")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        pos = exc.start
        line = data.count(b"\n", 0, pos) + 1
        column = pos - (data.rfind(b"\n", 0, pos) + 1) + 1
        raise error(
            source, f"line {line}, column {column}",
            f"not UTF-8 text (byte 0x{data[pos]:02x}; Latin-1 or another encoding?); save the file as UTF-8",
        ) from None


# --------------------------------------------------------------------------- YAML

import yaml  # noqa: E402 (the YAML half of the module starts here)
from yaml import events as _ev  # noqa: E402

try:
    from yaml import CSafeLoader as _Base
except ImportError:  # pragma: no cover - libyaml missing
    from yaml import SafeLoader as _Base

_INT = re.compile(r"[-+]?[0-9]+\Z")
_INT_OCT = re.compile(r"0o[0-7]+\Z")
_INT_HEX = re.compile(r"0x[0-9a-fA-F]+\Z")
_FLOAT = re.compile(r"[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?\Z")
_INF = re.compile(r"[-+]?\.(?:inf|Inf|INF)\Z")
_NAN = re.compile(r"\.(?:nan|NaN|NAN)\Z")
_TRUE = ("true", "True", "TRUE")
_FALSE = ("false", "False", "FALSE")
_NULL = ("", "~", "null", "Null", "NULL")
_TAG = "tag:yaml.org,2002:"


class OutOfRange(float):
    """A number written in the file beyond float range: infinite, but keeps its
    text so that a message can show what was written."""

    text: str

    def __new__(cls, text: str):
        self = super().__new__(cls, float("-inf") if text.lstrip().startswith("-") else float("inf"))
        self.text = text
        return self


def _number(text: str):
    """Int or float of a YAML 1.2 core-schema number, or None if it is not one."""
    if _INT.match(text):
        try:
            return int(text)
        except ValueError:  # more digits than Python converts
            return OutOfRange(text)
    if _FLOAT.match(text):
        x = float(text)
        return OutOfRange(text) if x in (float("inf"), float("-inf")) else x
    if _INF.match(text):
        return float("-inf") if text.startswith("-") else float("inf")
    if _NAN.match(text):
        return float("nan")
    if _INT_OCT.match(text):
        return int(text[2:], 8)
    if _INT_HEX.match(text):
        return int(text[2:], 16)
    return None


def _plain(text: str):
    """The value of a plain (unquoted, untagged) scalar under the core schema."""
    c = text[:1]
    if c in "0123456789+-.":
        x = _number(text) if c else None
        if x is not None:
            return x
        return None if not c else text
    if c in "tTfF":
        if text in _TRUE:
            return True
        if text in _FALSE:
            return False
    elif c in "nN~" and text in _NULL:
        return None
    return text


class _YAMLProblem(Exception):
    def __init__(self, mark, problem):
        self.problem_mark, self.problem = mark, problem


def _tagged(tag: str, text: str, mark):
    if tag in ("!", _TAG + "str"):
        return text
    name = tag[len(_TAG):] if tag.startswith(_TAG) else None
    if name == "null" and text in _NULL:
        return None
    if name == "bool" and text in _TRUE + _FALSE:
        return text in _TRUE
    if name in ("int", "float"):
        x = _number(text)
        if x is not None and (name == "float" or isinstance(x, int)):
            return float(x) if name == "float" else x
    if name in ("null", "bool", "int", "float"):
        raise _YAMLProblem(mark, f"{text!r} is not a valid !!{name}")
    raise _YAMLProblem(mark, f"unsupported tag {tag!r} (only the standard !!str, !!int, !!float, !!bool, !!null, !!seq, !!map)")


class _StrictEvents:
    """Builds the one document from a PyYAML parser's events, without
    recursion, with the rules of the module docstring."""

    def get_single_data(self):
        ev = _ev
        self.get_event()  # stream start
        if self.check_event(ev.StreamEndEvent):
            self.get_event()
            return None
        self.get_event()  # document start
        data = self._document(ev)
        self.get_event()  # document end
        if not self.check_event(ev.StreamEndEvent):
            raise _YAMLProblem(self.peek_event().start_mark, "expected a single document, found a second one")
        self.get_event()
        return data

    def _document(self, ev):
        Scalar, Alias, SeqStart, MapStart = ev.ScalarEvent, ev.AliasEvent, ev.SequenceStartEvent, ev.MappingStartEvent
        SeqEnd, MapEnd = ev.SequenceEndEvent, ev.MappingEndEvent
        anchors: dict = {}
        open_ids: set = set()
        # stack of [container, is_mapping, pending_key, key_mark, first_lines, merges, anchor]
        stack: list = []
        result = None
        get = self.get_event
        while True:
            e = get()
            cls = type(e)
            if cls is Scalar:
                tag = e.tag
                if tag is None:  # plain scalars are resolved; quoted and block ones are strings
                    value = _plain(e.value) if e.implicit[0] else e.value
                else:
                    value = _tagged(tag, e.value, e.start_mark)
                if e.anchor is not None:
                    anchors[e.anchor] = value
            elif cls is Alias:
                if e.anchor not in anchors:
                    raise _YAMLProblem(e.start_mark, f"unknown alias {e.anchor!r}")
                value = anchors[e.anchor]
                if id(value) in open_ids:
                    raise _YAMLProblem(e.start_mark, f"alias {e.anchor!r} refers to a collection that contains it (recursive data)")
            elif cls is SeqStart or cls is MapStart:
                is_map = cls is MapStart
                if e.tag is not None and e.tag != "!" and e.tag != _TAG + ("map" if is_map else "seq"):
                    raise _YAMLProblem(e.start_mark, f"unsupported tag {e.tag!r} on a {'mapping' if is_map else 'sequence'}")
                if len(stack) >= MAX_YAML_DEPTH:
                    raise _YAMLProblem(e.start_mark, f"nested deeper than {MAX_YAML_DEPTH} levels, the limit")
                container = {} if is_map else []
                if e.anchor is not None:
                    anchors[e.anchor] = container
                open_ids.add(id(container))
                stack.append([container, is_map, _NO_KEY, None, {} if is_map else None, [], e.anchor])
                continue
            elif cls is SeqEnd or cls is MapEnd:
                frame = stack.pop()
                value = frame[0]
                open_ids.discard(id(value))
                if frame[5]:
                    _merge(value, frame[5])
            else:  # pragma: no cover - the parser emits nothing else inside a document
                raise _YAMLProblem(e.start_mark, f"unexpected {cls.__name__}")
            if not stack:
                result = value
                break
            top = stack[-1]
            if not top[1]:
                top[0].append(value)
            elif top[2] is _NO_KEY:
                if isinstance(value, (list, dict)):
                    raise _YAMLProblem(e.start_mark, "a mapping key must be a scalar, not a collection")
                top[2], top[3] = value, e.start_mark
            else:
                key, mark = top[2], top[3]
                top[2] = _NO_KEY
                if key == "<<" and isinstance(value, (dict, list)):
                    top[5].append((value, mark))
                    continue
                first = top[4].get(key)
                if first is not None:
                    raise _YAMLProblem(mark, f"duplicate key {show(key)} (first at line {first})")
                top[4][key] = mark.line + 1
                top[0][key] = value
        return result


_NO_KEY = object()


class StrictLoader(_StrictEvents, _Base):
    """PyYAML's libyaml ``CSafeLoader`` (``SafeLoader`` without libyaml),
    building the data from its events with the rules of the module docstring."""


class PurePythonStrictLoader(_StrictEvents, yaml.SafeLoader):
    """The same rules on PyYAML's pure-Python parser (the fallback without libyaml)."""


def _merge(mapping: dict, merges) -> None:
    """YAML merge keys: keys of the merged mappings that the mapping lacks."""
    for value, mark in merges:
        for m in value if isinstance(value, list) else [value]:
            if not isinstance(m, dict):
                raise _YAMLProblem(mark, "'<<' merges a mapping or a list of mappings")
            for k, v in m.items():
                mapping.setdefault(k, v)


def parse_yaml(text: str, source: str, error=InputFileError, loader=StrictLoader):
    """The one YAML document in ``text`` (``None`` if empty), read by
    :class:`StrictLoader`; bad YAML is ``error(source, "line L, column C", ...)``."""
    instance = None
    try:
        instance = loader(text)
        return instance.get_single_data()
    except (yaml.YAMLError, _YAMLProblem) as exc:
        mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        pos = getattr(exc, "position", None)  # a ReaderError: a character YAML does not allow
        if not where and isinstance(pos, int) and 0 <= pos <= len(text):
            where = f"line {text.count(chr(10), 0, pos) + 1}, column {pos - (text.rfind(chr(10), 0, pos) + 1) + 1}"
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        if "maximum nesting depth" in problem:
            problem = f"nested deeper than {MAX_YAML_DEPTH} levels, the limit"
        raise error(source, where, f"invalid YAML: {problem}") from None
    except RecursionError:  # pragma: no cover - the pure-Python parser on very deep input
        raise error(source, "", f"invalid YAML: nested deeper than {MAX_YAML_DEPTH} levels, the limit") from None
    finally:
        if instance is not None:
            instance.dispose()
