#!/usr/bin/env python3
"""rostest of the registration nodelet: bad input gives a clear error and the node lives; a
placement set by service is saved and loaded by a restarted node."""
import os
import subprocess
import tempfile
import threading
import time
import unittest

import numpy as np
import rospy
import rostest
import tf2_ros
from geometry_msgs.msg import Transform, Vector3
from marvis_msgs.msg import RegistrationStatus
from marvis_msgs.srv import GetRegistration, Register, SetRegistration
from rosgraph_msgs.msg import Log
from sensor_msgs.msg import PointCloud2, PointField


def cloud(points, normals=None, frame="patient_head"):
    m = PointCloud2()
    m.header.stamp = rospy.Time.now()
    m.header.frame_id = frame
    names = ["x", "y", "z"] + (["normal_x", "normal_y", "normal_z"] if normals is not None else [])
    m.fields = [PointField(n, 4 * i, PointField.FLOAT32, 1) for i, n in enumerate(names)]
    data = np.asarray(points, np.float32).reshape(-1, 3)
    if normals is not None:
        data = np.hstack([data, np.asarray(normals, np.float32).reshape(-1, 3)])
    m.height, m.width = 1, data.shape[0]
    m.point_step = 4 * len(names)
    m.row_step = m.point_step * m.width
    m.is_dense = True
    m.data = data.astype(np.float32).tobytes()
    return m


def transform(q=(0, 0, 0, 1), t=(0, 0, 0)):
    x = Transform()
    x.rotation.x, x.rotation.y, x.rotation.z, x.rotation.w = q
    x.translation.x, x.translation.y, x.translation.z = t
    return x


class Logs:
    def __init__(self):
        self.lines, self.lock = [], threading.Lock()
        rospy.Subscriber("/rosout", Log, self.on_log, queue_size=1000)

    def on_log(self, m):
        with self.lock:
            self.lines.append(m.msg)

    def wait_for(self, text, timeout=20.0):
        start = time.time()
        while time.time() - start < timeout:
            with self.lock:
                if any(text in l for l in self.lines):
                    return True
            time.sleep(0.05)
        return False


class RegistrationBadInput(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("check_registration")
        cls.logs = Logs()
        cls.tf = tf2_ros.Buffer()
        cls.listener = tf2_ros.TransformListener(cls.tf)
        for name in ("/registration_no_skin", "/registration"):
            rospy.wait_for_service(name + "/get_registration", 30)

    def test_volume_without_skin_is_a_clear_error_and_the_node_lives(self):
        status = rospy.wait_for_message("/unused/status", RegistrationStatus, 20)  # latched
        self.assertIn("no skin at iso-value", status.message)
        self.assertEqual(status.source, RegistrationStatus.NONE)
        reply = rospy.ServiceProxy("/registration_no_skin/register", Register)(False)
        self.assertFalse(reply.success)
        self.assertIn("could not be prepared", reply.message)
        self.assertIn("no skin at iso-value", reply.message)
        self.assertFalse(rospy.ServiceProxy("/registration_no_skin/get_registration", GetRegistration)().success)

    def test_bad_models_and_transforms_are_refused_with_a_reason(self):
        pub = rospy.Publisher("/marvis/reference/model", PointCloud2, queue_size=1, latch=True)
        time.sleep(1.0)
        reply = rospy.ServiceProxy("/registration/register", Register)(False)
        self.assertFalse(reply.success)
        self.assertIn("no reference model", reply.message)
        pub.publish(cloud([[0, 0, 0], [0.1, 0, 0]]))  # no normals
        self.assertTrue(self.logs.wait_for("needs fields x y z and normal_x"), self.logs.lines[-5:])
        pub.publish(cloud(np.zeros((0, 3)), np.zeros((0, 3))))  # no points: the model was cleared
        self.assertTrue(self.logs.wait_for("reference model was cleared"), self.logs.lines[-5:])
        set_reg = rospy.ServiceProxy("/registration/set_registration", SetRegistration)
        r = set_reg(transform(q=(0, 0, 0, 2)), Vector3(1, 1, 1))
        self.assertFalse(r.success)
        self.assertIn("unit quaternion", r.message)
        r = set_reg(transform(), Vector3(1, -1, 1))
        self.assertFalse(r.success)
        self.assertIn("positive", r.message)
        r = set_reg(transform(q=(0, 0, 0.2588190, 0.9659258), t=(0.01, 0.02, 0.03)), Vector3(1, 1, 1))
        self.assertTrue(r.success, r.message)
        got = rospy.ServiceProxy("/registration/get_registration", GetRegistration)()
        self.assertTrue(got.success)
        self.assertEqual(got.status.source, RegistrationStatus.USER)
        t = self.tf.lookup_transform("patient_head", "medical_volume", rospy.Time(0), rospy.Duration(5.0))
        self.assertAlmostEqual(t.transform.translation.y, 0.02, places=6)
        self.assertAlmostEqual(t.transform.rotation.z, 0.2588190, places=5)

    def test_a_restarted_node_places_the_volume_from_its_file(self):
        path = os.path.join(tempfile.mkdtemp(), "model.registration")
        volume = rospy.get_param("~volume")

        def start(name):
            return subprocess.Popen(["rosrun", "nodelet", "nodelet", "standalone", "marvis_render/Registration",
                                     "__name:=" + name, "_volume:=" + volume, "_value_offset:=-1000",
                                     "_registration_file:=" + path, "_interactive_marker:=false",
                                     "_head_frame:=restart_head", "_volume_frame:=restart_volume",
                                     "marvis/registration/status:=/restart/status",
                                     "marvis/reference/model:=/restart/model"])

        first = start("registration_first")
        try:
            rospy.wait_for_service("/registration_first/set_registration", 30)
            r = rospy.ServiceProxy("/registration_first/set_registration", SetRegistration)(
                transform(q=(0, 0.3826834, 0, 0.9238795), t=(-0.05, 0.0, 0.12)), Vector3(1, 1, 1))
            self.assertTrue(r.success, r.message)
            self.assertTrue(os.path.exists(path))
        finally:
            first.terminate()
            first.wait(10)
        second = start("registration_second")
        try:
            rospy.wait_for_service("/registration_second/get_registration", 30)
            got = rospy.ServiceProxy("/registration_second/get_registration", GetRegistration)()
            self.assertTrue(got.success)
            self.assertEqual(got.status.source, RegistrationStatus.SAVED)
            self.assertAlmostEqual(got.status.transform.translation.z, 0.12, places=6)
            self.assertAlmostEqual(got.status.transform.rotation.y, 0.3826834, places=5)
        finally:
            second.terminate()
            second.wait(10)


if __name__ == "__main__":
    rostest.rosrun("marvis_render", "registration_bad_input", RegistrationBadInput)
