#!/usr/bin/env python3
"""Read feeddiag's diagnosis MCAP files with the Python `mcap` package (pip install mcap).

  mcap_diagnosis.py check-diag FILE.mcap EXPECTED.json
      FILE.mcap was written by `feeddiag diagnose ... --mcap-out`. EXPECTED.json holds
      {"topic", "samples", "sample_rate_hz", "start_time_s", "windows", "summary",
      "metadata"}: every sample is compared bit for bit, every /diagnosis message with the
      window of `diagnose --json` (and its log_time with the window's first sample), the
      summary message, the JSON schemas, and the channel and Metadata records.
  mcap_diagnosis.py meta FILE.mcap
      Print {"channels": {topic: metadata}, "metadata": {name: map}, "schemas": [...],
      "samples": n, "compression": [...]} as JSON, for the caller to check.

Exit status 0 on success; prints what differs and exits 1 otherwise.
"""
import json
import struct
import sys

from mcap.reader import make_reader


def fail(msg):
    print("FAIL:", msg)
    sys.exit(1)


def bits(x):
    return struct.pack("<d", float(x))


def check_diag(path, expected_path):
    with open(expected_path) as f:
        exp = json.load(f)
    fs = exp["sample_rate_hz"]
    t0 = exp["start_time_s"]
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        if summary is None or not summary.chunk_indexes:
            fail("no summary section or chunk indexes")
        comp = {c.compression for c in summary.chunk_indexes}
        if comp != {"zstd"}:
            fail(f"chunk compression {comp}")
        by_topic = {c.topic: c for c in summary.channels.values()}
        for topic, schema_name in [(exp["topic"], "feeddiag.VibrationBlock"),
                                   ("/diagnosis", "feeddiag.WindowDiagnosis"),
                                   ("/diagnosis/summary", "feeddiag.DiagnosisSummary")]:
            ch = by_topic.get(topic)
            if ch is None:
                fail(f"no channel {topic}: {list(by_topic)}")
            if ch.message_encoding != "json":
                fail(f"{topic}: encoding {ch.message_encoding}")
            sc = summary.schemas[ch.schema_id]
            if sc.encoding != "jsonschema" or sc.name != schema_name:
                fail(f"{topic}: schema {sc.name} {sc.encoding}")
            schema = json.loads(sc.data)
            if schema.get("type") != "object" or "properties" not in schema:
                fail(f"{topic}: schema is not an object schema")
        dch = by_topic["/diagnosis"]
        for k, v in exp["metadata"].items():
            if dch.metadata.get(k) != v:
                fail(f"/diagnosis metadata {k}: {dch.metadata.get(k)!r} != {v!r}")
        names = {m.name: m.metadata for m in reader.iter_metadata()}
        if "feeddiag.record" not in names or "feeddiag.diagnosis" not in names:
            fail(f"metadata records {list(names)}")
        if names["feeddiag.diagnosis"].get("fault") != exp["summary"]["fault"]:
            fail("feeddiag.diagnosis fault")
        samples, windows, summaries = [], [], []
        for _, channel, message in reader.iter_messages(log_time_order=False):
            body = json.loads(message.data)
            if channel.topic == exp["topic"]:
                if body["first_sample_index"] != len(samples):
                    fail("vibration blocks out of order")
                samples.extend(body["samples"])
            elif channel.topic == "/diagnosis":
                want_t = round((t0 + body["start_sample"] / fs) * 1e9)
                if abs(message.log_time - want_t) > 1:
                    fail(f"window {body['window']}: log_time {message.log_time} != {want_t}")
                windows.append(body)
            elif channel.topic == "/diagnosis/summary":
                summaries.append(body)
    want = exp["samples"]
    if len(samples) != len(want):
        fail(f"{len(samples)} samples, expected {len(want)}")
    for i, (a, b) in enumerate(zip(samples, want)):
        if bits(a) != bits(b):
            fail(f"sample {i}: {a!r} != {b!r}")
    if windows != exp["windows"]:
        fail(f"{len(windows)} window messages differ from diagnose --json's {len(exp['windows'])}")
    if summaries != [exp["summary"]]:
        fail(f"summary messages {summaries} != {exp['summary']}")
    print(f"ok: {len(samples)} samples bit-exact, {len(windows)} window messages, summary")


def meta(path):
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        n = 0
        for _, channel, message in reader.iter_messages():
            if channel.topic.startswith("/vibration/"):
                n += len(json.loads(message.data)["samples"])
        out = {
            "channels": {c.topic: dict(c.metadata) for c in summary.channels.values()},
            "metadata": {m.name: dict(m.metadata) for m in reader.iter_metadata()},
            "schemas": sorted(s.name for s in summary.schemas.values()),
            "compression": sorted({c.compression for c in summary.chunk_indexes}),
            "samples": n,
        }
    print(json.dumps(out))


if __name__ == "__main__":
    if sys.argv[1] == "check-diag":
        check_diag(sys.argv[2], sys.argv[3])
    elif sys.argv[1] == "meta":
        meta(sys.argv[2])
    else:
        fail(f"unknown mode {sys.argv[1]}")
