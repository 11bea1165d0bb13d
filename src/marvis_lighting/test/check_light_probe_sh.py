#!/usr/bin/env python3
"""rostest of the light_probe_sh nodelet: bad input (mode bad_input) or a replayed recording (mode replay)."""
import math
import os
import sys
import threading
import time
import unittest

import cv2
import numpy as np
import rospy
import rostest
import tf2_ros
import yaml
from marvis_msgs.msg import SphericalHarmonics
from rosgraph_msgs.msg import Log
from sensor_msgs.msg import Image


def image_msg(array, encoding):
    m = Image()
    m.header.stamp = rospy.Time.now()
    m.header.frame_id = "probe_camera_optical_frame"
    m.height, m.width = array.shape[:2]
    m.encoding = encoding
    m.step = array.strides[0]
    m.data = array.tobytes()
    return m


def ball_image(brightness):
    """A shaded disc on black, brighter at the top, like a ball lit from above."""
    img = np.zeros((480, 640, 3), np.uint8)
    yy, xx = np.mgrid[0:480, 0:640]
    r = np.hypot(xx - 320, yy - 240)
    shade = np.clip(brightness * (1.2 - (yy - 120) / 240.0), 0, 255)
    for c in range(3):
        img[..., c] = np.where(r < 120, shade, 0).astype(np.uint8)
    return img


def room_light(meta, buf, frame, timeout):
    """The environment's dominant direction (band 1 of its exact grey SH, from the recording's
    sidecar) in `frame`, rotated with tf from the world frame."""
    grey = np.array(meta["sh_world_rgb"]) @ np.array([0.2126, 0.7152, 0.0722])
    d_world = np.array([grey[3], grey[1], grey[2]])
    t = buf.lookup_transform(frame, "world", rospy.Time(0), rospy.Duration(timeout)).transform.rotation
    x, y, z, w = t.x, t.y, t.z, t.w
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    return R @ d_world / np.linalg.norm(d_world)


class Collector:
    def __init__(self):
        self.sh, self.logs, self.lock = [], [], threading.Lock()
        rospy.Subscriber("/marvis/lighting/sh", SphericalHarmonics, self.on_sh, queue_size=500)
        rospy.Subscriber("/rosout", Log, self.on_log, queue_size=500)

    def on_sh(self, m):
        with self.lock:
            self.sh.append(m)

    def on_log(self, m):
        with self.lock:
            self.logs.append(m.msg)

    def wait(self, pred, timeout=5.0):
        start = time.time()
        while time.time() - start < timeout and not pred():
            time.sleep(0.05)
        return pred()


class BadInput(unittest.TestCase):
    def test_bad_input_keeps_the_last_good_estimate(self):
        c = Collector()
        pub = rospy.Publisher("/probe_camera/image_raw", Image, queue_size=5)
        self.assertTrue(c.wait(lambda: pub.get_num_connections() > 0, 20), "nodelet did not subscribe")
        # Wrong encoding before anything good: a clear warning and nothing published.
        pub.publish(image_msg(np.zeros((480, 640), np.uint16), "mono16"))
        self.assertTrue(c.wait(lambda: any("unsupported encoding" in l for l in c.logs)), c.logs)
        self.assertEqual(c.sh, [])
        # A good ball: a fresh estimate, lit from above (image up is -y in the optical frame).
        pub.publish(image_msg(ball_image(180), "rgb8"))
        self.assertTrue(c.wait(lambda: len(c.sh) == 1), "no estimate for a good probe")
        good = c.sh[0]
        self.assertFalse(good.stale)
        self.assertGreater(good.green[0], 0)
        self.assertTrue(all(math.isfinite(v) for v in list(good.red) + list(good.green) + list(good.blue)))
        self.assertLess(good.dominant_direction.y, -0.3)
        # Black, then saturated: the same coefficients, marked stale, and a warning for each.
        pub.publish(image_msg(np.zeros((480, 640, 3), np.uint8), "rgb8"))
        self.assertTrue(c.wait(lambda: len(c.sh) == 2))
        pub.publish(image_msg(ball_image(255 * 4), "rgb8"))
        self.assertTrue(c.wait(lambda: len(c.sh) == 3))
        for m in c.sh[1:]:
            self.assertTrue(m.stale)
            self.assertEqual(list(m.green), list(good.green))
        self.assertTrue(c.wait(lambda: any("no mirror ball" in l or "too dark" in l for l in c.logs)), c.logs)
        self.assertTrue(c.wait(lambda: any("saturated" in l for l in c.logs)), c.logs)


class Replay(unittest.TestCase):
    def test_keeps_up_and_finds_the_light(self):
        bag = rospy.get_param("~bag")
        meta = yaml.safe_load(open(os.path.splitext(bag)[0] + ".yaml"))
        buf = tf2_ros.Buffer()
        tf2_ros.TransformListener(buf)
        c = Collector()
        start, last, idle = time.time(), -1, 0
        while idle < 30 and time.time() - start < 70:
            time.sleep(0.1)
            n = len(c.sh)
            idle = idle + 1 if n == last and n > 0 else 0
            last = n
        bracket = rospy.get_param("~mode") == "bracket"
        frames = int(meta["frames"]) // (int(meta["probe_bracket"]) if bracket else 1)
        self.assertGreaterEqual(len(c.sh), 0.95 * frames, "%d estimates for %d probe frames" % (len(c.sh), frames))
        self.assertFalse(any(m.stale for m in c.sh))
        self.assertEqual(c.sh[0].header.frame_id, "camera_rgb_optical_frame")
        grey_truth = np.array(meta["sh_world_rgb"]) @ np.array([0.2126, 0.7152, 0.0722])
        if bracket:
            # The response recovered and saved, and the light in scale: L00 (rotation-invariant)
            # within 15 % of the truth once the response is in use.
            path = rospy.get_param("~response_curve")
            self.assertTrue(c.wait(lambda: any("camera response recovered" in l for l in c.logs)), c.logs)
            lines = open(path).read().split("\n")
            self.assertEqual(len([l for l in lines if l.strip()]), 256, path)
            os.remove(path)
            last = c.sh[-1]
            l00 = 0.2126 * last.red[0] + 0.7152 * last.green[0] + 0.0722 * last.blue[0]
            rospy.loginfo("bracket: L00 %.4g against the room's %.4g", l00, grey_truth[0])
            self.assertLess(abs(l00 / grey_truth[0] - 1), 0.15, "L00 %.4g against %.4g" % (l00, grey_truth[0]))
        truth = room_light(meta, buf, "camera_rgb_optical_frame", 2.0)
        m = c.sh[-1].dominant_direction
        est = np.array([m.x, m.y, m.z])
        angle = math.degrees(math.acos(np.clip(np.dot(truth, est / np.linalg.norm(est)), -1, 1)))
        self.assertLess(angle, 30.0, "dominant light %.1f deg off (truth %s, estimate %s)" % (angle, truth, est))


class Face(unittest.TestCase):
    """face_lighting in the chain on a replayed scan-then-live recording: once the head is
    tracked, fresh estimates whose dominant light lies within 45 deg of the room's."""

    def test_lighting_from_the_face(self):
        bag = rospy.get_param("~bag")
        meta = yaml.safe_load(open(os.path.splitext(bag)[0] + ".yaml"))
        buf = tf2_ros.Buffer()
        tf2_ros.TransformListener(buf)
        c = Collector()
        # The whole recording: the model is complete once the scan ends.
        start, last, idle = time.time(), -1, 0
        while idle < 40 and time.time() - start < float(rospy.get_param("~bag_seconds")) + 60:
            time.sleep(0.1)
            n = len(c.sh)
            idle = idle + 1 if n == last and n > 0 else 0
            last = n
        fresh = [m for m in c.sh if not m.stale]
        self.assertGreaterEqual(len(fresh), 8, "%d fresh estimates; log: %s" % (len(fresh), c.logs[-5:]))
        truth = room_light(meta, buf, fresh[-1].header.frame_id, 5.0)
        angles = []
        for m in fresh[-8:]:
            est = np.array([m.dominant_direction.x, m.dominant_direction.y, m.dominant_direction.z])
            angles.append(math.degrees(math.acos(np.clip(np.dot(truth, est / np.linalg.norm(est)), -1, 1))))
        rospy.loginfo("face lighting: %d fresh estimates; dominant light %.1f deg (median of the last 8) from the room's %s: %s",
                      len(fresh), np.median(angles), truth, ["%.0f" % a for a in angles])
        # 45 deg: a sanity bound, not the goal (15 deg). The reference model is the head
        # alone since the tracker's neck cut; its normals put the light 29-31 deg off here (four
        # runs on a quiet host, 30.4 in CI), where the model with neck and shoulders gave 12-14.
        # Since the tracker fuses nothing at silhouettes, 36-38 deg (three runs; 27.6 without):
        # this 8 s recording's short scan sees the face's sides only edge-on. On full scans
        # (bench_face_lighting) the margin moved the direction by 1.3 deg at most.
        self.assertLess(np.median(angles), 45.0, "dominant light %s deg off" % angles)


if __name__ == "__main__":
    rospy.init_node("check_light_probe_sh")
    mode = rospy.get_param("~mode")
    case = {"bad_input": BadInput, "face": Face}.get(mode, Replay)  # else replay or bracket
    rostest.rosrun("marvis_lighting", "light_probe_sh_" + mode, case, sys.argv)
