#!/usr/bin/env python3
"""rostest of occlusion through the whole chain: where the recording's hand lies over the drawn
volume, the augmented image shows the rectified camera image, and the compositor's occlusion
mask covers the hand there."""
import threading
import time
import unittest

import numpy as np
import rospy
import rostest
from sensor_msgs.msg import Image


def pixels(msg):
    return np.frombuffer(msg.data, np.uint8).reshape(msg.height, msg.width, -1)


class OcclusionChain(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("check_occlusion_chain")
        cls.lock = threading.Lock()
        cls.stores = {name: {} for name in ("colour", "augmented", "truth", "mask")}
        topics = {"colour": "/camera/rgb/image_rect_color", "augmented": "/marvis/augmented/image_raw",
                  "truth": "/marvis/ground_truth/occluder_mask", "mask": "/marvis/augmented/occlusion_mask"}

        def keep(store):
            def f(m):
                with cls.lock:
                    store[m.header.stamp] = m
            return f

        # Whole images read at once (rospy's 64 kB default buffer takes a 1 MB image in 16 passes;
        # with four image topics this one Python process kept as few as 2 usable frames).
        for name, topic in topics.items():
            rospy.Subscriber(topic, Image, keep(cls.stores[name]), queue_size=400, buff_size=1 << 24)

    def test_the_hand_shows_the_real_image(self):
        deadline = time.time() + rospy.get_param("~bag_seconds") + 80
        last, n = time.time(), 0
        while time.time() < deadline:
            time.sleep(0.5)
            with self.lock:
                if len(self.stores["augmented"]) != n:
                    n, last = len(self.stores["augmented"]), time.time()
            if n > 0 and time.time() - last > 4.0:
                break
        with self.lock:
            s = {k: dict(v) for k, v in self.stores.items()}
        self.assertGreater(len(s["truth"]), 350, "the recording did not play")
        print("occlusion_chain: received " + ", ".join("%s %d" % (k, len(v)) for k, v in s.items()))
        frames, real_share, ious = 0, [], []
        for stamp, truth_msg in sorted(s["truth"].items()):
            if not all(stamp in s[k] for k in ("colour", "augmented", "mask")):
                continue
            truth = pixels(truth_msg)[..., 0] > 0
            mask = pixels(s["mask"][stamp])[..., 0] > 0
            shows_real = np.abs(pixels(s["augmented"][stamp]).astype(int) -
                                pixels(s["colour"][stamp]).astype(int)).max(axis=2) <= 2
            # Where the volume is drawn: the image changed, or the occlusion mask kept it real.
            drawn = ~shows_real | mask
            hidden = truth & drawn  # where the volume would cover the hand
            if hidden.sum() < 300:
                continue
            frames += 1
            real_share.append(float(shows_real[hidden].mean()))
            found = mask & drawn
            ious.append(float((found & hidden).sum()) / max(1, (found | hidden).sum()))
        print("occlusion_chain: %d frames with the hand over the drawn volume; real image on %.1f %% of those "
              "pixels (worst frame %.1f %%); occlusion mask IoU %.3f mean, %.3f worst" %
              (frames, 100 * np.mean(real_share or [0]), 100 * np.min(real_share or [0]), np.mean(ious or [0]),
               np.min(ious or [0])))
        # The tracker declares the head lost while the hand covers much of it (no volume then).
        self.assertGreaterEqual(frames, 3, "too few frames with the hand over the volume: %d" % frames)
        self.assertGreater(np.mean(real_share), 0.85)
        self.assertGreater(np.mean(ious), 0.7)  # loose: bench-compositing is to hold the 0.90 goal


if __name__ == "__main__":
    rostest.rosrun("marvis_sim", "occlusion_chain", OcclusionChain)
