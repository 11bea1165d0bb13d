#!/usr/bin/env python3
"""rostest: every nodelet refuses bad parameters with one FATAL line that names each of them,
ERROR on /diagnostics, and no crash (the manager still loads and lists nodelets)."""
import threading
import time
import unittest

import rospy
import rostest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nodelet.srv import NodeletList, NodeletLoad
from rosgraph_msgs.msg import Log

# nodelet name -> (type, its bad parameters, a fragment of the message each must produce)
CASES = {
    "bad_capture": ("marvis_tracking/DepthCapture",
                    {"rgb_width": -5, "retry_period": "soon"},
                    ["colour size -5x480 is not one", "~retry_period must be a number, not 'soon'"]),
    "bad_rectify": ("marvis_tracking/Rectify",
                    {"interpolation": "cubic"},
                    ["~interpolation must be one of auto, nearest, linear, not 'cubic'"]),
    "bad_segmentation": ("marvis_tracking/FaceSegmentation",
                         {"z_max": -1.0, "cloud_every": "many", "max_stamp_gap": 2.0, "roi": [1, 2]},
                         ["~z_max must be positive", "~cloud_every must be an integer, not 'many'",
                          "~max_stamp_gap must lie in [0, 1)", "~roi must be [x, y, width, height]"]),
    "bad_tracker": ("marvis_tracking/KinfuTracker",
                    {"resolution": 2, "icp_max_angle_deg": 120.0, "use_unfiltered": "yes"},
                    ["~resolution must be at least 8, not 2", "ICP gates",
                     "~use_unfiltered must be true or false, not 'yes'"]),
    "bad_probe_sh": ("marvis_lighting/LightProbeSh",
                     {"mapping": "cube", "smoothing": 1.5, "max_rate": -1.0},
                     ["~mapping must be one of mirror_ball, angular_map, not 'cube'", "~smoothing must lie in [0, 1)",
                      "~max_rate must be at least 0, not -1"]),
    "bad_probe_camera": ("marvis_lighting/ProbeCamera",
                         {"width": 0, "bracket_size": 3, "pose": "1 2", "parent_frame": "world"},
                         ["~width must be at least 1, not 0", "needs a manual ~exposure",
                          "~pose must be six numbers (x y z yaw pitch roll), not '1 2'"]),
    "bad_face_lighting": ("marvis_lighting/FaceLighting",
                          {"albedo": [1.0, 2.0], "stride": 0},
                          ["~albedo must be three positive numbers", "~stride must be at least 1, not 0"]),
    "bad_background": ("marvis_render/BackgroundCapture",
                       {"frames": 0},
                       ["~frames must be at least 1, not 0"]),
    "bad_compositor": ("marvis_render/Compositor",
                       {"max_reference_age": 0.0, "head_frame": ""},
                       ["~max_reference_age must be positive, not 0", "~head_frame is required"]),
    "bad_registration": ("marvis_render/Registration",
                         {"anterior": "up", "skin_spacing_mm": -1.0, "closing_voxels": "two", "iso_value": "nan"},
                         ["~anterior: axis must be", "~skin_spacing_mm must be positive, not -1",
                          "~closing_voxels must be an integer, not 'two'"]),
    "bad_renderer": ("marvis_render/VolumeRenderer",
                     {"queue_size": 0},
                     ["~volume is required", "~queue_size must be at least 1, not 0"]),
}


class BadParameters(unittest.TestCase):
    def test_every_nodelet_lists_every_problem(self):
        manager = rospy.get_param("~manager")
        lock = threading.Lock()
        fatal, diagnostics = [], {}

        def on_log(m):
            if m.level == Log.FATAL:  # nodelets log under their manager's name
                with lock:
                    fatal.append(m.msg)

        def on_diagnostics(m):
            with lock:
                for s in m.status:
                    diagnostics[s.name] = s

        rospy.Subscriber("/rosout", Log, on_log, queue_size=100)
        rospy.Subscriber("/diagnostics", DiagnosticArray, on_diagnostics, queue_size=100)
        rospy.wait_for_service(manager + "/load_nodelet", timeout=30)
        load = rospy.ServiceProxy(manager + "/load_nodelet", NodeletLoad)
        time.sleep(1.0)  # the subscriptions connect to rosout and to the manager
        for name, (kind, params, _) in sorted(CASES.items()):
            for key, value in params.items():
                rospy.set_param("/%s/%s" % (name, key), value)
            self.assertTrue(load(name, kind, [], [], [], "").success, "%s did not load" % name)

        def line_of(name):
            with lock:
                return next((m for m in fatal if m.startswith(name + ": invalid parameters, not running: ")), None)

        def errors_reported():
            with lock:
                return all(any(k.startswith(n + ":") and s.level == DiagnosticStatus.ERROR for k, s in diagnostics.items())
                           for n in CASES)

        deadline = time.time() + 30
        while time.time() < deadline and not (all(line_of(n) for n in CASES) and errors_reported()):
            time.sleep(0.2)
        for name, (_, _, fragments) in sorted(CASES.items()):
            line = line_of(name)
            self.assertIsNotNone(line, "no FATAL line from %s; got %s" % (name, fatal))
            for f in fragments:
                self.assertIn(f, line, "%s's line lacks '%s'" % (name, f))
            # A number given as text, as a launch file's value="nan" arrives, is a number.
            self.assertNotIn("~iso_value", line)
            with lock:
                status = [s for k, s in diagnostics.items() if k.startswith(name + ":")]
            self.assertTrue(status, "%s reports nothing on /diagnostics (got %s)" % (name, sorted(diagnostics)))
            self.assertEqual(status[0].level, DiagnosticStatus.ERROR, "%s: %s" % (name, status[0].message))
            self.assertIn("invalid parameters", status[0].message)
        # Nothing crashed: the manager still answers and holds every nodelet.
        listed = rospy.ServiceProxy(manager + "/list", NodeletList)().nodelets
        for name in CASES:
            self.assertIn(name, listed)


if __name__ == "__main__":
    rospy.init_node("check_bad_parameters")
    rostest.rosrun("marvis_sim", "bad_parameters", BadParameters)
