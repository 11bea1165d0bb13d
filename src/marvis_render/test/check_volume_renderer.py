#!/usr/bin/env python3
"""rostest of the volume_renderer nodelet on a replayed recording with ground truth."""
import threading
import time
import unittest

import cv2
import numpy as np
import rospy
import rostest
from sensor_msgs.msg import CameraInfo, Image


def as_array(m, dtype, channels):
    a = np.frombuffer(m.data, dtype=dtype)
    return a.reshape(m.height, m.width, channels) if channels > 1 else a.reshape(m.height, m.width)


def rectified(depth, info):
    """The raw depth in the rectified camera the renderer draws in (P), nearest pixel."""
    K, D = np.array(info.K).reshape(3, 3), np.array(info.D)
    if not D.any():
        return depth
    P = np.array(info.P).reshape(3, 4)[:, :3]
    mx, my = cv2.initUndistortRectifyMap(K, D, None, P, (info.width, info.height), cv2.CV_32FC1)
    return cv2.remap(depth, mx, my, cv2.INTER_NEAREST, borderValue=0)


class Replay(unittest.TestCase):
    def test_renders_on_the_recorded_head(self):
        lock = threading.Lock()
        got = {"colour": {}, "depth": {}, "render_depth": {}, "render": {}, "augmented": {}}

        def keep(name):
            def cb(m):
                with lock:
                    got[name][m.header.stamp.to_nsec()] = m
            return cb

        rospy.Subscriber("/camera/rgb/image_raw", Image, keep("colour"), queue_size=200)
        rospy.Subscriber("/camera/depth_registered/image_raw", Image, keep("depth"), queue_size=200)
        info = []
        rospy.Subscriber("/camera/depth_registered/camera_info", CameraInfo, info.append, queue_size=1)
        rospy.Subscriber("/marvis/render/volume_depth", Image, keep("render_depth"), queue_size=200)
        rospy.Subscriber("/marvis/render/volume_image", Image, keep("render"), queue_size=200)
        rospy.Subscriber("/marvis/augmented/image_raw", Image, keep("augmented"), queue_size=200)
        start = time.time()
        def renders():  # a 0x0 image: the renderer had no placement for that colour image
            return sum(1 for m in got["render_depth"].values() if m.width > 0)

        while time.time() - start < 60 and not (len(got["colour"]) > 60 and renders() > 20):
            time.sleep(0.2)
        time.sleep(1.0)
        with lock:
            self.assertGreater(renders(), 20, "too few renders: %d" % renders())
            # Outputs carry the stamps of colour frames: the recording's frames lie on a 30 Hz
            # grid from its start (a busy machine may drop frames in this subscriber, so the
            # grid, not the frames we happened to receive, is the reference).
            t0 = min(got["colour"])
            for name in ("render_depth", "render", "augmented"):
                off_grid = [s for s in got[name] if abs((s - t0) * 30e-9 - round((s - t0) * 30e-9)) > 1e-3]
                self.assertEqual(off_grid, [], "%s: stamps that are no colour frame's" % name)
                shared = len(set(got[name]) & set(got["colour"]))
                self.assertGreaterEqual(shared, 0.5 * len(got[name]), "%s: %d of %d" % (name, shared, len(got[name])))
            m = next(iter(got["render"].values()))
            self.assertEqual(m.encoding, "rgba8")
            self.assertEqual(next(iter(got["augmented"].values())).encoding, "rgb8")
            errors, signed, checked = [], [], 0
            depth_stamps = np.array(sorted(got["depth"]))
            for stamp, rd in got["render_depth"].items():
                self.assertEqual(rd.encoding, "32FC1")
                if rd.width == 0:
                    continue  # 0x0: the renderer had no placement for this colour image yet
                # The depth frame of this colour frame: the nearest stamp, within 17 ms (a
                # realistic recording captures colour 12 ms after depth).
                nearest = int(depth_stamps[np.argmin(np.abs(depth_stamps - stamp))]) if len(depth_stamps) else None
                if nearest is None or abs(nearest - stamp) > 17e6 or not info:
                    continue
                rendered = as_array(rd, np.float32, 1)
                raw = as_array(got["depth"][nearest], np.uint16, 1)
                sensor = rectified(raw, info[-1]).astype(np.float64) / 1000.0
                both = np.isfinite(rendered) & (sensor > 0)
                if both.sum() < 2000:
                    continue
                errors.append(np.median(np.abs(rendered[both] - sensor[both])))
                signed.append(np.median(rendered[both] - sensor[both]))
                checked += 1
            self.assertGreater(checked, 10)
            # The render's depth is the recorded skin (Kinect noise about 1.5 mm at 0.7 m).
            median = float(np.median(errors))
            rospy.loginfo("volume_renderer: median |render depth - sensor depth| = %.2f mm (signed %.2f mm) over %d frames",
                          median * 1e3, float(np.median(signed)) * 1e3, checked)
            self.assertLess(median, 0.004)
            alpha = as_array(m, np.uint8, 4)[..., 3]
            self.assertGreater(int((alpha > 128).sum()), 2000)


if __name__ == "__main__":
    rospy.init_node("check_volume_renderer")
    rostest.rosrun("marvis_render", "volume_renderer_replay", Replay)
