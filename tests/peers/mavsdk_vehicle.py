#!/usr/bin/env python3
"""A vehicle built on MAVSDK (the `mavsdk` wheel's C library, a MAVLink implementation we did
not write): its MissionRawServer plugin plays the autopilot's side of the mission upload.

The first stdout line is the UDP port it listens on; once a mission arrives (or after
`--duration-s`) it prints a JSON report: the upload's result and every item received.
MAVSDK does not take halo's signing key, so halo talks to it unsigned.
"""

import argparse
import json
import socket
import threading

from mavsdk.component_type import ComponentType
from mavsdk.mavsdk import Configuration, Mavsdk
from mavsdk.plugins.mission_raw_server import MissionRawServer


def free_udp_port():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration-s", type=float, default=30.0)
    args = ap.parse_args()

    mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.AUTOPILOT))
    port = free_udp_port()
    result = mavsdk.add_any_connection(f"udpin://127.0.0.1:{port}")
    server = MissionRawServer(mavsdk.server_component())
    received = threading.Event()
    report = {"connection": str(result), "missions": []}

    def on_mission(result, plan, _user_data):
        items = [
            {
                "seq": i.seq,
                "frame": i.frame,
                "command": i.command,
                "x": i.x,
                "y": i.y,
                "z": i.z,
                "mission_type": i.mission_type,
            }
            for i in plan.mission_items
        ]
        report["missions"].append({"result": str(result), "items": items})
        received.set()

    server.subscribe_incoming_mission(on_mission)
    print(port, flush=True)
    received.wait(args.duration_s)
    print(json.dumps(report), flush=True)
    mavsdk.destroy()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
