"""An independent ROS 2 participant for halo's ROS 2 tests: Eclipse Cyclone DDS (the
cyclonedds package, which bundles its C library), with the ROS 2 message types declared
from their .msg files in ros2_msgs.py, not from halo's code. It subscribes to everything halo publishes,
gives it one task, and after the run ends subscribes once more to see the latched map.
Prints a JSON report of what it received."""

import argparse
import json
import math
import sys
import time
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from ros2_msgs import Clock, MarkerArray, OccupancyGrid, Path, PoseStamped, String, TFMessage


SECOND = 1_000_000_000
LATCHED = Qos(
    Policy.Reliability.Reliable(max_blocking_time=SECOND),
    Policy.Durability.TransientLocal,
    Policy.History.KeepLast(1),
)
EVENTS = Qos(
    Policy.Reliability.Reliable(max_blocking_time=SECOND),
    Policy.Durability.TransientLocal,
    Policy.History.KeepLast(100),
)
# What rclcpp's SensorDataQoS asks for: best effort matches halo's reliable writers too.
SENSOR = Qos(
    Policy.Reliability.BestEffort,
    Policy.Durability.Volatile,
    Policy.History.KeepLast(10),
)
COMMAND = Qos(
    Policy.Reliability.Reliable(max_blocking_time=SECOND),
    Policy.Durability.Volatile,
    Policy.History.KeepLast(10),
)


def grid_summary(g):
    known = sum(1 for v in g.data if v >= 0)
    return {
        "width": g.info.width,
        "height": g.info.height,
        "resolution": g.info.resolution,
        "origin": [g.info.origin.position.x, g.info.origin.position.y],
        "cells": len(g.data),
        "known": known,
        "max": max(g.data) if g.data else None,
        "frame_id": g.header.frame_id,
        "stamp_s": g.header.stamp.sec + g.header.stamp.nanosec * 1e-9,
    }


def path_length(path):
    pts = [(p.pose.position.x, p.pose.position.y) for p in path.poses]
    return sum(math.dist(a, b) for a, b in zip(pts, pts[1:]))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--namespace", default="/halo")
    ap.add_argument("--task", required=True)
    ap.add_argument("--duration-s", type=float, default=60.0)
    args = ap.parse_args()
    ns = args.namespace.rstrip("/")

    dp = DomainParticipant(args.domain)

    def topic(name, kind):
        return Topic(dp, "rt" + name, kind)

    t_known = topic(f"{ns}/map/known", OccupancyGrid)
    readers = {
        "known_map": DataReader(dp, t_known, qos=LATCHED),
        "relevancy_map": DataReader(dp, topic(f"{ns}/map/relevancy", OccupancyGrid), qos=LATCHED),
        "pose": DataReader(dp, topic(f"{ns}/pose", PoseStamped), qos=SENSOR),
        "tf": DataReader(dp, topic("/tf", TFMessage), qos=COMMAND),
        "route": DataReader(dp, topic(f"{ns}/route", Path), qos=LATCHED),
        "trajectory": DataReader(dp, topic(f"{ns}/trajectory", Path), qos=LATCHED),
        "markers": DataReader(dp, topic(f"{ns}/markers", MarkerArray), qos=LATCHED),
        "events": DataReader(dp, topic(f"{ns}/events", String), qos=EVENTS),
        "clock": DataReader(dp, topic("/clock", Clock), qos=SENSOR),
    }
    task_writer = DataWriter(dp, topic(f"{ns}/task", String), qos=COMMAND)

    counts = {k: 0 for k in readers}
    last = {}
    events = []
    route_lengths = []
    frontier_points = 0
    target_regions = 0
    task_sent_at = None
    task_acked_at = None
    latencies = []
    received_at = {}
    started = time.monotonic()
    run_ended = None
    while time.monotonic() - started < args.duration_s:
        for name, reader in readers.items():
            for sample in reader.take(64):
                counts[name] += 1
                last[name] = sample
                received_at.setdefault(name, time.monotonic() - started)
                if name == "events":
                    event = json.loads(sample.data)
                    # Published (halo's wall clock) to taken here (the same machine's).
                    latencies.append(time.time() - event["unix_s"])
                    events.append(event)
                    if event["event"] == "task_queued" and task_sent_at is not None:
                        task_acked_at = time.monotonic() - started
                elif name == "route":
                    route_lengths.append(path_length(sample))
                elif name == "markers":
                    for m in sample.markers:
                        if m.ns == "frontiers":
                            frontier_points = max(frontier_points, len(m.points))
                        elif m.ns == "target_region":
                            target_regions += 1
        # The task goes out once halo's first task has ended and its reader has matched.
        first_done = any(e["event"] == "task_ended" and e["number"] == 1 for e in events)
        if task_sent_at is None and first_done and task_writer.get_matched_subscriptions():
            task_writer.write(String(data=args.task))
            task_sent_at = time.monotonic() - started
        if run_ended is None and any(e["event"] == "run_ended" for e in events):
            run_ended = time.monotonic()
        if run_ended is not None and time.monotonic() - run_ended > 0.5:
            break
        time.sleep(0.02)

    # A subscriber that joins after the run: the latched map must still come.
    late = DataReader(dp, t_known, qos=LATCHED)
    late_grid = None
    deadline = time.monotonic() + 5.0
    while late_grid is None and time.monotonic() < deadline:
        for sample in late.take(1):
            late_grid = sample
        time.sleep(0.02)

    pose = last.get("pose")
    tf = last.get("tf")
    report = {
        "counts": counts,
        "first_received_s": received_at,
        "events": events,
        "task_sent_s": task_sent_at,
        # Events taken within 20 ms of each poll: an upper bound on publish-to-receipt.
        "event_latency_s": sorted(latencies),
        # Peer -> halo (read at its next 10 Hz job) -> peer: the round trip on loopback.
        "task_ack_round_trip_s": (
            task_acked_at - task_sent_at if task_acked_at is not None and task_sent_at is not None else None
        ),
        "run_ended": run_ended is not None,
        "known_map": grid_summary(last["known_map"]) if "known_map" in last else None,
        "relevancy_map": grid_summary(last["relevancy_map"]) if "relevancy_map" in last else None,
        "late_known_map": grid_summary(late_grid) if late_grid is not None else None,
        "pose": [pose.pose.position.x, pose.pose.position.y, pose.pose.position.z] if pose else None,
        "pose_frame": pose.header.frame_id if pose else None,
        "tf": [tf.transforms[0].header.frame_id, tf.transforms[0].child_frame_id] if tf else None,
        "route_lengths": route_lengths,
        "trajectory_length": path_length(last["trajectory"]) if "trajectory" in last else None,
        "trajectory_end": (
            [last["trajectory"].poses[-1].pose.position.x, last["trajectory"].poses[-1].pose.position.y]
            if "trajectory" in last and last["trajectory"].poses
            else None
        ),
        "frontier_points": frontier_points,
        "target_regions": target_regions,
        "clock_s": (last["clock"].clock.sec + last["clock"].clock.nanosec * 1e-9) if "clock" in last else None,
    }
    json.dump(report, sys.stdout)


if __name__ == "__main__":
    main()
