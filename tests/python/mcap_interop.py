#!/usr/bin/env python3
"""MCAP interchange between feeddiag and the Python `mcap` package (pip install mcap).

  mcap_interop.py check FILE.mcap EXPECTED.json
      Read FILE.mcap (written by feeddiag) with the Python reader, validating CRCs, and
      compare every sample bit for bit, the timestamps and the metadata with EXPECTED.json
      ({"topic", "samples", "metadata", "block_len", "sample_rate_hz", "start_time_s"}).
  mcap_interop.py write FILE.mcap EXPECTED.json COMPRESSION
      Write FILE.mcap with the Python writer (COMPRESSION: none, lz4, zstd) and the
      samples it holds to EXPECTED.json, for feeddiag to read back.

Exit status 0 on success; prints what differs and exits 1 otherwise.
"""
import json
import math
import struct
import sys

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer


def bits(x):
    return struct.pack("<d", x)


def fail(msg):
    print("FAIL:", msg)
    sys.exit(1)


def check(path, expected_path):
    with open(expected_path) as f:
        exp = json.load(f)
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        if summary is None:
            fail("no summary section")
        if not summary.chunk_indexes:
            fail("no chunk indexes")
        comp = {c.compression for c in summary.chunk_indexes}
        if comp != {"zstd"}:
            fail(f"chunk compression {comp}, expected zstd")
        channels = [c for c in summary.channels.values() if c.topic == exp["topic"]]
        if len(channels) != 1:
            fail(f"topic {exp['topic']} not found: {[c.topic for c in summary.channels.values()]}")
        ch = channels[0]
        if ch.message_encoding != "json":
            fail(f"message encoding {ch.message_encoding}")
        schema = summary.schemas[ch.schema_id]
        if schema.encoding != "jsonschema" or schema.name != "feeddiag.VibrationBlock":
            fail(f"schema {schema.name} {schema.encoding}")
        json.loads(schema.data)  # the schema itself is valid JSON
        for k, v in exp["metadata"].items():
            if ch.metadata.get(k) != v:
                fail(f"channel metadata {k}: {ch.metadata.get(k)!r} != {v!r}")
        fs = exp["sample_rate_hz"]
        if float(ch.metadata["sample_rate_hz"]) != fs:
            fail("sample_rate_hz metadata")
        meta_records = [m for m in reader.iter_metadata() if m.name == "feeddiag.record"]
        if len(meta_records) != 1 or meta_records[0].metadata["units"] != exp["metadata"]["units"]:
            fail("feeddiag.record metadata record")
        samples = []
        n_msgs = 0
        for _, channel, message in reader.iter_messages(topics=[exp["topic"]]):
            body = json.loads(message.data)
            first = body["first_sample_index"]
            if first != len(samples):
                fail(f"message {n_msgs}: first_sample_index {first}, expected {len(samples)}")
            want_t = round((exp["start_time_s"] + first / fs) * 1e9)
            if abs(message.log_time - want_t) > 1:
                fail(f"message {n_msgs}: log_time {message.log_time}, expected {want_t}")
            ts = body["timestamp"]
            if ts["sec"] * 1_000_000_000 + ts["nsec"] != message.log_time:
                fail("timestamp field != log_time")
            if body["sample_rate_hz"] != fs:
                fail("sample_rate_hz in message")
            samples.extend(body["samples"])
            n_msgs += 1
        want = exp["samples"]
        if len(samples) != len(want):
            fail(f"{len(samples)} samples, expected {len(want)}")
        for i, (a, b) in enumerate(zip(samples, want)):
            if bits(float(a)) != bits(float(b)):
                fail(f"sample {i}: {a!r} != {b!r}")
        if summary.statistics.message_count != n_msgs:
            fail("statistics message count")
    print(f"ok: {len(samples)} samples in {n_msgs} messages, bit-exact")


def write(path, expected_path, compression):
    comp = {"none": CompressionType.NONE, "lz4": CompressionType.LZ4,
            "zstd": CompressionType.ZSTD}[compression]
    fs = 2000.0
    samples = [math.sin(i * 0.05) * 0.3 + i * 1e-7 for i in range(5000)]
    with open(path, "wb") as f:
        w = Writer(f, compression=comp, chunk_size=16 * 1024)
        w.start(profile="", library="python-mcap test")
        other = w.register_schema(name="Other", encoding="jsonschema", data=b'{"type":"object"}')
        sid = w.register_schema(name="Block", encoding="jsonschema",
                                data=json.dumps({"type": "object"}).encode())
        w.register_channel(topic="/other", message_encoding="json", schema_id=other)
        cid = w.register_channel(topic="/vibration/py", message_encoding="json",
                                 schema_id=sid,
                                 metadata={"sample_rate_hz": repr(fs), "units": "g",
                                           "shaft_speed_hz": "25.0", "sensor": "piezo"})
        t0 = 1_000_000_000
        for k, start in enumerate(range(0, len(samples), 250)):
            block = samples[start:start + 250]
            t = t0 + round(start / fs * 1e9)
            w.add_message(channel_id=cid, log_time=t, publish_time=t, sequence=k,
                          data=json.dumps({"samples": block}).encode())
            w.add_message(channel_id=cid - 1, log_time=t, publish_time=t, sequence=k,
                          data=b'{"x": 1}')
        w.add_metadata("rig", {"load_lbf": "25"})
        w.finish()
    with open(expected_path, "w") as f:
        json.dump({"topic": "/vibration/py", "samples": samples, "sample_rate_hz": fs,
                   "start_time_s": 1.0}, f)
    print(f"wrote {len(samples)} samples with {compression}")


if __name__ == "__main__":
    if sys.argv[1] == "check":
        check(sys.argv[2], sys.argv[3])
    elif sys.argv[1] == "write":
        write(sys.argv[2], sys.argv[3], sys.argv[4])
    else:
        fail(f"unknown mode {sys.argv[1]}")
