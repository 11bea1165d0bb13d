#!/usr/bin/env python3
"""rostest: what a node sees when a generated recording is replayed with --clock."""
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
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import CameraInfo, Image

CASCADE = "/usr/share/opencv4/haarcascades/haarcascade_frontalface_default.xml"
TOPICS = {
    "/camera/rgb/image_raw": Image,
    "/camera/rgb/camera_info": CameraInfo,
    "/camera/depth_registered/image_raw": Image,
    "/camera/depth_registered/camera_info": CameraInfo,
    "/probe_camera/image_raw": Image,
    "/probe_camera/camera_info": CameraInfo,
    "/marvis/ground_truth/head_pose": PoseStamped,
}


def quaternion_matrix(q):
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def sidecar(bag):
    """`key: value` lines of the NAME.yaml generate_recording writes beside NAME.bag."""
    values = {}
    with open(bag[:-4] + ".yaml") as f:
        for line in f:
            if ": " in line and not line.startswith(" "):
                k, v = line.rstrip("\n").split(": ", 1)
                values[k] = v
    return values


class RecordingReplay(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("check_recording")
        cls.expected = rospy.get_param("~frames")
        bag = rospy.get_param("~bag")
        if not os.path.exists(bag):
            raise RuntimeError("recording %s is missing: run 'make recordings-test'" % bag)
        cls.sidecar = sidecar(bag)
        cls.messages = {t: [] for t in TOPICS}
        cls.lock = threading.Lock()
        cls.tf_buffer = tf2_ros.Buffer(cache_time=rospy.Duration(60))
        cls.tf_listener = tf2_ros.TransformListener(cls.tf_buffer)
        cls.subs = [rospy.Subscriber(t, c, cls.collect, callback_args=t, queue_size=200) for t, c in TOPICS.items()]
        # Wait (wall clock) until the bag is over: no message for 2 s after the first one.
        start = time.time()
        last, idle = -1, 0
        while not rospy.is_shutdown() and idle < 20 and time.time() - start < 70:
            time.sleep(0.1)
            n = sum(len(v) for v in cls.messages.values())
            idle = idle + 1 if n == last and n > 0 else 0
            last = n

    @classmethod
    def collect(cls, msg, topic):
        with cls.lock:
            cls.messages[topic].append(msg)

    def test_every_frame_arrives_at_30_hz(self):
        for topic in TOPICS:
            msgs = self.messages[topic]
            self.assertEqual(len(msgs), self.expected, "%s: %d of %d messages" % (topic, len(msgs), self.expected))
            stamps = np.array([m.header.stamp.to_sec() for m in msgs])
            dt = np.diff(stamps)
            self.assertTrue(np.allclose(dt, 1.0 / 30.0, atol=1e-3), "%s: not 30 Hz: %s" % (topic, dt[:5]))

    def test_colour_and_depth_are_synchronised(self):
        # Colour is captured the recording's offset after depth (0 in a clean recording).
        offset = float(self.sidecar.get("colour_time_offset_ms", "0")) / 1000.0
        rgb = [m.header.stamp.to_sec() for m in self.messages["/camera/rgb/image_raw"]]
        depth = [m.header.stamp.to_sec() for m in self.messages["/camera/depth_registered/image_raw"]]
        self.assertEqual(len(rgb), len(depth))
        self.assertTrue(np.allclose(np.array(rgb) - np.array(depth), offset, atol=1e-6), (rgb[:3], depth[:3], offset))

    def depth_stamp_of(self, colour_stamp):
        """The depth frame a colour image pairs with: the nearest stamp (as BagFrameReader pairs)."""
        if not hasattr(self, "_depth_stamps"):
            self._depth_stamps = [m.header.stamp for m in self.messages["/camera/depth_registered/image_raw"]]
        return min(self._depth_stamps, key=lambda d: abs((d - colour_stamp).to_sec()))

    def test_encodings_and_sizes(self):
        for topic, enc in [("/camera/rgb/image_raw", "rgb8"), ("/camera/depth_registered/image_raw", "16UC1"),
                           ("/probe_camera/image_raw", "rgb8")]:
            for m in self.messages[topic]:
                self.assertEqual(m.encoding, enc, topic)
                self.assertEqual((m.width, m.height), (640, 480), topic)
                self.assertEqual(m.step, m.width * (3 if enc == "rgb8" else 2), topic)
        for m in self.messages["/camera/depth_registered/image_raw"]:
            depth = np.frombuffer(m.data, np.uint16).reshape(m.height, m.width)
            valid = depth[depth > 0]
            self.assertGreater(valid.size, 0.5 * depth.size, "depth mostly missing")
            self.assertLess(valid.max(), 4500, "depth beyond the sensor's range")

    def test_camera_info_matches_its_image(self):
        for image_topic, info_topic in [("/camera/rgb/image_raw", "/camera/rgb/camera_info"),
                                        ("/camera/depth_registered/image_raw", "/camera/depth_registered/camera_info"),
                                        ("/probe_camera/image_raw", "/probe_camera/camera_info")]:
            for im, ci in zip(self.messages[image_topic], self.messages[info_topic]):
                self.assertEqual(im.header.stamp, ci.header.stamp, info_topic)
                self.assertEqual(im.header.frame_id, ci.header.frame_id, info_topic)
                self.assertEqual((ci.width, ci.height), (im.width, im.height), info_topic)
                self.assertGreater(ci.K[0], 0)
                self.assertEqual(ci.K[8], 1.0)
        # Registered depth shares the colour camera's frame and intrinsics, as openni2_launch's.
        rgb, depth = self.messages["/camera/rgb/camera_info"][0], self.messages["/camera/depth_registered/camera_info"][0]
        self.assertEqual(depth.header.frame_id, "camera_rgb_optical_frame")
        self.assertEqual(tuple(rgb.K), tuple(depth.K))
        self.assertEqual(tuple(rgb.K[:3]), (525.0, 0.0, 320.0))

    def test_ground_truth_on_tf_matches_the_pose_topic(self):
        poses = self.messages["/marvis/ground_truth/head_pose"]
        self.assertEqual(len(poses), self.expected)
        for msg in poses:
            # The buffer holds the whole replay: each ground-truth pose is on /tf at its stamp.
            t = self.tf_buffer.lookup_transform("camera_rgb_optical_frame", "patient_head_gt", msg.header.stamp)
            p, q = t.transform.translation, t.transform.rotation
            self.assertAlmostEqual(p.x, msg.pose.position.x, places=6)
            self.assertAlmostEqual(p.z, msg.pose.position.z, places=6)
            self.assertAlmostEqual(abs(q.w * msg.pose.orientation.w + q.x * msg.pose.orientation.x +
                                       q.y * msg.pose.orientation.y + q.z * msg.pose.orientation.z), 1.0, places=6)
            # The head is in front of the camera, within the sensor's working range.
            self.assertTrue(0.4 < msg.pose.position.z < 1.3)
        # Static frames: the camera rig, the probe camera and the volume's placement.
        stamp = self.messages["/marvis/ground_truth/head_pose"][-1].header.stamp
        for parent, child in [("world", "camera_rgb_optical_frame"), ("camera_link", "camera_depth_optical_frame"),
                              ("world", "probe_camera_optical_frame"), ("patient_head_gt", "medical_volume_gt")]:
            self.assertTrue(self.tf_buffer.can_transform(parent, child, stamp, rospy.Duration(1.0)),
                            "%s -> %s missing" % (parent, child))
        # Optical frames follow REP 103: z forward = camera_link's x.
        t = self.tf_buffer.lookup_transform("camera_link", "camera_rgb_optical_frame", stamp)
        z_axis = quaternion_matrix(t.transform.rotation)[:, 2]
        self.assertTrue(np.allclose(z_axis, [1, 0, 0], atol=1e-9), z_axis)

    def test_face_detector_finds_the_face(self):
        cascade = cv2.CascadeClassifier(CASCADE)
        self.assertFalse(cascade.empty(), CASCADE)
        frontal = found = 0
        poses = {m.header.stamp: m for m in self.messages["/marvis/ground_truth/head_pose"]}
        depths = {m.header.stamp: m for m in self.messages["/camera/depth_registered/image_raw"]}
        for im in self.messages["/camera/rgb/image_raw"]:
            stamp = self.depth_stamp_of(im.header.stamp)  # the ground truth is at the depth's stamp
            pose = poses[stamp].pose
            R = quaternion_matrix(pose.orientation)
            t = np.array([pose.position.x, pose.position.y, pose.position.z])
            angle = math.degrees(math.acos(np.clip(np.dot(R[:, 0], -t / np.linalg.norm(t)), -1, 1)))
            if angle > 20:
                continue
            frontal += 1
            rgb = np.frombuffer(im.data, np.uint8).reshape(im.height, im.width, 3)
            grey = cv2.equalizeHist(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))
            faces = cascade.detectMultiScale(grey, 1.1, 4, minSize=(40, 40))
            depth = np.frombuffer(depths[stamp].data, np.uint16).reshape(im.height, im.width)
            for x, y, w, h in faces:
                # The face must lie on the head: its depth near the true head's.
                z = np.median(depth[y + h // 3:y + 2 * h // 3, x + w // 3:x + 2 * w // 3]) / 1000.0
                if t[2] - 0.2 < z < t[2] + 0.05:
                    found += 1
                    break
        self.assertGreater(frontal, 10)
        self.assertGreaterEqual(found, 0.8 * frontal, "face found in %d of %d frontal frames" % (found, frontal))


if __name__ == "__main__":
    # The recording's name (first plain argument) keeps each replay's result file apart.
    names = [a for a in sys.argv[1:] if not a.startswith("__") and ":=" not in a]
    rostest.rosrun("marvis_sim", "recording_replay_" + (names[0] if names else "recording"), RecordingReplay, sys.argv)
