#!/usr/bin/env python3
"""rostest of face_segmentation + kinfu_tracker: bad input (mode bad_input) or a replayed
recording (mode replay: reconstruct, finish automatically, track; the head's motion since
the first tracked frame against the ground truth)."""
import math
import sys
import threading
import time
import unittest

import numpy as np
import rospy
import rostest
import tf2_ros
from dynamic_reconfigure.client import Client as ReconfigureClient
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from marvis_msgs.msg import TrackingStatus
from rosgraph_msgs.msg import Log
from sensor_msgs.msg import CameraInfo, Image


def image_msg(array, encoding, stamp):
    m = Image()
    m.header.stamp = stamp
    m.header.frame_id = "camera_rgb_optical_frame"
    m.height, m.width = array.shape[:2]
    m.encoding = encoding
    m.step = array.strides[0]
    m.data = array.tobytes()
    return m


def info_msg(width, height, stamp):
    m = CameraInfo()
    m.header.stamp = stamp
    m.header.frame_id = "camera_rgb_optical_frame"
    m.width, m.height = width, height
    m.K = [525.0, 0, width / 2.0, 0, 525.0, height / 2.0, 0, 0, 1]
    m.P = [525.0, 0, width / 2.0, 0, 0, 525.0, height / 2.0, 0, 0, 0, 1, 0]
    return m


class Collector:
    def __init__(self):
        self.status, self.logs, self.seg, self.diagnostics, self.lock = [], [], [], [], threading.Lock()
        rospy.Subscriber("/diagnostics", DiagnosticArray, lambda m: self.add(self.diagnostics)(m), queue_size=100)
        rospy.Subscriber("/marvis/tracking/status", TrackingStatus, self.add(self.status), queue_size=500)
        rospy.Subscriber("/marvis/segmentation/depth", Image, self.add(self.seg), queue_size=50)
        rospy.Subscriber("/rosout", Log, lambda m: self.add(self.logs)(m.msg), queue_size=500)

    def add(self, target):
        def f(m):
            with self.lock:
                target.append(m)
        return f

    def wait(self, pred, timeout=5.0):
        start = time.time()
        while time.time() - start < timeout and not pred():
            time.sleep(0.05)
        return pred()

    def diagnosed(self, node, level, text):
        """Whether /diagnostics reported `node` at `level` or worse with `text` in its message."""
        with self.lock:
            # diagnostic_updater names a status "<node name without the slash>: <task>".
            return any(s.name.startswith(node.lstrip("/") + ":") and s.level >= level and text in s.message
                       for a in self.diagnostics for s in a.status)

    def logged(self, text):
        with self.lock:
            return any(text in l for l in self.logs)


class BadInput(unittest.TestCase):
    def test_bad_input_gives_clear_errors_and_the_nodes_live(self):
        c = Collector()
        rgb = rospy.Publisher("/camera/rgb/image_raw", Image, queue_size=5)
        depth = rospy.Publisher("/camera/depth_registered/image_raw", Image, queue_size=5)
        depth_info = rospy.Publisher("/camera/depth_registered/camera_info", CameraInfo, queue_size=5, latch=True)
        rgb_info = rospy.Publisher("/camera/rgb/camera_info", CameraInfo, queue_size=5, latch=True)

        class info:  # both cameras' camera_info, as a driver publishes them
            @staticmethod
            def publish(msg):
                depth_info.publish(msg)
                rgb_info.publish(msg)
        seg_depth = rospy.Publisher("/marvis/segmentation/depth", Image, queue_size=5)
        seg_raw = rospy.Publisher("/marvis/segmentation/depth_unfiltered", Image, queue_size=5)
        seg_info = rospy.Publisher("/marvis/segmentation/camera_info", CameraInfo, queue_size=5, latch=True)
        self.assertTrue(c.wait(lambda: depth.get_num_connections() > 0 and seg_depth.get_num_connections() > 0, 20),
                        "nodelets did not subscribe")
        grey = np.full((480, 640, 3), 90, np.uint8)
        flat = np.full((480, 640), 700, np.uint16)

        def pair(colour, d, encoding="16UC1"):
            stamp = rospy.Time.now()
            rgb.publish(image_msg(colour, "rgb8", stamp))
            depth.publish(image_msg(d, encoding, stamp))

        # The tracker without camera_info: first, before segmentation passes any frame on
        # (with its own camera_info, which it publishes ahead of the depth).
        nan = np.full((480, 640), np.nan, np.float32)
        self.assertTrue(c.wait(lambda: seg_raw.get_num_connections() > 0, 20), "the tracker did not subscribe")
        for _ in range(10):  # the tracker pairs both depths by stamp: again until both connections carry
            stamp = rospy.Time.now()
            seg_depth.publish(image_msg(nan, "32FC1", stamp))
            seg_raw.publish(image_msg(nan, "32FC1", stamp))
            if c.wait(lambda: c.logged("kinfu_tracker: no camera_info"), 1.0):
                break
        self.assertTrue(c.logged("kinfu_tracker: no camera_info"), c.logs[-5:])
        # The camera's images without camera_info (the rectifiers say so).
        pair(grey, flat)
        self.assertTrue(c.wait(lambda: c.logged("rectify_depth: no camera_info")), c.logs[-5:])
        # camera_info of another size.
        info.publish(info_msg(320, 240, rospy.Time.now()))
        time.sleep(0.3)
        pair(grey, flat)
        self.assertTrue(c.wait(lambda: c.logged("camera_info says")), c.logs[-5:])
        # Wrong depth encoding.
        info.publish(info_msg(640, 480, rospy.Time.now()))
        time.sleep(0.3)
        pair(grey, np.zeros((480, 640, 3), np.uint8), "rgb8")
        self.assertTrue(c.wait(lambda: c.logged("depth encoding rgb8 unsupported")), c.logs[-5:])
        # ... and /diagnostics says so, as a warning a lab's monitoring sees.
        self.assertTrue(c.wait(lambda: c.diagnosed("/face_segmentation", DiagnosticStatus.WARN,
                                                   "depth encoding rgb8 unsupported"), 5),
                        [(s.name, s.level, s.message) for a in c.diagnostics for s in a.status if s.level > 0])
        # A good pair still comes through afterwards.
        pair(grey, flat)
        self.assertTrue(c.wait(lambda: len(c.seg) > 0), "face_segmentation stopped publishing")
        # The depth pattern given (tracking_bad_input.test) is another camera's: the depth
        # passes without it (it came through above), and the user hears why.
        self.assertTrue(c.wait(lambda: c.logged("depth passes without its pattern removed")), c.logs[-5:])
        self.assertTrue(c.wait(lambda: c.diagnosed("/rectify_depth", DiagnosticStatus.WARN, "pattern"), 5),
                        [(s.name, s.level, s.message) for a in c.diagnostics for s in a.status if s.level > 0])

        # The tracker: NaN and zero depth (no head: it waits, and lives).
        seg_info.publish(info_msg(640, 480, rospy.Time.now()))
        time.sleep(0.3)
        for d in (nan, np.zeros((480, 640), np.float32)):
            stamp = rospy.Time.now()
            seg_depth.publish(image_msg(d, "32FC1", stamp))
            seg_raw.publish(image_msg(d, "32FC1", stamp))
            time.sleep(0.2)
        self.assertTrue(c.wait(lambda: len(c.status) >= 2), "kinfu_tracker published no status")
        self.assertTrue(all(s.state == TrackingStatus.RECONSTRUCTING for s in c.status))
        # Mismatched sizes between the filtered and unfiltered depth.
        stamp = rospy.Time.now()
        seg_depth.publish(image_msg(np.zeros((480, 640), np.float32), "32FC1", stamp))
        seg_raw.publish(image_msg(np.zeros((240, 320), np.float32), "32FC1", stamp))
        self.assertTrue(c.wait(lambda: c.logged("differ in size")), c.logs[-5:])
        self.assertTrue(c.wait(lambda: c.diagnosed("/kinfu_tracker", DiagnosticStatus.WARN, "differ in size"), 5),
                        [(s.name, s.level, s.message) for a in c.diagnostics for s in a.status if s.level > 0])

        # Parameters change while running (dynamic_reconfigure), and the nodes go on.
        for node, key, value in (("/kinfu_tracker", "icp_max_distance", 0.02), ("/face_segmentation", "z_max", 1.1),
                                 ("/face_segmentation", "detect_every_while_tracking", 3)):
            config = ReconfigureClient(node, timeout=10).update_configuration({key: value})
            self.assertAlmostEqual(config[key], value, msg="%s ~%s" % (node, key))
            self.assertAlmostEqual(rospy.get_param(node + "/" + key), value, msg="%s ~%s" % (node, key))
        before = len(c.seg)
        pair(grey, flat)
        self.assertTrue(c.wait(lambda: len(c.seg) > before), "face_segmentation stopped after reconfiguration")


class Replay(unittest.TestCase):
    def test_reconstructs_then_tracks_the_head(self):
        c = Collector()
        buf = tf2_ros.Buffer(rospy.Duration(60))
        tf2_ros.TransformListener(buf)
        pairs = []

        def on_status(s):
            if s.state not in (TrackingStatus.TRACKING, TrackingStatus.RECONSTRUCTING, TrackingStatus.RECOVERED):
                return
            try:
                est = buf.lookup_transform("camera_rgb_optical_frame", "patient_head", s.header.stamp, rospy.Duration(1.0))
                gt = buf.lookup_transform("camera_rgb_optical_frame", "patient_head_gt", s.header.stamp, rospy.Duration(1.0))
                pairs.append((s.state, matrix(est.transform), matrix(gt.transform)))
            except tf2_ros.TransformException:
                pass

        rospy.Subscriber("/marvis/tracking/status", TrackingStatus, on_status, queue_size=500)
        bag_seconds = rospy.get_param("~bag_seconds", 3.0)
        rate = rospy.get_param("~rate", 0.5)
        c.wait(lambda: False, bag_seconds / rate + 12.0)
        states = [p[0] for p in pairs]
        self.assertGreater(len(pairs), 30, "too few tracked frames: %d" % len(pairs))
        self.assertIn(TrackingStatus.RECONSTRUCTING, states)
        self.assertIn(TrackingStatus.TRACKING, states, "reconstruction never finished")
        # The head's motion since the first frame, estimated against true, at the head.
        e0, g0 = pairs[0][1], pairs[0][2]
        centre = g0[:3, 3]
        errors = []
        for _, e, g in pairs:
            de, dg = e @ np.linalg.inv(e0), g @ np.linalg.inv(g0)
            errors.append(np.linalg.norm((de[:3, :3] @ centre + de[:3, 3]) - (dg[:3, :3] @ centre + dg[:3, 3])))
        rms_mm = 1000 * math.sqrt(sum(x * x for x in errors) / len(errors))
        rospy.loginfo("tracking replay: %d frames, head-centre motion RMS error %.2f mm", len(pairs), rms_mm)
        self.assertLess(rms_mm, 3.0)  # loose: the strict goals live in bench_tracking


def matrix(t):
    x, y, z, w = t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w
    m = np.eye(4)
    m[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                 [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                 [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    m[:3, 3] = [t.translation.x, t.translation.y, t.translation.z]
    return m


if __name__ == "__main__":
    rospy.init_node("check_tracking")
    mode = rospy.get_param("~mode", "replay")
    case = BadInput if mode == "bad_input" else Replay
    rostest.rosrun("marvis_tracking", "tracking_" + mode, case, sys.argv)
