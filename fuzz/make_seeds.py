#!/usr/bin/env python3
"""Writes the inbound fuzz target's seed inputs (fuzz/seeds/inbound): real MAVLink 2 frames
from pymavlink, unsigned and signed with the target's key, behind each mode byte, so the
fuzzer starts past the CRC instead of having to find one. Run with PYTHONPATH=.py-peers."""

import os
import sys

os.environ["MAVLINK20"] = "1"
from pymavlink.dialects.v20 import common as mav  # noqa: E402


class Sink:
    def write(self, _buf):
        pass


def frames(signed):
    m = mav.MAVLink(Sink(), srcSystem=1, srcComponent=1)
    if signed:
        m.signing.secret_key = bytes([0x5A] * 32)
        m.signing.link_id = 0
        m.signing.sign_outgoing = True
    msgs = [
        m.heartbeat_encode(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, 0, 0, mav.MAV_STATE_ACTIVE),
        m.global_position_int_encode(1000, 399_496_000, -751_862_000, 50_000, 40_000, 100, -50, 0, 9000),
        m.attitude_encode(1000, 0.01, -0.02, 1.5, 0.0, 0.0, 0.0),
        m.mission_request_int_encode(1, 191, 0, 0),
        m.command_ack_encode(mav.MAV_CMD_DO_REPOSITION, mav.MAV_RESULT_ACCEPTED),
        m.mission_item_reached_encode(2),
    ]
    return [msg.pack(m) for msg in msgs]


def nan_frames():
    """A float field may carry NaN (an autopilot's "unknown"): it must decode, and the
    target must not call two decodings of it different (NaN != NaN)."""
    m = mav.MAVLink(Sink(), srcSystem=1, srcComponent=1)
    nan = float("nan")
    msgs = [
        m.attitude_encode(1000, nan, 0.0, 1.5, nan, 0.0, 0.0),
        m.heartbeat_encode(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, 0, 0, mav.MAV_STATE_ACTIVE),
    ]
    return [msg.pack(m) for msg in msgs]


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else "fuzz/seeds/inbound"
    os.makedirs(out, exist_ok=True)
    for signed in (False, True):
        stream = b"".join(frames(signed))
        for mode in range(4):
            if signed != bool(mode & 1):
                continue
            name = f"{'signed' if signed else 'unsigned'}-mode{mode}"
            with open(os.path.join(out, name), "wb") as f:
                f.write(bytes([mode, 7]) + stream)
    with open(os.path.join(out, "unsigned-mode0-nan"), "wb") as f:
        f.write(bytes([0, 7]) + b"".join(nan_frames()))


if __name__ == "__main__":
    main()
