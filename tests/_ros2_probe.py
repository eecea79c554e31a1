"""An independent ROS 2 node (rclpy from the PyPI wheels) for tests/test_ros2.py.

Run as ``python tests/_ros2_probe.py VEHICLE,... [JSON_COMMAND ...]``: it
subscribes to each vehicle's ``collabtask/vehicles/<id>/fix``
(``sensor_msgs/NavSatFix``) and ``.../pose`` (``geometry_msgs/PoseStamped``)
with ROS 2's default QoS, prints one JSON line per message received, and once
it has a fix and a pose of every vehicle publishes each JSON command on
``collabtask/command_json`` (``std_msgs/String``), one a second until it has
published them all and a few seconds have passed.  It exits after 40 s at most.
Nothing of collabtask is imported: this is what any ROS 2 user would write.
"""

from __future__ import annotations

import json
import sys
import time

import rclpy
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import NavSatFix
from std_msgs.msg import String


def main() -> int:
    vehicles = sys.argv[1].split(",")
    commands = sys.argv[2:]
    rclpy.init()
    node = rclpy.create_node("collabtask_probe")
    seen: set[tuple[str, str]] = set()

    def on_fix(vid: str):
        def cb(m: NavSatFix) -> None:
            seen.add((vid, "fix"))
            print(
                json.dumps(
                    {
                        "topic": "fix",
                        "vehicle": vid,
                        "frame_id": m.header.frame_id,
                        "stamp": m.header.stamp.sec + m.header.stamp.nanosec * 1e-9,
                        "lat": m.latitude,
                        "lon": m.longitude,
                        "status": m.status.status,
                        "service": m.status.service,
                    }
                ),
                flush=True,
            )

        return cb

    def on_pose(vid: str):
        def cb(m: PoseStamped) -> None:
            seen.add((vid, "pose"))
            p, q = m.pose.position, m.pose.orientation
            print(
                json.dumps(
                    {
                        "topic": "pose",
                        "vehicle": vid,
                        "frame_id": m.header.frame_id,
                        "x": p.x,
                        "y": p.y,
                        "z": p.z,
                        "qz": q.z,
                        "qw": q.w,
                    }
                ),
                flush=True,
            )

        return cb

    for vid in vehicles:
        node.create_subscription(NavSatFix, f"collabtask/vehicles/{vid}/fix", on_fix(vid), 10)
        node.create_subscription(PoseStamped, f"collabtask/vehicles/{vid}/pose", on_pose(vid), 10)
    pub = node.create_publisher(String, "collabtask/command_json", 10)
    start = time.monotonic()
    sent = 0
    last_sent = 0.0
    while time.monotonic() - start < 40.0:
        rclpy.spin_once(node, timeout_sec=0.1)
        ready = len(seen) == 2 * len(vehicles)
        now = time.monotonic()
        if ready and sent < len(commands) and now - last_sent > 1.0:
            pub.publish(String(data=commands[sent]))
            print(json.dumps({"sent": commands[sent]}), flush=True)
            sent += 1
            last_sent = now
        if ready and sent == len(commands) and now - last_sent > 3.0:
            break
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
