#!/usr/bin/env python3
"""A vehicle-side MAVLink peer written with pymavlink, for halo's link tests.

It plays the autopilot: heartbeats and positions out; answers the mission upload
(dropping one MISSION_REQUEST_INT on purpose, so halo has to retry), DO_REPOSITION,
DO_SET_MISSION_CURRENT and the failsafe commands with COMMAND_ACK. After `--silence-after`
accepted hops it stops its heartbeat for `--silence-s` seconds, to trip halo's link-loss
failsafe, and measures how long after its last heartbeat the failsafe command arrived.

pymavlink decodes every frame halo sends and checks every signature (MAVLINK20=1 and a
shared key); the report on stdout (JSON) counts what it saw, so the Rust test can check it.
The first stdout line is the UDP port it listens on.
"""

import argparse
import json
import math
import os
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mav  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--key-hex", default="")
    ap.add_argument("--drop-request", type=int, default=1)
    ap.add_argument("--silence-after", type=int, default=1)
    ap.add_argument("--silence-s", type=float, default=2.5)
    ap.add_argument("--duration-s", type=float, default=20.0)
    ap.add_argument("--idle-exit-s", type=float, default=1.5)
    # Where the vehicle says it is (GLOBAL_POSITION_INT), degrees * 1e7.
    ap.add_argument("--lat-e7", type=int, default=399637000)
    ap.add_argument("--lon-e7", type=int, default=-751566000)
    # Fly towards each accepted hop at this speed (0: stay put), so a live-camera flight
    # sees the ground move under it.
    ap.add_argument("--move-mps", type=float, default=0.0)
    args = ap.parse_args()

    conn = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=1, source_component=1)
    print(conn.port.getsockname()[1], flush=True)
    if args.key_hex:
        # No allow_unsigned_callback: unsigned frames from halo are rejected and counted.
        conn.setup_signing(bytes.fromhex(args.key_hex), sign_outgoing=True, link_id=0)

    report = {
        "messages": {},
        "heartbeats_from_halo": 0,
        "mission_count": None,
        "mission_items": {},
        "item_sends": {},
        "dropped_request": None,
        "mission_acked": False,
        # Seconds from halo's MISSION_COUNT to this side's MISSION_ACK (the last upload).
        "upload_s": None,
        "repositions": [],
        "mission_current": [],
        "failsafe": [],
        "bad_frames": 0,
    }
    start = time.monotonic()
    last_heartbeat_sent = 0.0
    last_position_sent = 0.0
    last_from_halo = None
    hops_accepted = 0
    silence_until = None
    silence_started = False
    dropped = False
    count_at = None

    halo = [0, 0]
    position = [float(args.lat_e7), float(args.lon_e7)]
    target = None
    last_move = time.monotonic()

    def move(now):
        nonlocal last_move
        dt, last_move = now - last_move, now
        if target is None or args.move_mps <= 0.0:
            return
        # Degrees x 1e7 to metres near the position (plenty at hop distances).
        m_per_lat = 111_320.0 / 1e7
        m_per_lon = m_per_lat * math.cos(math.radians(position[0] / 1e7))
        dn = (target[0] - position[0]) * m_per_lat
        de = (target[1] - position[1]) * m_per_lon
        dist = math.hypot(dn, de)
        step = min(dist, args.move_mps * dt)
        if dist > 0.0:
            position[0] += dn / dist * step / m_per_lat
            position[1] += de / dist * step / m_per_lon

    def send_request(seq):
        conn.mav.mission_request_int_send(halo[0], halo[1], seq)

    def ack(command):
        conn.mav.command_ack_send(command, mav.MAV_RESULT_ACCEPTED)

    while time.monotonic() - start < args.duration_s:
        now = time.monotonic()
        silent = silence_until is not None and now < silence_until
        if not silent and now - last_heartbeat_sent >= 0.2 and last_from_halo is not None:
            conn.mav.heartbeat_send(
                mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, 0, 0, mav.MAV_STATE_ACTIVE
            )
            last_heartbeat_sent = now
        move(now)
        if last_from_halo is not None and now - last_position_sent >= 0.5:
            conn.mav.global_position_int_send(
                int((now - start) * 1000),
                int(position[0]),
                int(position[1]),
                50000,
                40000,
                0,
                0,
                0,
                0,
            )
            last_position_sent = now
        if last_from_halo is not None and now - last_from_halo > args.idle_exit_s:
            break

        msg = conn.recv_match(blocking=True, timeout=0.02)
        if msg is None:
            continue
        # Stamp what arrived when it arrived, not when the wait began.
        now = time.monotonic()
        kind = msg.get_type()
        if kind == "BAD_DATA":
            report["bad_frames"] += 1
            continue
        last_from_halo = now
        halo[0], halo[1] = msg.get_srcSystem(), msg.get_srcComponent()
        report["messages"][kind] = report["messages"].get(kind, 0) + 1
        if kind == "HEARTBEAT":
            report["heartbeats_from_halo"] += 1
        elif kind == "MISSION_COUNT":
            report["mission_count"] = msg.count
            count_at = now
            send_request(0)
        elif kind == "MISSION_ITEM_INT":
            seq = msg.seq
            report["mission_items"][str(seq)] = [msg.x, msg.y, msg.z, msg.frame, msg.command]
            report["item_sends"][str(seq)] = report["item_sends"].get(str(seq), 0) + 1
            nxt = seq + 1
            if nxt == args.drop_request and not dropped:
                # The request "goes missing": halo must time out and send item `seq` again.
                dropped = True
                report["dropped_request"] = nxt
                continue
            if nxt < (report["mission_count"] or 0):
                send_request(nxt)
            else:
                conn.mav.mission_ack_send(halo[0], halo[1], mav.MAV_MISSION_ACCEPTED)
                report["mission_acked"] = True
                if count_at is not None:
                    report["upload_s"] = time.monotonic() - count_at
        elif kind == "COMMAND_INT" and msg.command == mav.MAV_CMD_DO_REPOSITION:
            if msg.x == 2**31 - 1 and msg.y == 2**31 - 1:
                report["failsafe"].append(
                    {"action": "hold", "after_last_heartbeat_s": now - last_heartbeat_sent}
                )
            else:
                report["repositions"].append([msg.x, msg.y, msg.z, msg.frame])
                target = (float(msg.x), float(msg.y))
                hops_accepted += 1
            ack(msg.command)
        elif kind == "COMMAND_LONG" and msg.command == mav.MAV_CMD_DO_SET_MISSION_CURRENT:
            report["mission_current"].append(int(msg.param1))
            item = report["mission_items"].get(str(int(msg.param1)))
            if item is not None:
                target = (float(item[0]), float(item[1]))
            hops_accepted += 1
            ack(msg.command)
            conn.mav.mission_current_send(int(msg.param1))
        elif kind == "COMMAND_LONG" and msg.command == mav.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            report["failsafe"].append(
                {"action": "rtl", "after_last_heartbeat_s": now - last_heartbeat_sent}
            )
            ack(msg.command)
        if hops_accepted >= args.silence_after and not silence_started:
            silence_started = True
            silence_until = time.monotonic() + args.silence_s

    sig = conn.mav.signing
    report["signing"] = {
        "enabled": bool(args.key_hex),
        "good": sig.goodsig_count,
        "bad": sig.badsig_count,
        "unsigned": sig.unsigned_count,
        "rejected": sig.reject_count,
    }
    report["seconds"] = time.monotonic() - start
    json.dump(report, sys.stdout)
    print(flush=True)


if __name__ == "__main__":
    main()
