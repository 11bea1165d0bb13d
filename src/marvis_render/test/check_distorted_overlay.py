#!/usr/bin/env python3
"""rostest: the volume overlay on a distorted camera lands where the rectified image shows the
object, at the image corners. See distorted_overlay.test."""
import os
import tempfile
import threading
import time
import unittest

import cv2
import numpy as np
import rospy
import rostest
import tf2_ros
from geometry_msgs.msg import TransformStamped
from nodelet.srv import NodeletLoad
from sensor_msgs.msg import CameraInfo, Image

W, H = 640, 480
K = np.array([[525.0, 0, 319.5], [0, 525.0, 239.5], [0, 0, 1]])
D = np.array([0.25, -0.3, 0.002, -0.001, 0.0])  # a strong plumb_bob lens: corners move by ~15 px
P = np.array([[510.0, 0, 321.0, 0], [0, 512.0, 238.0, 0], [0, 0, 1, 0]])  # the rectified camera, not K
DEPTH_M = 0.5
BALL_M = 0.012
# The balls' pixels in the rectified image (P), near the four corners.
CORNERS = [(70, 55), (570, 55), (70, 425), (570, 425)]
SPACING_MM = 2.0


def ball_centres():
    """Camera-frame centres (m) of the balls P projects onto CORNERS."""
    return [np.array([(u - P[0, 2]) * DEPTH_M / P[0, 0], (v - P[1, 2]) * DEPTH_M / P[1, 1], DEPTH_M]) for u, v in CORNERS]


def write_volume(path):
    """The four balls as a MetaImage in the camera frame (identity tf), millimetres."""
    lo = np.array([-320.0, -250.0, DEPTH_M * 1000 - 20])
    size = np.array([640, 500, 40]) / SPACING_MM
    nx, ny, nz = (int(s) + 1 for s in size)
    z, y, x = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    p = np.stack([x, y, z], axis=-1) * SPACING_MM + lo
    data = np.zeros((nz, ny, nx), np.uint8)
    for c in ball_centres():
        data[np.linalg.norm(p - c * 1000.0, axis=-1) <= BALL_M * 1000.0] = 255
    with open(path, "wb") as f:
        f.write(("ObjectType = Image\nNDims = 3\nDimSize = %d %d %d\nElementSpacing = %g %g %g\n"
                 "Offset = %g %g %g\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n"
                 % (nx, ny, nz, SPACING_MM, SPACING_MM, SPACING_MM, lo[0], lo[1], lo[2])).encode())
        f.write(data.tobytes())


def write_transfer_function(path):
    with open(path, "w") as f:
        f.write("name balls\nunits absolute\niso 128\nunit_distance 1.0\n"
                "point 0 0 0 0 0\npoint 100 1 1 1 0\npoint 160 1 1 1 1\npoint 255 1 1 1 1\n")


def raw_image():
    """The camera's raw image: a white dot where its lens images each ball's centre."""
    img = np.full((H, W, 3), 40, np.uint8)
    raw, _ = cv2.projectPoints(np.array(ball_centres()), np.zeros(3), np.zeros(3), K, D)
    for u, v in raw.reshape(-1, 2):
        cv2.circle(img, (int(round(u * 16)), int(round(v * 16))), 6 * 16, (255, 255, 255), -1, cv2.LINE_AA, 4)
    return img, raw.reshape(-1, 2)


def centroids(mask):
    """Centroid (u, v) of the mask in each image quadrant, in CORNERS' order; None where empty."""
    out = []
    for u, v in CORNERS:
        x0 = 0 if u < W / 2 else W // 2
        y0 = 0 if v < H / 2 else H // 2
        ys, xs = np.nonzero(mask[y0:y0 + H // 2, x0:x0 + W // 2])
        out.append((xs.mean() + x0, ys.mean() + y0) if len(xs) else None)
    return out


class DistortedOverlay(unittest.TestCase):
    def test_the_overlay_lands_on_the_rectified_object_at_the_corners(self):
        folder = tempfile.mkdtemp(prefix="distorted_overlay_")
        volume, tf_file = os.path.join(folder, "balls.mha"), os.path.join(folder, "balls.tf")
        write_volume(volume)
        write_transfer_function(tf_file)
        image, raw_px = raw_image()

        lock = threading.Lock()
        rectified, renders = {}, {}

        def keep(store, channels):
            def cb(m):
                a = np.frombuffer(m.data, np.uint8).reshape(m.height, m.width, channels) if m.width else None
                with lock:
                    store[m.header.stamp.to_nsec()] = a
            return cb

        rospy.Subscriber("/camera/rgb/image_rect_color", Image, keep(rectified, 3), queue_size=20)
        rospy.Subscriber("/marvis/render/volume_image", Image, keep(renders, 4), queue_size=20)
        image_pub = rospy.Publisher("/camera/rgb/image_raw", Image, queue_size=2)
        info_pub = rospy.Publisher("/camera/rgb/camera_info", CameraInfo, queue_size=2)

        placement = TransformStamped()
        placement.header.stamp = rospy.Time.now()
        placement.header.frame_id, placement.child_frame_id = "camera_rgb_optical_frame", "medical_volume"
        placement.transform.rotation.w = 1.0
        broadcaster = tf2_ros.StaticTransformBroadcaster()
        broadcaster.sendTransform(placement)

        name = "distorted_renderer"
        for key, value in {"volume": volume, "mode": "iso", "preset": tf_file, "use_preset_iso": True,
                           "match_camera_exposure": False, "publish_augmented": False}.items():
            rospy.set_param("/%s/%s" % (name, key), value)
        manager = rospy.get_param("~manager")
        rospy.wait_for_service(manager + "/load_nodelet", timeout=30)
        self.assertTrue(rospy.ServiceProxy(manager + "/load_nodelet", NodeletLoad)(
            name, "marvis_render/VolumeRenderer", [], [], [], "").success)

        info = CameraInfo(width=W, height=H, distortion_model="plumb_bob", D=list(D), K=list(K.flatten()),
                          R=[1, 0, 0, 0, 1, 0, 0, 0, 1], P=list(P.flatten()))
        info.header.frame_id = "camera_rgb_optical_frame"
        msg = Image(height=H, width=W, encoding="rgb8", step=W * 3, data=image.tobytes())
        msg.header.frame_id = "camera_rgb_optical_frame"
        deadline = time.time() + 60
        pair = None
        while time.time() < deadline and pair is None:
            stamp = rospy.Time.now()
            info.header.stamp = msg.header.stamp = stamp
            info_pub.publish(info)
            image_pub.publish(msg)
            time.sleep(0.1)
            with lock:
                both = [s for s in renders if renders[s] is not None and s in rectified]
                if both:
                    pair = rectified[both[-1]], renders[both[-1]]
        self.assertIsNotNone(pair, "no render beside a rectified image in 60 s")
        rect, render = pair
        dots = centroids(rect[:, :, 0] > 150)
        balls = centroids(render[:, :, 3] > 128)
        for i, (u, v) in enumerate(CORNERS):
            rospy.loginfo("corner %s: raw dot %s, rectified dot %s, ball drawn at %s", CORNERS[i],
                          np.round(raw_px[i], 2), dots[i] and np.round(dots[i], 2), balls[i] and np.round(balls[i], 2))
        for i, (u, v) in enumerate(CORNERS):
            self.assertIsNotNone(dots[i], "no dot near %s in the rectified image" % (CORNERS[i],))
            self.assertIsNotNone(balls[i], "no ball drawn near %s" % (CORNERS[i],))
            # The rectified image shows the object where P projects it, and so does the overlay.
            self.assertLess(np.hypot(dots[i][0] - u, dots[i][1] - v), 1.0, "rectified dot %s vs %s" % (dots[i], (u, v)))
            self.assertLess(np.hypot(balls[i][0] - dots[i][0], balls[i][1] - dots[i][1]), 1.5,
                            "ball drawn at %s, its dot at %s" % (balls[i], dots[i]))
            # The lens matters here: the raw image has the dot pixels away.
            self.assertGreater(np.hypot(raw_px[i][0] - u, raw_px[i][1] - v), 8.0)


if __name__ == "__main__":
    rospy.init_node("check_distorted_overlay")
    rostest.rosrun("marvis_render", "distorted_overlay", DistortedOverlay)
