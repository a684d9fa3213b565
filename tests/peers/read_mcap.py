#!/usr/bin/env python3
"""Reads a halo flight log with the `mcap` package (an implementation we did not write).

Prints a JSON report: the summary's statistics and per-channel counts, and for every topic
the schema, the encodings, how many messages decoded as JSON, the properties of its schema
that some message lacked, and the first and last message (grids without their data, whose
decoded length is checked against the layout instead). Exits 1 if the file has no summary
(a log that was not finalised).
"""

import base64
import json
import sys

from mcap.reader import make_reader


def main():
    path = sys.argv[1]
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        if summary is None or summary.statistics is None:
            print(json.dumps({"error": "no summary: the log was not finalised"}))
            return 1
        stats = summary.statistics
        topics = {}
        for channel in summary.channels.values():
            schema = summary.schemas[channel.schema_id]
            topics[channel.topic] = {
                "schema": schema.name,
                "schema_encoding": schema.encoding,
                "message_encoding": channel.message_encoding,
                "summary_count": stats.channel_message_counts.get(channel.id, 0),
                "decoded": 0,
                "missing_properties": [],
                "bad_grids": 0,
                "first": None,
                "last": None,
            }
        properties = {
            s.name: sorted(json.loads(s.data).get("properties", {}).keys())
            for s in summary.schemas.values()
        }
        last_time = 0
        out_of_order = 0
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            entry = topics[channel.topic]
            value = json.loads(message.data)
            entry["decoded"] += 1
            for key in properties[schema.name]:
                if key not in value and key not in entry["missing_properties"]:
                    entry["missing_properties"].append(key)
            if schema.name == "foxglove.Grid":
                data = base64.b64decode(value["data"])
                stride = value["row_stride"]
                if stride != value["column_count"] * value["cell_stride"] or len(data) % stride:
                    entry["bad_grids"] += 1
                value["rows"] = len(data) // stride
                del value["data"]
            if message.log_time < last_time:
                out_of_order += 1
            last_time = max(last_time, message.log_time)
            if entry["first"] is None:
                entry["first"] = value
            entry["last"] = value
    print(
        json.dumps(
            {
                "message_count": stats.message_count,
                "channel_count": stats.channel_count,
                "start_ns": stats.message_start_time,
                "end_ns": stats.message_end_time,
                "out_of_order": out_of_order,
                "topics": topics,
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
