#!/usr/bin/env python3
"""rostest of the ProbeCamera nodelet: a missing device is reported and retried; a video file
is published as rgb8 images with their camera_info (~bracket: as exposure brackets)."""
import os
import threading
import time
import unittest

import cv2
import numpy as np
import rospy
import rostest
import tf2_ros
from rosgraph_msgs.msg import Log
from marvis_msgs.msg import ExposureBracket
from sensor_msgs.msg import CameraInfo, Image


class ProbeCameraBracket(unittest.TestCase):
    def test_a_cycling_cameras_video_in_brackets(self):
        path = rospy.get_param("~video")
        brackets = []
        rospy.Subscriber("/probe_camera/bracket", ExposureBracket, lambda m: brackets.append(m), queue_size=100)
        tmp = path + ".part.avi"
        w = cv2.VideoWriter(tmp, cv2.VideoWriter_fourcc(*"MJPG"), 30, (160, 120))
        for i in range(30):  # bright, middle, dark: the camera's cycle
            w.write(np.full((120, 160, 3), (200, 100, 50)[i % 3], np.uint8))
        w.release()
        os.rename(tmp, path)
        deadline = time.time() + 20
        while time.time() < deadline and len(brackets) < 4:
            time.sleep(0.1)
        os.remove(path)
        self.assertGreaterEqual(len(brackets), 4, "no brackets from the video file")
        for b in brackets[:4]:
            self.assertEqual(len(b.images), 3)
            self.assertEqual(list(b.exposures), [100.0, 25.0, 6.25])
            means = [np.frombuffer(m.data, np.uint8).mean() for m in b.images]
            self.assertTrue(means[0] > means[1] > means[2], means)
            self.assertEqual(b.header.stamp, b.images[-1].header.stamp)


class ProbeCamera(unittest.TestCase):
    def test_missing_device_then_a_video_file(self):
        path = rospy.get_param("~video")
        lock = threading.Lock()
        logs, images, infos = [], [], []
        rospy.Subscriber("/rosout", Log, lambda m: logs.append(m.msg), queue_size=100)
        rospy.Subscriber("/probe_camera/image_raw", Image, lambda m: images.append(m), queue_size=100)
        rospy.Subscriber("/probe_camera/camera_info", CameraInfo, lambda m: infos.append(m), queue_size=100)
        deadline = time.time() + 20
        while time.time() < deadline and not any("cannot open" in l for l in logs):
            time.sleep(0.1)
        self.assertTrue(any("cannot open" in l and path in l for l in logs), logs[-3:])
        self.assertEqual(images, [])
        tmp = path + ".part.avi"
        w = cv2.VideoWriter(tmp, cv2.VideoWriter_fourcc(*"MJPG"), 20, (320, 240))
        frame = np.zeros((240, 320, 3), np.uint8)
        frame[:, :, 0] = 200  # blue in OpenCV's BGR
        for _ in range(20):
            w.write(frame)
        w.release()
        os.rename(tmp, path)
        deadline = time.time() + 20
        while time.time() < deadline and len(images) < 10:
            time.sleep(0.1)
        os.remove(path)
        self.assertGreaterEqual(len(images), 10, "no images from the video file")
        m = images[-1]
        self.assertEqual(m.encoding, "rgb8")
        self.assertEqual((m.width, m.height), (320, 240))
        self.assertEqual(m.header.frame_id, "probe_camera_optical_frame")
        px = np.frombuffer(m.data, np.uint8).reshape(240, 320, 3)[120, 160]
        self.assertGreater(int(px[2]), 150)  # blue is last in RGB
        self.assertTrue(infos)
        self.assertEqual((infos[-1].width, infos[-1].height), (320, 240))
        self.assertGreater(infos[-1].K[0], 0)
        # Where the webcam is: camera_link -> probe_camera_link (the pose) -> its optical frame.
        buf = tf2_ros.Buffer()
        tf2_ros.TransformListener(buf)
        t = buf.lookup_transform("camera_link", "probe_camera_optical_frame", rospy.Time(0), rospy.Duration(5.0))
        self.assertAlmostEqual(t.transform.translation.y, 0.25, places=6)
        self.assertAlmostEqual(t.transform.translation.z, 0.05, places=6)


if __name__ == "__main__":
    rospy.init_node("check_probe_camera")
    if rospy.get_param("~bracket", False):
        rostest.rosrun("marvis_lighting", "probe_camera_bracket", ProbeCameraBracket)
    else:
        rostest.rosrun("marvis_lighting", "probe_camera_file", ProbeCamera)
