#!/usr/bin/env python3
"""Loads every launch file in launch/ with its required arguments, as roslaunch would, and
checks that each node's package and program exist (a nodelet's plugin is checked by the
rostests that load it)."""
import os
import unittest

import roslaunch.config
import roslaunch.xmlloader
import roslib.packages
import rospy
import rostest

# The arguments each file needs; every other argument has a default.
REQUIRED = {
    "demo.launch": ["bag:=x.bag", "out:=/tmp"],
    "live.launch": ["volume:=x.nii.gz"],
    "ar.launch": ["volume:=x.nii.gz"],
    "bench_ar.launch": ["bags:=x.bag", "out:=x.json", "work:=/tmp", "volume:=x.nii.gz"],
    "registration.launch": ["volume:=x.nii.gz"],
    "render.launch": ["volume:=x.nii.gz"],
    "replay.launch": ["bag:=x.bag"],
    "rectify.launch": ["manager:=x"],
    "compositing.launch": ["manager:=x"],
}
VARIANTS = {"live.launch": [["model:=/tmp/model"], ["estimate_scale:=true", "rviz:=false"]]}


def load(path, args):
    loader = roslaunch.xmlloader.XmlLoader()
    config = roslaunch.config.ROSLaunchConfig()
    loader.load(path, config, argv=["roslaunch", path] + args, verbose=False)
    return config


class LaunchFiles(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("check_launch_files")
        cls.folder = rospy.get_param("~launch_dir")

    def test_every_launch_file_loads_and_names_existing_programs(self):
        files = sorted(f for f in os.listdir(self.folder) if f.endswith(".launch"))
        self.assertGreaterEqual(len(files), 10, files)
        problems = []
        for name in files:
            for extra in [[]] + VARIANTS.get(name, []):
                args = REQUIRED.get(name, []) + extra
                try:
                    config = load(os.path.join(self.folder, name), args)
                except Exception as e:  # what roslaunch would print
                    problems.append("%s %s: %s" % (name, " ".join(args), e))
                    continue
                if not config.nodes:
                    problems.append("%s starts nothing" % name)
                for node in config.nodes:
                    if not roslib.packages.find_node(node.package, node.type):
                        problems.append("%s: node %s: no program %s in package %s" %
                                        (name, node.name, node.type, node.package))
        self.maxDiff = None
        self.assertEqual(problems, [])

    def test_a_missing_required_argument_is_an_error(self):
        folder = self.folder
        with self.assertRaises(Exception):
            load(os.path.join(folder, "live.launch"), [])  # volume is required


if __name__ == "__main__":
    rostest.rosrun("marvis_sim", "launch_files", LaunchFiles)
