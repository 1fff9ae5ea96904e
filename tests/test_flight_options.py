"""``quadlab simulate``'s options and the FlightConfig fields they set: a bad
value is a FlightConfigError that carries its field, and the command names the
option from the one table (``quadlab.cli._common.OPTIONS``), no message parsing."""

from __future__ import annotations

import pickle

import pytest

from quadlab.cli._common import OPTIONS, message_of
from quadlab.errors import FlightConfigError
from quadlab.simulation.flight_config import FlightConfig, Profile

SURVEILLANCE = "data/surveillance.yaml"

#: Each simulate option with a bad value, the field the library names and the
#: line the command prints (the options' text, as before the table).
BAD = [
    (["--noise", "0.9"], "mocap.noise_std", "--noise: mocap.noise_std must be <= 0.5, got 0.9"),
    (["--dropout", "1.5"], "mocap.dropout", "--dropout: mocap.dropout must be <= 0.99, got 1.5"),
    (["--latency", "-0.1"], "mocap.latency", "--latency: mocap.latency must be >= 0, got -0.1"),
    (["--gust", "1,2"], "gust", "--gust: expected START,DURATION,FX,FY, got '1,2'"),
    (["--gust", "1,0,0,1"], "gust", "--gust: gust.duration must be > 0, got 0"),
    (["--seed", "-2"], "seed", "--seed: seed must be >= 0, got -2"),
    (["--max-time", "0"], "max_time", "--max-time: max_time must be > 0, got 0"),
    (["--speed", "50"], "profile.cruise_speed", "--speed: profile.cruise_speed must be <= 5, got 50"),
    (["--camera-noise", "0.1"], "camera_noise", "--camera-noise: camera_noise is only for sensing camera, not 'projector'"),
    (["--sensing", "camera", "--camera-resolution", "4"], "camera_resolution",
     "--camera-resolution: camera_resolution must be >= 8, got 4"),
    (["--sensing", "camera", "--camera-resolution", "5000"], "camera_resolution",
     "--camera-resolution: camera_resolution must be <= 1024, got 5000"),
    (["--fidelity", "fast", "--latency", "0.01"], "mocap.latency",
     "--latency: fidelity fast cannot model motion-capture latency (use fidelity exact)"),
]


def _config(argv):
    """The FlightConfig the options describe, built as the library's caller would."""
    opts = dict(zip(argv[::2], argv[1::2]))
    camera = {k: float(opts[o]) if k == "camera_noise" else int(opts[o])
              for k, o in (("camera_noise", "--camera-noise"), ("camera_resolution", "--camera-resolution")) if o in opts}
    return FlightConfig.from_parameters(
        noise=float(opts.get("--noise", 0.0005)), dropout=float(opts.get("--dropout", 0)),
        latency=float(opts.get("--latency", 0)), gust=opts.get("--gust"), seed=int(opts.get("--seed", 0)),
        max_time=float(opts.get("--max-time", 300)), profile=Profile(cruise_speed=float(opts.get("--speed", 0.5))),
        fidelity=opts.get("--fidelity", "exact"), sensing=opts.get("--sensing", "projector"), **camera)


@pytest.mark.parametrize("argv, field, line", BAD)
def test_the_error_carries_its_field_and_the_command_names_the_option(cli, argv, field, line):
    with pytest.raises(FlightConfigError) as info:
        _config(argv)
    err = info.value
    assert err.field == field and OPTIONS[field] == line.split(":")[0]
    assert message_of(err) == line
    assert not str(err).startswith("--")  # the library's own message names the field, not the option
    code, out, stderr = cli("simulate", SURVEILLANCE, *argv)
    assert code == 2 and out == ""
    assert stderr.splitlines() == [f"quadlab: {line}"]


def test_fields_without_an_option_keep_the_library_message():
    with pytest.raises(FlightConfigError) as info:
        FlightConfig.from_dict({"loop": {"log_rate": 0}})
    assert info.value.field == "loop.log_rate" and "loop.log_rate" not in OPTIONS
    assert message_of(info.value) == str(info.value) == "loop.log_rate must be >= 1, got 0"
    assert FlightConfigError("no field here").message_with(OPTIONS) == "no field here"


@pytest.mark.parametrize("err", [FlightConfigError.at("gust", "expected START,DURATION,FX,FY, got '1'"),
                                 FlightConfigError("seed must be >= 0, got -1", field="seed")])
def test_the_field_survives_pickling(err):  # campaign workers send errors back
    back = pickle.loads(pickle.dumps(err))
    assert (str(back), back.field, back.reason, message_of(back)) == (str(err), err.field, err.reason, message_of(err))
