"""Hostile and unusual environment input (issue 8): every file either loads or
fails with one :class:`EnvironmentFileError` line naming the file and the field
(or line), never a traceback, a hang or a silent surprise.

One test (or a few) per class: YAML rules (duplicate keys, YAML 1.1 surprises,
nesting depth, aliases, tags), sizes (large files, FIFOs and devices, vertex
counts, huge numbers), encodings, valid but unusual files, names and colours,
and the library API's own argument checks.  The strict YAML reader is
cross-checked against PyYAML's own loader and against its pure-Python twin.
"""

from __future__ import annotations

import codecs
import copy
import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from quadlab.environment import fields as environment_fields
from quadlab.environment.definition import EnvironmentFileError, environment_from_dict, is_color, load_environment
from quadlab.errors import InputError
from quadlab.io.reading import (
    DEFAULT_MAX_INPUT_BYTES,
    MAX_YAML_DEPTH,
    PurePythonStrictLoader,
    StrictLoader,
    parse_yaml,
    read_text,
)

from conftest import DATA, ROOT  # noqa: E402
DATA_FILES = sorted(DATA.glob("*.yaml"))

SMALL = """\
name: small
boundary: [[0, 0], [10, 0], [10, 10], [0, 10]]
robot: {radius: 0.2, safety_margin: 0.05}
initial_region: r1
regions:
  - {id: r1, polygon: [[1, 1], [2, 1], [2, 2], [1, 2]], properties: [base]}
  - {id: r2, circle: {center: [7, 7], radius: 0.5}, properties: [rwd1, dmg1]}
obstacles:
  - {id: o1, polygon: [[4, 2], [6, 2], [6, 5], [4, 5]]}
"""


def write(tmp_path, text, name="x.yaml") -> Path:
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return path


def fails(path_or_text, tmp_path=None, field=None, fragment="", **kw) -> EnvironmentFileError:
    """Loading must fail with one line ``PATH: FIELD: ...`` holding ``fragment``."""
    path = path_or_text if isinstance(path_or_text, Path) else write(tmp_path, path_or_text)
    with pytest.raises(EnvironmentFileError) as info:
        load_environment(path, **kw)
    err = info.value
    text = str(err)
    assert isinstance(err, InputError) and err.source == str(path)
    assert "\n" not in text and "\r" not in text and "\x1b" not in text, repr(text)
    if field is not None:
        assert err.field == field, text
        assert text.startswith(f"{path}: {field}: " if field else f"{path}: "), text
    assert fragment in err.message, text
    return err


# --------------------------------------------------------------------------- YAML rules


def test_duplicate_keys_are_refused(tmp_path):
    err = fails(SMALL + "name: again\n", tmp_path, "line 10, column 1", "duplicate key 'name' (first at line 1)")
    assert "invalid YAML" in err.message
    fails(SMALL.replace("{radius: 0.2,", "{radius: 0.2, radius: 0.3,"), tmp_path, None, "duplicate key 'radius'")
    fails(SMALL.replace("properties: [base]}", "properties: [base], 'id': r9}"), tmp_path, None, "duplicate key 'id'")
    # the same key spelt as an int and as a string are different keys, hence an unknown key, not a duplicate
    fails(SMALL + "1: x\n'1': y\n", tmp_path, "1", "unknown key")


@pytest.mark.parametrize("word", ["no", "on", "yes", "off", "y", "n", "No", "ON"])
def test_yaml11_booleans_are_names(tmp_path, word):
    text = SMALL.replace("properties: [rwd1, dmg1]", f"properties: [{word.lower()}, dmg1]").replace("id: r1", f"id: {word}")
    env = load_environment(write(tmp_path, text.replace("initial_region: r1", f"initial_region: {word}")))
    assert env.region_ids[0] == word and env.initial_region == word
    assert env.region("r2").properties == (word.lower(), "dmg1")


def test_true_and_false_stay_booleans(tmp_path):
    fails(SMALL.replace("[base]", "[true]"), tmp_path, "regions[0].properties[0]", "got True")
    # the mission `true`, unquoted, is the formula true
    assert load_environment(write(tmp_path, SMALL + "mission: true\n")).mission == "true"


@pytest.mark.parametrize("text, value", [("1e-3", 0.001), ("5E-2", 0.05), ("1.", 1.0), (".25", 0.25), ("+1", 1), ("0x10", 16), ("0o10", 8), ("010", 10)])
def test_numbers_are_numbers(tmp_path, text, value):
    env = load_environment(write(tmp_path, SMALL.replace("safety_margin: 0.05", f"safety_margin: {text}")))
    assert env.robot.safety_margin == value


@pytest.mark.parametrize("text", ["1:30", "1_000", "0b11", "2024-01-01", "'1'", "1e", "1 000", "~"])
def test_not_numbers_are_refused_for_coordinates(tmp_path, text):
    fails(SMALL.replace("[[0, 0], [10, 0]", f"[[{text}, 0], [10, 0]"), tmp_path, "boundary[0][0]", "expected a finite number")


def test_dates_and_sexagesimal_are_strings():
    assert parse_yaml("a: 2024-01-01\nb: 1:30\nc: 12:30:00\n", "s") == {"a": "2024-01-01", "b": "1:30", "c": "12:30:00"}


# the pure-Python parser is slow on deep input: it gets the flow form at 999 levels only
@pytest.mark.parametrize("loader, depth", [(StrictLoader, 100), (StrictLoader, 500), (StrictLoader, 999), (PurePythonStrictLoader, 999)])
def test_deep_nesting_works(loader, depth):
    data = parse_yaml("a: " + "[" * depth + "]" * depth, "s", loader=loader)["a"]
    for _ in range(depth - 1):
        (data,) = data
    assert data == []
    if loader is PurePythonStrictLoader:
        return  # a megabyte of indentation takes the pure-Python scanner seconds
    block = "".join("  " * i + "k:\n" for i in range(depth)) + "  " * depth + "1\n"
    data = parse_yaml(block, "s", loader=loader)
    for _ in range(depth):
        data = data["k"]
    assert data == 1


@pytest.mark.parametrize("loader, depth", [(StrictLoader, 1001), (StrictLoader, 5000), (StrictLoader, 100_000), (PurePythonStrictLoader, 1001)])
def test_deeper_nesting_names_the_limit(tmp_path, loader, depth):
    for text in ["[" * depth + "]" * depth, "- " * depth + "x\n", "{a: " * depth + "1" + "}" * depth]:
        with pytest.raises(InputError, match=rf"^s: line \d+, column \d+: invalid YAML: nested deeper than {MAX_YAML_DEPTH} levels, the limit$"):
            parse_yaml(text, "s", loader=loader)


def test_deep_nesting_in_an_environment_field(tmp_path):
    deep = "[" * 900 + "]" * 900
    fails(SMALL.replace("name: small", f"name: {deep}"), tmp_path, "name", "expected a non-empty string, got a list of 1")
    fails(SMALL + f"mission: {deep}\n", tmp_path, "mission", "expected a formula string")
    fails(SMALL.replace("[[0, 0], [10, 0]", f"[{deep}, [10, 0]"), tmp_path, "boundary[0]", "expected a point [x, y]")
    fails(SMALL.replace("name: small", "name: " + "[" * 2000 + "]" * 2000), tmp_path, None, "nested deeper than 1000 levels")


@pytest.mark.parametrize("loader", [StrictLoader, PurePythonStrictLoader])
def test_aliases_merges_and_tags(loader):
    data = parse_yaml("base: &b {radius: 0.2}\nrobot: {<<: *b, safety_margin: 0.1}\nx: &l [1, 2]\ny: *l\n", "s", loader=loader)
    assert data["robot"] == {"radius": 0.2, "safety_margin": 0.1} and data["y"] == [1, 2]
    assert parse_yaml("a: !!str 5\nb: !!float 1\nc: !!int '7'\nd: ! 8\n", "s", loader=loader) == {"a": "5", "b": 1.0, "c": 7, "d": "8"}
    for text, fragment in [
        ("a: &x [*x]\n", "recursive data"),
        ("a: &x {b: *x}\n", "recursive data"),
        ("a: *nowhere\n", "unknown alias 'nowhere'"),
        ("a: !!python/object:os.system ls\n", "unsupported tag"),
        ("a: !custom 1\n", "unsupported tag '!custom'"),
        ("a: !!set {x}\n", "unsupported tag"),
        ("a: !!int x\n", "not a valid !!int"),
        ("? [a, b]\n: 1\n", "a mapping key must be a scalar"),
        ("a: 1\n---\nb: 2\n", "expected a single document"),
        ("a: [1, 2\n", "invalid YAML"),
        ("a: \x07\n", "invalid YAML"),
    ]:
        with pytest.raises(InputError, match=r"^s: line \d+, column \d+: invalid YAML: ") as info:
            parse_yaml(text, "s", loader=loader)
        assert fragment in str(info.value) and "\n" not in str(info.value)


def test_billion_laughs_is_shared_not_expanded(tmp_path):
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{k}: &a{k} [{', '.join([f'*a{k - 1}'] * 10)}]" for k in range(1, 9)]
    data = parse_yaml("\n".join(lines) + "\n", "s")
    assert data["a8"][0] is data["a8"][1]  # 10^9 leaves, shared: no blow-up
    fails(SMALL + "\n".join(lines) + "\n", tmp_path, "a0", "unknown key")


def test_empty_and_comment_only_files(tmp_path):
    fails("", tmp_path, "(top level)", "expected a mapping, got nothing")
    fails("# nothing here\n", tmp_path, "(top level)", "expected a mapping, got nothing")


json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4),
    max_leaves=20,
)


def _strings(x):
    if isinstance(x, str):
        yield x
    elif isinstance(x, list):
        for y in x:
            yield from _strings(y)
    elif isinstance(x, dict):
        for k, y in x.items():
            yield k
            yield from _strings(y)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(json_values)
def test_round_trip_through_pyyaml_dump(data):
    """What PyYAML writes, the strict reader reads back, except strings that
    YAML 1.1 leaves plain and YAML 1.2 reads as numbers (``1e3``, ``0o7``)."""
    from quadlab.io.reading import _plain

    assume(all(_plain(s) == s for s in _strings(data) if s and not s[0].isspace()))
    text = yaml.safe_dump({"v": data})
    assert parse_yaml(text, "s") == {"v": data}
    assert parse_yaml(text, "s", loader=PurePythonStrictLoader) == {"v": data}


@pytest.mark.parametrize("path", DATA_FILES, ids=[p.name for p in DATA_FILES])
def test_data_files_read_as_pyyaml_reads_them(path):
    text = path.read_text(encoding="utf-8")
    assert parse_yaml(text, str(path)) == yaml.safe_load(text) == parse_yaml(text, str(path), loader=PurePythonStrictLoader)


# --------------------------------------------------------------------------- sizes


def test_file_over_the_size_limit(tmp_path):
    big = tmp_path / "big.yaml"
    with open(big, "wb") as f:
        f.truncate(DEFAULT_MAX_INPUT_BYTES + 1)  # sparse: nothing is written, and nothing must be read
    err = fails(big, field="", fragment="larger than 16 MiB, the input limit; raise it with --max-input-bytes")
    assert str(err) == f"{big}: the file is larger than 16 MiB, the input limit; raise it with --max-input-bytes"
    small = write(tmp_path, SMALL)
    fails(small, field="", fragment="larger than 100 bytes", max_bytes=100)
    assert load_environment(small, max_bytes=len(SMALL)).name == "small"  # the limit is inclusive
    fails(small, field="", fragment="larger than", max_bytes=len(SMALL) - 1)


def _finishes(fn, seconds=20.0):
    out = {}

    def target():
        try:
            out["value"] = fn()
        except BaseException as exc:  # noqa: BLE001 - handed to the test
            out["error"] = exc

    t = threading.Thread(target=target, daemon=True)
    t.start()
    t.join(seconds)
    assert not t.is_alive(), "blocked"
    return out


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "env.yaml"
    os.mkfifo(fifo)
    out = _finishes(lambda: load_environment(fifo))
    err = out["error"]
    assert isinstance(err, EnvironmentFileError)
    assert str(err) == f"{fifo}: cannot read file: not a regular file (a FIFO)"


@pytest.mark.parametrize("device, kind", [("/dev/zero", "a character device"), ("/dev/null", "a character device")])
def test_devices_are_refused_without_reading(device, kind):
    if not os.path.exists(device):
        pytest.skip(f"no {device}")
    out = _finishes(lambda: load_environment(device))
    assert str(out["error"]) == f"{device}: cannot read file: not a regular file ({kind})"


def test_directory_and_unreadable_files(tmp_path):
    assert str(_finishes(lambda: load_environment(tmp_path))["error"]) == f"{tmp_path}: cannot read file: not a regular file (a directory)"
    path = write(tmp_path, SMALL)
    path.chmod(0)
    try:
        if os.access(path, os.R_OK):
            pytest.skip("running as a user who reads any file")
        fails(path, field="", fragment="cannot read file: Permission denied")
    finally:
        path.chmod(0o644)


def test_vertex_limit(tmp_path, monkeypatch):
    d = parse_yaml(SMALL, "s")
    d["boundary"] = [[0.0, 0.0]] * 2_000_000
    with pytest.raises(EnvironmentFileError, match=r"^<memory>: boundary: 2000000 vertices, more than the limit of 100000 per polygon$"):
        environment_from_dict(d)
    # the same from a file, with the limit lowered so that the file stays small
    monkeypatch.setattr(environment_fields, "MAX_POLYGON_VERTICES", 50)
    ring = ", ".join(f"[{10 * k / 60:.4f}, 0]" for k in range(60))
    fails(SMALL.replace("[[4, 2], [6, 2], [6, 5], [4, 5]]", f"[{ring}]"), tmp_path, "obstacles[0].polygon", "60 vertices, more than the limit of 50")


@pytest.mark.parametrize(
    "number, fragment",
    [
        ("1" * 400, "out of range: at most 1e+06 m in size, got 11111111111111111111...11111111 (400 digits)"),
        ("1" * 5000, "out of range: at most 1e+06 m in size, got 11111111111111111111...11111111 (5000 digits)"),
        ("-" + "9" * 5000, "out of range"),
        ("1" * 400 + ".5", "(401 digits)"),
        ("1e300", "out of range: at most 1e+06 m in size, got 1e+300"),
        ("-1e300", "out of range"),
        ("1e400", "out of range: at most 1e+06 m in size, got 1e400"),
        ("1000001", "out of range"),
        (".inf", "expected a finite number, got inf"),
        ("-.inf", "expected a finite number, got -inf"),
        (".nan", "expected a finite number, got nan"),
    ],
)
def test_huge_numbers(tmp_path, number, fragment):
    fails(SMALL.replace("[[0, 0], [10, 0]", f"[[{number}, 0], [10, 0]"), tmp_path, "boundary[0][0]", fragment)
    fails(SMALL.replace("radius: 0.2,", f"radius: {number},"), tmp_path, "robot.radius", "")
    fails(SMALL.replace("radius: 0.5}", f"radius: {number}}}"), tmp_path, "regions[1].circle.radius", "")


def test_coordinates_near_the_limit_work(tmp_path):
    text = SMALL.replace("[[0, 0], [10, 0], [10, 10], [0, 10]]", "[[-1e6, -1e6], [1e6, -1e6], [1e6, 1e6], [-1e6, 1e6]]")
    assert load_environment(write(tmp_path, text)).boundary.area == pytest.approx(4e12)


# --------------------------------------------------------------------------- encodings


def test_bom_and_crlf_work(tmp_path):
    plain = load_environment(write(tmp_path, SMALL, "plain.yaml"))
    for data in [codecs.BOM_UTF8 + SMALL.encode(), SMALL.replace("\n", "\r\n").encode(), codecs.BOM_UTF8 + SMALL.replace("\n", "\r\n").encode()]:
        env = load_environment(write(tmp_path, data, "other.yaml"))
        assert env.region_ids == plain.region_ids and env.boundary.equals(plain.boundary)
    block = SMALL + "mission: |\n  F rwd1\n  & F base\n"
    assert load_environment(write(tmp_path, block.replace("\n", "\r\n"))).mission == "F rwd1\n& F base\n"


@pytest.mark.parametrize(
    "data, field, fragment",
    [
        (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", "", "a binary file (a NUL byte at offset 8), not UTF-8 text"),
        (SMALL.replace("small", "caf\u00e9").encode("latin-1"), "line 1, column 10", "not UTF-8 text (byte 0xe9; Latin-1"),
        (SMALL.encode("utf-16"), "", "UTF-16 text; save it as UTF-8"),
        (SMALL.encode("utf-16-le"), "", "looks like UTF-16 text"),
        (SMALL.encode("utf-16-be"), "", "looks like UTF-16 text"),
        (SMALL.encode("utf-32"), "", "UTF-32 text"),
        (b"name: \xff\xfe\n", "line 1, column 7", "not UTF-8 text (byte 0xff"),
    ],
)
def test_bad_encodings(tmp_path, data, field, fragment):
    fails(write(tmp_path, data), field=field, fragment=fragment)


def test_utf8_names_in_the_title_work(tmp_path):
    assert load_environment(write(tmp_path, SMALL.replace("name: small", "name: café ½ $\\alpha$"))).name == "café ½ $\\alpha$"


# --------------------------------------------------------------------------- valid but unusual


def test_no_obstacles(tmp_path):
    base = SMALL[: SMALL.index("obstacles:")]
    for tail in ["", "obstacles: []\n", "obstacles:\n"]:
        env = load_environment(write(tmp_path, base + tail))
        assert env.obstacles == () and len(env.regions) == 2


def test_single_region_with_one_property(tmp_path):
    text = SMALL[: SMALL.index("  - {id: r2")]
    env = load_environment(write(tmp_path, text + "mission: 'true'\n"))
    assert env.region_ids == ("r1",) and env.region("r1").properties == ("base",) and env.mission == "true"
    assert env.region("r1").kind == "deterministic" and env.model == "nondeterministic"


def test_touching_shapes_and_regions_on_the_boundary(tmp_path):
    text = SMALL.replace("[[1, 1], [2, 1], [2, 2], [1, 2]]", "[[0, 0], [4, 0], [4, 2], [0, 2]]")
    assert load_environment(write(tmp_path, text)).region("r1").polygon.bounds == (0.0, 0.0, 4.0, 2.0)


# --------------------------------------------------------------------------- names and echoes


@pytest.mark.parametrize("name", ["$x$", "r 1", "r\u00e91", "1r", "a" * 65, "r1\n", ""])
def test_ids_are_validated(tmp_path, name):
    d = parse_yaml(SMALL, "s")
    d["regions"][1]["id"] = name
    with pytest.raises(EnvironmentFileError, match=r"^<memory>: regions\[1\]\.id: expected an identifier") as info:
        environment_from_dict(d)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("name", ["$a$", "a" * 65, "a\u00e9", "a-b"])
def test_property_names_are_validated(name):
    d = parse_yaml(SMALL, "s")
    d["regions"][1]["properties"] = [name]
    with pytest.raises(EnvironmentFileError, match=r"^<memory>: regions\[1\]\.properties\[0\]: property names are"):
        environment_from_dict(d)


@pytest.mark.parametrize("name, fragment", [("a\nb", "found '\\n'"), ("a\x1b[2Jb", "'\\x1b'"), ("x" * 201, "longer than 200"), ("a\u2028b", "found")])
def test_environment_name_is_one_printable_line(name, fragment):
    d = parse_yaml(SMALL, "s")
    d["name"] = name
    with pytest.raises(EnvironmentFileError, match=r"^<memory>: name: ") as info:
        environment_from_dict(d)
    assert fragment in str(info.value) and "\n" not in str(info.value) and "\x1b" not in str(info.value)


def test_control_characters_are_escaped_in_messages(tmp_path):
    err = fails(SMALL + '"\\e[2J\\x07": 1\n', tmp_path, "'\\x1b[2J\\x07'", "unknown key")
    assert "\x1b" not in str(err)
    fails(SMALL.replace("initial_region: r1", 'initial_region: "\\e[31mred"'), tmp_path, "initial_region", "unknown region '\\x1b[31mred'")
    fails(SMALL + 'mission: "F a \\e[2J"\n', tmp_path, "mission", "control character")
    long_key = "k" * 1000  # YAML allows implicit keys of up to 1024 characters
    err = fails(SMALL + f"{long_key}: 1\n", tmp_path, None, "unknown key")
    # the key is cut short; the rest is the path and the list of the known keys
    known = str(err).rsplit("(known: ", 1)[-1]
    assert "k" * 100 not in str(err) and len(str(err)) - len(known) - len(str(tmp_path)) < 150


def test_initial_region_message_is_bounded(tmp_path):
    d = parse_yaml(SMALL, "s")
    d["regions"] = [{"id": f"r{k}", "polygon": [[k * 0.1, 0], [k * 0.1 + 0.05, 0], [k * 0.1 + 0.05, 0.05]], "properties": ["a"]} for k in range(90)]
    d["obstacles"] = []
    d["initial_region"] = "nowhere"
    with pytest.raises(EnvironmentFileError, match=r"regions are r0, r1, .*, r19, \.\.\. \(90 regions\)$"):
        environment_from_dict(d)


# --------------------------------------------------------------------------- colours


def test_colours_without_matplotlib():
    """Loading an environment with the usual colours does not import matplotlib."""
    code = (
        "import sys, quadlab\n"
        "env = quadlab.load_environment('data/surveillance.yaml')\n"
        "assert env.colors['rwd1'] == 'green'\n"
        "print('matplotlib' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"


def test_is_color_agrees_with_matplotlib():
    import matplotlib.colors as mcolors

    samples = list(mcolors.CSS4_COLORS) + list(mcolors.TABLEAU_COLORS) + list(mcolors.BASE_COLORS)
    samples += [c.upper() for c in list(mcolors.CSS4_COLORS)[:20]] + ["Tab:Blue", "TAB:RED"]
    samples += ["#abc", "#abcd", "#aabbcc", "#aabbcc80", "#ab", "#abcde", "#gggggg", "C0", "C12", "c0", "none", "None"]
    samples += ["0.5", "0", "1", "1.0", "1.5", "-0.1", " 0.5", "nan", "inf", "1e-1"]
    samples += ["xkcd:sky blue", "xkcd:nothing", "notacolour", "", " red", "red ", "gray0", "grey50", "rgb(1,2,3)"]
    for c in samples:
        assert is_color(c) == mcolors.is_color_like(c), c
    assert not is_color(5) and not is_color(None)


def test_bad_colours(tmp_path):
    fails(SMALL + "colors: {base: notacolour}\n", tmp_path, "colors.base", "not a colour: 'notacolour'")
    fails(SMALL + "colors: {base: 5}\n", tmp_path, "colors.base", "not a colour: 5")
    fails(SMALL + "colors: {Base: red}\n", tmp_path, "colors.Base", "keys are property names")
    env = load_environment(write(tmp_path, SMALL + "colors: {base: '#336699', rwd1: 'xkcd:sky blue', dmg1: '0.25'}\n"))
    assert env.color("base") == "#336699" and env.color("rwd1") == "xkcd:sky blue"


# --------------------------------------------------------------------------- library API


def test_library_arguments_are_checked(tmp_path):
    with pytest.raises(TypeError, match="load_environment: path must be a str or os.PathLike, got NoneType"):
        load_environment(None)
    with pytest.raises(TypeError, match="got int"):
        load_environment(3)
    path = write(tmp_path, SMALL)
    for bad in [0, -1, True, "10", 1.5, None]:
        with pytest.raises(InputError, match=r"^--max-input-bytes \(max_bytes\): expected a positive number of bytes"):
            load_environment(path, max_bytes=bad)
    with pytest.raises(TypeError, match="environment_from_dict: source must be a str"):
        environment_from_dict(parse_yaml(SMALL, "s"), source=Path("x"))
    with pytest.raises(TypeError, match="read_text: path must be"):
        read_text(b"\x00")


def test_data_survives_copy(tmp_path):
    """The reader's data is plain: lists, dicts, str, int, float, bool, None."""
    data = parse_yaml(SMALL + "mission: F base\n", "s")
    assert copy.deepcopy(data) == data
    assert yaml.safe_load(yaml.safe_dump(data)) == data


def test_numpy_numbers_from_a_programs_dict():
    import numpy as np

    d = parse_yaml(SMALL, "s")
    d["robot"]["radius"] = np.float32(0.2)
    d["boundary"] = [[np.int64(x), np.float64(y)] for x, y in d["boundary"]]
    d["regions"][0]["polygon"] = tuple(tuple(p) for p in d["regions"][0]["polygon"])
    env = environment_from_dict(d)
    assert env.robot.radius == pytest.approx(0.2) and type(env.robot.radius) is float
    assert env.boundary.area == 100.0
    d["robot"]["radius"] = np.bool_(True)
    with pytest.raises(EnvironmentFileError, match=r"robot\.radius: expected a finite number"):
        environment_from_dict(d)
