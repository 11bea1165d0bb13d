#!/usr/bin/env python3
"""rostest of the whole chain on a replayed session: augmented images for the colour frames,
the volume registered automatically and drawn where the head is, no node given ground truth,
and every float depth image after REP 118 (NaN for no depth)."""
import struct
import threading
import time
import unittest

import numpy as np
import rosgraph
import rospy
import rostest
import tf2_ros
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from marvis_msgs.msg import RegistrationStatus
from sensor_msgs.msg import CameraInfo, Image

# The chain's float depth images (REP 118: metres, NaN where there is no depth, never 0).
FLOAT_DEPTH = ("/marvis/segmentation/depth", "/marvis/segmentation/depth_unfiltered", "/marvis/reference/depth",
               "/marvis/render/volume_depth")
CHAIN = ("/face_segmentation", "/kinfu_tracker", "/registration", "/volume_renderer", "/light_probe_sh", "/compositor",
         "/background_capture")


def matrix(t):
    q, p = t.transform.rotation, t.transform.translation
    x, y, z, w = q.x, q.y, q.z, q.w
    r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = r, [p.x, p.y, p.z]
    return m


def pixels(msg):
    return np.frombuffer(msg.data, np.uint8).reshape(msg.height, msg.width, -1)


class ArChain(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("check_ar_chain")
        cls.lock = threading.Lock()
        cls.colour, cls.augmented, cls.volume, cls.status, cls.info = {}, {}, {}, [], []

        def keep(store):
            def f(m):
                with cls.lock:
                    store[m.header.stamp] = m
            return f

        def keep_stamp(store):  # of an augmented image only its stamp, read from the raw bytes
            def f(m):
                _, secs, nsecs = struct.unpack_from("<III", m._buff, 0)
                with cls.lock:
                    store[rospy.Time(secs, nsecs)] = True
            return f

        def on_info(m):  # the colour frames, by their camera_info (same stamps, a few hundred bytes)
            with cls.lock:
                cls.colour[m.header.stamp] = True
                cls.info[:] = [m]

        # Only the volume images are read whole, at once (rospy's 64 kB default buffer reads
        # ~1 MB in 16 passes): this one Python process also taking every colour and augmented
        # image kept as few as 3 of the renderer's volume images on this 2-core machine.
        rospy.Subscriber("/camera/rgb/camera_info", CameraInfo, on_info, queue_size=300)
        rospy.Subscriber("/marvis/augmented/image_raw", rospy.AnyMsg, keep_stamp(cls.augmented), queue_size=300,
                         buff_size=1 << 24)
        rospy.Subscriber("/marvis/render/volume_image", Image, keep(cls.volume), queue_size=300, buff_size=1 << 24)
        rospy.Subscriber("/marvis/registration/status", RegistrationStatus, lambda m: cls.status.append(m), queue_size=5)
        # A few images with depth in them from each float depth topic, then unsubscribed (these
        # images are large; the chain's timing must not suffer from this subscriber).
        cls.float_depth = {topic: [] for topic in FLOAT_DEPTH}
        cls.float_subs = {}

        def keep_depth(topic):
            def f(m):
                if m.width == 0 or m.height == 0:
                    return  # the renderer's 0x0: no volume placed yet
                d = np.frombuffer(m.data, np.float32).reshape(m.height, m.width) if m.encoding == "32FC1" else None
                with cls.lock:
                    store = cls.float_depth[topic]
                    if len(store) < 3 and (d is None or bool(np.any(np.isfinite(d) & (d > 0)))):
                        store.append(m)
                    if len(store) >= 3 and topic in cls.float_subs:
                        cls.float_subs.pop(topic).unregister()
            return f

        for topic in FLOAT_DEPTH:
            cls.float_subs[topic] = rospy.Subscriber(topic, Image, keep_depth(topic), queue_size=1, buff_size=1 << 24)
        # /diagnostics: each status's worst and best level, and its last message and values.
        cls.diag_levels, cls.diag_last = {}, {}

        def on_diagnostics(m):
            with cls.lock:
                for st in m.status:
                    # diagnostic_updater's placeholder when a task is added ("Node starting up",
                    # OK, no values) is not a report: counting it let a slow start pass for one.
                    if not st.values and st.message == "Node starting up":
                        continue
                    cls.diag_levels.setdefault(st.name, set()).add(st.level)
                    cls.diag_last[st.name] = st

        rospy.Subscriber("/diagnostics", DiagnosticArray, on_diagnostics, queue_size=100)
        cls.buf = tf2_ros.Buffer(rospy.Duration(120))
        cls.listener = tf2_ros.TransformListener(cls.buf)

    def test_the_volume_follows_the_head(self):
        lock, buf, status, info = self.lock, self.buf, self.status, self.info
        # Until the recording has played and the chain is quiet.
        deadline = time.time() + rospy.get_param("~bag_seconds") + 60
        last, n = time.time(), 0
        while time.time() < deadline:
            time.sleep(0.5)
            with lock:
                if len(self.augmented) != n:
                    n, last = len(self.augmented), time.time()
            if n > 0 and time.time() - last > 4.0:
                break
        with lock:
            colour, augmented, volume = dict(self.colour), dict(self.augmented), dict(self.volume)
        self.assertGreater(len(colour), 150, "the recording did not play")
        shared = set(colour) & set(augmented)
        # What this Python subscriber receives of ~3 MB per frame on a loaded 2-core machine
        # (202-237 of 240 in runs after the compositor joined the chain, 182 once): a loose bound.
        # The chain's own drop rate is bench-ar's and bench-compositing's (0 % at 30 Hz).
        self.assertGreaterEqual(len(shared), 0.7 * len(colour), "augmented images for %d of %d colour frames" %
                                (len(shared), len(colour)))
        self.assertTrue(status, "no registration status")
        self.assertEqual(status[-1].source, RegistrationStatus.AUTOMATIC, status[-1].message)
        self.assertTrue(status[-1].converged, status[-1].message)

        # Where the volume was drawn, it lies on the head: its placement against the truth at
        # points around the true head centre, and the image changed there.
        K = np.array(info[-1].P).reshape(3, 4)[:, :3]  # the volume image is rectified: P's camera
        errors, changed, looked = [], 0, 0
        for stamp in sorted(shared):
            try:
                est = matrix(buf.lookup_transform("camera_rgb_optical_frame", "medical_volume", stamp))
                gt = matrix(buf.lookup_transform("camera_rgb_optical_frame", "medical_volume_gt", stamp))
                head = matrix(buf.lookup_transform("camera_rgb_optical_frame", "patient_head_gt", stamp))
            except tf2_ros.TransformException:
                continue
            pts = [head[:3, 3] + d for d in 0.05 * np.vstack([np.zeros(3), np.eye(3), -np.eye(3)])]
            move = est @ np.linalg.inv(gt)
            errors.append(np.sqrt(np.mean([np.sum((move[:3, :3] @ p + move[:3, 3] - p) ** 2) for p in pts])))
            # The volume's render is opaque where the true head is (the face's middle).
            c = K @ head[:3, 3]
            u, v = int(c[0] / c[2]), int(c[1] / c[2])
            if stamp in volume and volume[stamp].width > 0:  # 0x0: no placement yet
                looked += 1
                changed += int(np.median(pixels(volume[stamp])[v - 10:v + 10, u - 10:u + 10, 3])) > 128
        self.assertGreater(len(errors), 20, "too few frames with the volume placed: %d" % len(errors))
        rms_mm = 1000 * float(np.sqrt(np.mean(np.square(errors))))
        print("ar_chain: %d augmented of %d colour frames, %d with the volume, placement %.2f mm RMS, "
              "opaque at the head in %d of %d volume images (%d received, %d of them empty)" %
              (len(shared), len(colour), len(errors), rms_mm, changed, looked, len(volume),
               sum(m.width == 0 for m in volume.values())))
        self.assertLess(rms_mm, 5.0)  # loose: bench-ar holds the 1 mm goal
        self.assertGreater(looked, 20, "too few volume images: %d" % looked)
        self.assertGreater(changed, 0.9 * looked, "the volume was not drawn at the head (%d of %d)" % (changed, looked))

    def test_no_node_of_the_chain_is_given_ground_truth(self):
        time.sleep(3.0)
        for name in rospy.get_param_names():
            if name.startswith(CHAIN):
                value = rospy.get_param(name)
                self.assertFalse(isinstance(value, str) and value.endswith("_gt"), "%s = %s" % (name, value))
        master = rosgraph.Master("/check_ar_chain")
        _, subscribers, _ = master.getSystemState()
        for topic, nodes in subscribers:
            if "ground_truth" in topic:
                self.assertEqual([n for n in nodes if n.startswith("/marvis_manager")], [], topic)



    def test_float_depth_images_follow_rep_118(self):
        deadline = time.time() + rospy.get_param("~bag_seconds") + 60
        while time.time() < deadline:
            with self.lock:
                if all(len(v) >= 3 for v in self.float_depth.values()):
                    break
            time.sleep(0.5)
        with self.lock:
            got = {topic: list(v) for topic, v in self.float_depth.items()}
        for topic, msgs in got.items():
            self.assertTrue(msgs, "%s: no image with depth in it" % topic)
            for m in msgs:
                self.assertEqual(m.encoding, "32FC1", topic)
                d = np.frombuffer(m.data, np.float32).reshape(m.height, m.width)
                self.assertTrue(np.isnan(d).any(), "%s: no NaN, where is the background?" % topic)
                self.assertTrue((d > 0).any(), "%s: no depth" % topic)
                self.assertFalse((d == 0).any(), "%s: %d pixels hold 0 (REP 118: NaN for no depth)" %
                                 (topic, int((d == 0).sum())))
                self.assertFalse(np.isinf(d).any() or (d < 0).any(), "%s: negative or infinite depth" % topic)


    def test_every_node_reports_on_diagnostics(self):
        deadline = time.time() + rospy.get_param("~bag_seconds") + 60
        def reported():  # every node's every status has been OK once (or the deadline)
            with self.lock:
                return all(any(n.startswith(node.lstrip("/") + ":") for n in self.diag_levels) for node in CHAIN) and \
                    all(DiagnosticStatus.OK in levels for levels in self.diag_levels.values())
        while time.time() < deadline and not reported():
            time.sleep(0.5)
        with self.lock:
            levels, last = dict(self.diag_levels), dict(self.diag_last)
        for node in CHAIN:
            # diagnostic_updater names a status "<node name without the slash>: <task>".
            names = [n for n in levels if n.startswith(node.lstrip("/") + ":")]
            self.assertTrue(names, "%s has no status on /diagnostics (statuses: %s)" % (node, sorted(levels)))
            for name in names:
                # Each stage worked at some point of the session (OK), and none stayed broken.
                self.assertIn(DiagnosticStatus.OK, levels[name], "%s never OK; last: %s" % (name, last[name].message))
                self.assertNotEqual(last[name].level, DiagnosticStatus.ERROR, "%s: %s" % (name, last[name].message))
                keys = {kv.key for kv in last[name].values}
                self.assertIn("dropped in all", keys, name)
        tracker = [last[n] for n in last if n.startswith("kinfu_tracker:")][0]
        values = {kv.key: kv.value for kv in tracker.values}
        self.assertGreater(int(values["frames fused"]), 30, values)

if __name__ == "__main__":
    rostest.rosrun("marvis_sim", "ar_chain", ArChain)
