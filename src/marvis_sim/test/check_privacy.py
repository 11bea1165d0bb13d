#!/usr/bin/env python3
"""rostest: no patient identifier from the volume's DICOM headers reaches any topic (every
message's bytes, /rosout's log lines and /diagnostics included), any file the run saves, or
the run's ROS log files. The identifiers must be in the input (checked first), so the search
cannot pass because it looks for the wrong thing."""
import json
import os
import threading
import time
import unittest

import rosgraph
import rospy
import rostest


def variants(identifiers):
    out = set()
    for s in identifiers:
        out.update({s.encode(), s.lower().encode(), s.title().encode()})
    return sorted(out)


def files_under(root):
    for folder, _, names in os.walk(root):
        for n in names:
            yield os.path.join(folder, n)


class Privacy(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("check_privacy")
        cls.needles = variants(s[::-1] for s in rospy.get_param("~identifiers_reversed"))
        cls.work = rospy.get_param("~work")
        cls.series = rospy.get_param("~series")
        cls.lock = threading.Lock()
        cls.messages = {}  # topic -> messages searched
        cls.found = []     # (where, identifier)
        cls.subscribers = {}
        deadline = time.time() + rospy.get_param("~bag_seconds") + 40.0
        # Every topic anyone publishes, as raw bytes (rospy.AnyMsg: nothing deserialised).
        while time.time() < deadline and not rospy.is_shutdown():
            for topic, _ in rospy.get_published_topics():
                if topic not in cls.subscribers:
                    cls.subscribers[topic] = rospy.Subscriber(topic, rospy.AnyMsg, cls.search(topic), queue_size=50)
            if cls.replay_done() and time.time() > cls.replay_end + 8.0:
                break
            time.sleep(0.5)
        for s in cls.subscribers.values():
            s.unregister()

    replay_end = None

    @classmethod
    def replay_done(cls):
        # The replay (rosbag play) has left the graph once it has published.
        master = rosgraph.Master("/check_privacy")
        publishing = {n for _, nodes in master.getSystemState()[0] for n in nodes}
        played = any("play" in n for n in publishing)
        if played:
            cls.played = True
        if getattr(cls, "played", False) and not played and cls.replay_end is None:
            cls.replay_end = time.time()
        return cls.replay_end is not None

    @classmethod
    def search(cls, topic):
        def f(msg):
            data = msg._buff
            hits = [n for n in cls.needles if n in data]
            with cls.lock:
                cls.messages[topic] = cls.messages.get(topic, 0) + 1
                cls.found.extend((topic, n.decode()) for n in hits)
        return f

    def search_files(self, root):
        searched = 0
        for path in files_under(root):
            try:
                with open(path, "rb") as f:
                    data = f.read()
            except OSError:
                continue
            searched += 1
            self.found.extend((path, n.decode()) for n in self.needles if n in data)
        return searched

    def test_the_input_holds_the_identifiers(self):
        hits = set()
        for path in files_under(self.series):
            with open(path, "rb") as f:
                data = f.read()
            hits.update(n for n in self.needles if n in data)
        self.assertTrue(hits, "the identified series holds none of %s" % self.needles)

    def test_the_volume_was_read_and_the_chain_ran(self):
        with self.lock:
            seen = dict(self.messages)
        for topic in ("/rosout", "/diagnostics", "/marvis/augmented/image_raw", "/marvis/render/volume_image"):
            self.assertGreater(seen.get(topic, 0), 0, "nothing searched on %s; searched: %s" % (topic, seen))
        self.assertGreaterEqual(len(seen), 15, "only %d topics searched" % len(seen))

    def test_no_identifier_anywhere(self):
        searched_work = self.search_files(self.work)
        log_dir = os.path.join(os.environ.get("ROS_LOG_DIR", os.path.expanduser("~/.ros/log")), rospy.get_param("/run_id"))
        searched_logs = self.search_files(log_dir)
        rospy.loginfo("check_privacy: %d topics, %d messages, %d saved files, %d log files searched",
                      len(self.messages), sum(self.messages.values()), searched_work, searched_logs)
        report = rospy.get_param("~report", "")
        if report:  # make bench-reliability: the figures into reliability.json's summary
            path = os.path.abspath(report)
            data = json.load(open(path)) if os.path.exists(path) else {}
            data.setdefault("privacy", {}).update({
                "topics": len(self.messages), "messages": sum(self.messages.values()), "saved_files": searched_work,
                "log_files": searched_logs, "found": sorted(set("%s: %s" % f for f in self.found))})
            data.setdefault("summary", {})["identifier_leaks"] = len(set(self.found))
            with open(path, "w") as f:
                json.dump(data, f, indent=2, sort_keys=True)
        self.assertGreater(searched_work, 0, "the run saved nothing under %s" % self.work)
        self.assertEqual(self.found, [], "patient identifiers found: %s" % sorted(set(self.found)))


if __name__ == "__main__":
    rostest.rosrun("marvis_sim", "check_privacy", Privacy)
