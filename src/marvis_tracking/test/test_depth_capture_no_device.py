#!/usr/bin/python3
"""With no camera attached, DepthCapture must explain on /rosout that no device was found,
keep its manager alive while it retries, and publish nothing on the image topics."""
import time
import unittest

import rosnode
import rospy
import rostest
from rosgraph_msgs.msg import Log
from sensor_msgs.msg import Image

MANAGER = "/camera/camera_nodelet_manager"
IMAGE_TOPICS = ["/camera/rgb/image_raw", "/camera/depth_registered/image_raw",
                "/camera/depth/image_raw"]
WATCH_S = 6.0  # the launch sets retry_period 1 s: several attempts fit in this


class DepthCaptureNoDevice(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("depth_capture_no_device_test")
        cls.complaints = []  # WARN and worse from the manager that mention a missing device
        cls.images = {topic: 0 for topic in IMAGE_TOPICS}
        rospy.Subscriber("/rosout", Log, cls.on_log)
        for topic in IMAGE_TOPICS:
            rospy.Subscriber(topic, Image, cls.on_image, callback_args=topic)
        time.sleep(WATCH_S)

    @classmethod
    def on_log(cls, log):
        if log.name == MANAGER and log.level >= Log.WARN and "no OpenNI2 device" in log.msg:
            cls.complaints.append(log.msg)

    @classmethod
    def on_image(cls, _image, topic):
        cls.images[topic] += 1

    def test_explains_that_no_device_was_found(self):
        self.assertTrue(self.complaints, "no WARN/ERROR about a missing device on /rosout")
        message = self.complaints[-1]
        self.assertIn("first device", message)
        self.assertIn("0 devices connected", message)

    def test_keeps_retrying_without_crashing(self):
        self.assertGreaterEqual(len(self.complaints), 2,
                                "expected a complaint per attempt: %s" % self.complaints)
        self.assertTrue(rosnode.rosnode_ping(MANAGER, max_count=1),
                        "the nodelet manager died")

    def test_advertises_but_publishes_no_images(self):
        advertised = {name for name, _type in rospy.get_published_topics()}
        for topic in IMAGE_TOPICS:
            self.assertIn(topic, advertised)
            self.assertEqual(self.images[topic], 0, "%s published without a device" % topic)


if __name__ == "__main__":
    rostest.rosrun("marvis_tracking", "depth_capture_no_device", DepthCaptureNoDevice)
