"""A ROS 2 camera and GPS, for halo's `--ros2-camera` source: a Cyclone DDS participant
publishing sensor_msgs/Image, sensor_msgs/CompressedImage (PNG, written here with zlib) and
sensor_msgs/NavSatFix, with good messages and the bad ones a real graph brings: an
unsupported encoding, a buffer shorter than its size says, bytes that are no image, a fix
without a fix. Prints a JSON report of what it sent."""

import argparse
import json
import struct
import sys
import time
import zlib
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.topic import Topic

from ros2_msgs import CompressedImage, Header, Image, NavSatFix, NavSatStatus, Time


def png(width, height, rgb):
    def chunk(kind, body):
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))

    rows = b"".join(b"\x00" + bytes(rgb[y * width * 3:(y + 1) * width * 3]) for y in range(height))
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(rows)) + chunk(b"IEND", b"")


def header():
    t = time.time()
    return Header(stamp=Time(sec=int(t), nanosec=int((t % 1) * 1e9)), frame_id="camera")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--seconds", type=float, default=4.0)
    args = ap.parse_args()
    dp = DomainParticipant(args.domain)
    qos = Qos(Policy.Reliability.Reliable(max_blocking_time=10**9), Policy.Durability.Volatile, Policy.History.KeepLast(5))
    raw = DataWriter(dp, Topic(dp, "rt/cam/image_raw", Image), qos=qos)
    compressed = DataWriter(dp, Topic(dp, "rt/cam/image_raw/compressed", CompressedImage), qos=qos)
    fixes = DataWriter(dp, Topic(dp, "rt/fix", NavSatFix), qos=qos)
    # Wait for halo's readers (two sources, one fix reader each).
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and not (
        raw.get_matched_subscriptions() and compressed.get_matched_subscriptions() and len(fixes.get_matched_subscriptions()) >= 2
    ):
        time.sleep(0.05)
    w, h = 8, 6
    rgb = [(i * 7) % 256 for i in range(w * h * 3)]
    bgr = []
    for i in range(0, len(rgb), 3):
        bgr += [rgb[i + 2], rgb[i + 1], rgb[i]]
    sent = {"raw": 0, "compressed": 0, "fixes": 0, "bad": 0}
    cov = [0.0] * 9
    fix = lambda status: NavSatFix(header(), NavSatStatus(status, 1), 39.95, -75.19, 40.0, cov, 0)
    # Matched on this side is not yet matched on halo's: give discovery a moment.
    time.sleep(0.5)
    started = time.monotonic()
    while time.monotonic() - started < args.seconds:
        if sent["raw"] == 5:
            # The bad ones, once each, between good messages.
            fixes.write(fix(-1))
            raw.write(Image(header(), h, w, "yuv422", 0, w * 2, [0] * (w * h * 2)))
            raw.write(Image(header(), h, w, "rgb8", 0, w * 3, rgb[:-1]))
            compressed.write(CompressedImage(header(), "jpeg", [1, 2, 3, 4]))
            sent["bad"] += 4
            time.sleep(0.02)
        fixes.write(fix(0))
        sent["fixes"] += 1
        time.sleep(0.02)
        raw.write(Image(header(), h, w, "bgr8", 0, w * 3, bgr))
        sent["raw"] += 1
        compressed.write(CompressedImage(header(), "png", list(png(w, h, rgb))))
        sent["compressed"] += 1
        time.sleep(0.08)
    json.dump({"sent": sent, "rgb": rgb, "width": w, "height": h}, sys.stdout)


if __name__ == "__main__":
    main()
