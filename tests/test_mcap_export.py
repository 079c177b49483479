"""MCAP export: bit-exact round trip against log.npz, CRC-validated reading, schemas."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from quadctl.core.errors import QuadctlError
from quadctl.sim.mcap_log import GROUPS, LOG_TOPIC, STATUS_TOPIC, read_mcap, write_mcap
from quadctl.sim.result import SimResult


@pytest.fixture(scope="module")
def flight(flyart, tmp_path_factory):
    """Return a 1.5 s figure-8 at 1 kHz (geometric law), saved as log.npz and log.mcap."""
    from quadctl.controllers import get_controller
    from quadctl.sim.api import simulate
    from quadctl.sim.config import SimConfig
    from quadctl.sim.scenarios import build_scenario

    sc = build_scenario("figure8", flyart, omega=0.5, duration=1.5)
    res = simulate(
        get_controller("geometric"),
        sc.reference,
        gains="thesis",
        vehicle=flyart,
        config=SimConfig(duration=1.5, dt=1e-3, log_dt=1e-3),  # every step
        meta={"scenario": sc.name},
    )
    out = tmp_path_factory.mktemp("mcap")
    res.save_npz(out / "log.npz")
    write_mcap(res, out / "log.mcap")
    return out


def test_round_trip_is_bit_exact_against_the_npz(flight):
    a = SimResult.load_npz(flight / "log.npz")
    b = read_mcap(flight / "log.mcap", validate=True)
    assert a.t.size == 1500
    for f in dataclasses.fields(SimResult):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if f.name == "meta":
            assert x == y
        else:
            assert np.asarray(x).dtype == np.asarray(y).dtype, f.name
            np.testing.assert_array_equal(x, y, err_msg=f.name)  # bit-exact, not approximately


@pytest.mark.slow
def test_file_passes_the_readers_validation_and_messages_match_their_schemas(flight):
    from jsonschema import Draft202012Validator
    from mcap.reader import StreamReader, make_reader
    from mcap.records import Chunk, DataEnd, Footer, Message

    # every record of the stream, with the CRC of every chunk checked
    kinds = set()
    with open(flight / "log.mcap", "rb") as fh:
        for record in StreamReader(fh, validate_crcs=True).records:
            kinds.add(type(record))
    assert {Chunk, DataEnd, Footer} <= kinds or {Message, DataEnd, Footer} <= kinds
    with open(flight / "log.mcap", "rb") as fh:
        reader = make_reader(fh, validate_crcs=True)
        summary = reader.get_summary()
        counts = summary.statistics.channel_message_counts
        by_topic = {c.topic: counts[cid] for cid, c in summary.channels.items()}
        assert by_topic[LOG_TOPIC] == 1500 and by_topic[STATUS_TOPIC] == 1
        assert by_topic["/tf"] == by_topic["/pose"] == 150  # 100 Hz of a 1 kHz log
        assert by_topic["/tf_static"] == by_topic["/reference/path"] == 1
        validators = {}
        seen = {}
        for schema, channel, message in reader.iter_messages():
            assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
            v = validators.setdefault(schema.id, Draft202012Validator(json.loads(schema.data)))
            n = seen.get(channel.topic, 0)
            if n < 50:  # validate the first 50 messages of each topic
                Draft202012Validator.check_schema(v.schema)
                v.validate(json.loads(message.data))
            seen[channel.topic] = n + 1


def test_schema_states_every_unit(flight):
    from mcap.reader import make_reader

    with open(flight / "log.mcap", "rb") as fh:
        summary = make_reader(fh).get_summary()
    log = next(s for s in summary.schemas.values() if s.name == "quadctl.Log")
    doc = json.loads(log.data)
    for group, (_, fields) in GROUPS.items():
        for f in fields:
            node = doc["properties"][group]["properties"][f.key]
            leaves = node["properties"].values() if f.components else [node]
            for leaf in leaves:
                assert leaf["description"].endswith("]") and "[" in leaf["description"]
    first = json.loads(
        next(make_reader(open(flight / "log.mcap", "rb")).iter_messages(topics=[LOG_TOPIC]))[2].data
    )
    assert set(first) == {"t", *GROUPS}
    assert set(first["rotors"]["speed"]) == {"1", "2", "3", "4"}


def test_foxglove_frames_put_the_vehicle_where_the_log_says(flight):
    from mcap.reader import make_reader

    a = SimResult.load_npz(flight / "log.npz")
    with open(flight / "log.mcap", "rb") as fh:
        msgs = [json.loads(m.data) for _, _, m in make_reader(fh).iter_messages(topics=["/tf"])]
    tf = msgs[10]["transforms"][0]
    assert tf["parent_frame_id"] == "ned" and tf["child_frame_id"] == "base_link"
    i = 100  # the 11th message at 100 Hz is log sample 100
    np.testing.assert_array_equal([tf["translation"][c] for c in "xyz"], a.pos_E[i])
    np.testing.assert_array_equal([tf["rotation"][c] for c in "wxyz"], a.quat_wxyz[i])
    assert tf["timestamp"] == {"sec": 0, "nsec": int(round(a.t[i] * 1e9))}


def test_bad_inputs_are_clear_errors(flight, tmp_path):
    a = SimResult.load_npz(flight / "log.npz")
    bad = dataclasses.replace(a, pos_E=np.where(a.t[:, None] > 1.0, np.nan, a.pos_E))
    with pytest.raises(QuadctlError, match="non-finite"):
        write_mcap(bad, tmp_path / "x.mcap")
    assert not (tmp_path / "x.mcap").exists()
    (tmp_path / "junk.mcap").write_bytes(b"not an mcap file at all")
    with pytest.raises(QuadctlError, match="cannot read MCAP log"):
        read_mcap(tmp_path / "junk.mcap")
