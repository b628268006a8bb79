#!/usr/bin/env python3
"""Reads a Flockmesh run.mcap with the independent Python `mcap` reader and
prints what the tests check, as one JSON object on stdout.

    read_mcap.py summary FILE   # a finished file: its summary and every message
    read_mcap.py recover FILE   # a file cut short (a killed run): what survives

`summary` reads the file through its summary (make_reader; the summary
must be there), decodes every protobuf message with the schemas the file
carries (mcap-protobuf-support), and reports per channel its topic, schema,
encodings, the statistics' count and the count of messages read; and for
each `/robot/<id>/pose` every position, so the test can compare them with
trajectory.csv.

`recover` reads the records in order without the summary (as `mcap recover`
does), stops at the first damaged record, and reports the messages per
topic that were complete and decodable.
"""

import json
import sys

from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap.records import Channel, Schema, Message
from mcap_protobuf.decoder import DecoderFactory


def summary(path):
    out = {"channels": {}, "poses": {}, "states": {}, "events": []}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        s = reader.get_summary()
        if s is None:
            raise SystemExit(f"{path}: no summary")
        header = reader.get_header()
        out["library"] = header.library
        out["profile"] = header.profile
        out["chunks"] = len(s.chunk_indexes)
        out["message_count"] = s.statistics.message_count
        for cid, ch in s.channels.items():
            sc = s.schemas.get(ch.schema_id)
            out["channels"][ch.topic] = {
                "schema": sc.name if sc else None,
                "schema_encoding": sc.encoding if sc else None,
                "message_encoding": ch.message_encoding,
                "stats_count": s.statistics.channel_message_counts.get(cid, 0),
                "read": 0,
            }
        last = {}
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            c = out["channels"][channel.topic]
            c["read"] += 1
            if last.get(channel.topic, -1) > message.log_time:
                raise SystemExit(f"{channel.topic}: log times out of order")
            last[channel.topic] = message.log_time
            topic = channel.topic
            if topic.startswith("/robot/") and topic.endswith("/pose"):
                rid = topic.split("/")[2]
                p = decoded.pose.position
                out["poses"].setdefault(rid, []).append(
                    [message.log_time, p.x, p.y, p.z])
            elif topic.startswith("/robot/") and topic.endswith("/state"):
                rid = topic.split("/")[2]
                out["states"].setdefault(rid, []).append(
                    [decoded.tick, decoded.safe.x, decoded.safe.y, decoded.safe.z,
                     decoded.grad.x, len(decoded.neighbours)])
            elif topic == "/events":
                out["events"].append({"name": decoded.name, "message": decoded.message})
            elif topic == "/scene" and "scene_entities" not in out:
                out["scene_entities"] = [e.id for e in decoded.entities]
    return out


def recover(path):
    out = {"topics": {}, "error": None, "last_log_time": None}
    schemas, channels = {}, {}
    factory = DecoderFactory()
    decoders = {}
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    ch = channels[record.channel_id]
                    sc = schemas[ch.schema_id]
                    dec = decoders.get(ch.id)
                    if dec is None:
                        dec = factory.decoder_for(ch.message_encoding, sc)
                        decoders[ch.id] = dec
                    dec(record.data)  # raises if the message is damaged
                    out["topics"][ch.topic] = out["topics"].get(ch.topic, 0) + 1
                    out["last_log_time"] = max(out["last_log_time"] or 0, record.log_time)
        except Exception as e:  # the cut: the first incomplete record
            out["error"] = f"{type(e).__name__}: {e}"
    return out


def main():
    if len(sys.argv) != 3 or sys.argv[1] not in ("summary", "recover"):
        raise SystemExit(__doc__)
    fn = summary if sys.argv[1] == "summary" else recover
    json.dump(fn(sys.argv[2]), sys.stdout)


if __name__ == "__main__":
    main()
