#!/usr/bin/env python3
"""rostest of the whole graph through faults (issue 16, item 3). This node is the camera: it
replays a recorded session (the scan, then its live part back and forth, re-stamped on a clock
it publishes) and spoils it on a schedule: frames dropped, reordered or given duplicated
stamps, colour without depth and depth without colour, a camera_info whose size changes, NaN
and garbage depth, an all-saturated probe, the head out of view, the camera unplugged and
plugged back in, and the tracker's process killed. After each fault it checks that the graph
runs on (augmented images and a tracked head again within the recovery time; for the killed
tracker, tracking within 1 s of its respawn), that the fault was reported (a warning or an
error from the chain on /rosout or /diagnostics), and at the end that nothing saved was lost
(the model and its registration as they were saved). Ground truth is neither published nor
read."""
import hashlib
import json
import os
import random
import re
import signal
import struct
import threading
import time
import unittest
import xmlrpc.client

import numpy as np
import rosbag
import rosgraph
import rospy
import rostest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from marvis_msgs.msg import TrackingStatus
from rosgraph_msgs.msg import Clock, Log
from sensor_msgs.msg import CameraInfo, Image
from tf2_msgs.msg import TFMessage

RGB, RGB_INFO = "/camera/rgb/image_raw", "/camera/rgb/camera_info"
DEPTH, DEPTH_INFO = "/camera/depth_registered/image_raw", "/camera/depth_registered/camera_info"
PROBE, PROBE_INFO = "/probe_camera/image_raw", "/probe_camera/camera_info"
CAMERA = (RGB, RGB_INFO, DEPTH, DEPTH_INFO, PROBE, PROBE_INFO)
IMAGES = (RGB, DEPTH)
BACKGROUND = "/marvis/background/image"
CHAIN_NODES = ("/marvis_manager", "/kinfu_tracker")  # the nodelets log under their process's name
CHAIN_STATUS = ("face_segmentation", "kinfu_tracker", "registration", "volume_renderer", "light_probe_sh",
                "compositor", "background_capture", "rectify")
TRACKED = (TrackingStatus.TRACKING, TrackingStatus.RECOVERED)
PERIOD = 1.0 / 30

# The schedule: (name, seconds, what the chain must say about it: a pattern of its warning or
# error, which the undisturbed replay before the first fault must not show); each fault is
# followed by the recovery time.
FAULTS = [
    ("frames_dropped_10pct", 3.0, r"frames missing in the (depth|colour) stream"),
    ("frames_out_of_order", 2.0, r"not newer than the last one"),
    ("duplicated_stamps", 2.0, r"not newer than the last one"),
    ("colour_without_depth", 2.0, r"colour image without a depth image"),
    ("depth_without_colour", 2.0, r"depth image without a colour image"),
    ("camera_info_changes_size", 2.0, r"but its camera_info says"),
    ("nan_depth", 2.0, r"negative values"),
    ("garbage_depth", 2.0, r"LOST|frame not tracked"),
    ("saturated_probe", 2.0, r"light_probe_sh|saturated|no mirror ball"),
    ("head_out_of_view", 10.0, r"LOST|frame not tracked"),
    ("camera_unplugged", 3.0, r"no frame for"),
    ("tracker_killed", 0.5, r"restarted"),
]


def stamp_of(raw):
    """The header stamp of a serialised message that starts with a Header (seq, secs, nsecs)."""
    _, secs, nsecs = struct.unpack_from("<III", raw, 0)
    return secs + 1e-9 * nsecs


def sha256(path):
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def per_second(events, pattern, seconds):
    """How many times a second the chain reported `pattern`: the frames a status counts for it,
    one for each other status or log line."""
    return sum(n for _, who, _, text, n in events if re.search(pattern, who + " " + text)) / seconds


class Camera:
    """The recording as a camera would deliver it: the whole session once, then its live part
    forth and back for as long as the schedule needs, every message re-stamped on one clock."""

    def __init__(self, bag_path, live_seconds):
        self.by_time, self.statics, self.background = [], [], None
        with rosbag.Bag(bag_path) as bag:
            for topic, msg, t in bag.read_messages(topics=list(CAMERA) + ["/tf_static", BACKGROUND]):
                if topic == "/tf_static":
                    kept = [x for x in msg.transforms if not x.child_frame_id.endswith("_gt")]
                    self.statics.extend(kept)
                elif topic == BACKGROUND:
                    self.background = msg
                else:
                    self.by_time.append((t.to_sec(), topic, msg))
        self.by_time.sort(key=lambda x: x[0])
        self.t0, self.t1 = self.by_time[0][0], self.by_time[-1][0]
        self.live0 = self.t1 - live_seconds

    def stream(self, until_s):
        """(seconds after the start, topic, message) in time order, up to until_s."""
        for t, topic, msg in self.by_time:
            yield t - self.t0, topic, msg
        base, forward = self.t1 - self.t0 + PERIOD, False
        live = [x for x in self.by_time if x[0] >= self.live0]
        span = self.t1 - self.live0
        while base < until_s:
            order = live if forward else live[::-1]
            for t, topic, msg in order:
                yield base + (t - self.live0 if forward else self.t1 - t), topic, msg
            base += span + PERIOD
            forward = not forward

    def advertise(self):
        self.pubs = {t: rospy.Publisher(t, Image if t in (RGB, DEPTH, PROBE) else CameraInfo, queue_size=30)
                     for t in CAMERA}
        self.clock = rospy.Publisher("/clock", Clock, queue_size=10)
        self.tf_static = rospy.Publisher("/tf_static", TFMessage, queue_size=1, latch=True)
        self.background_pub = rospy.Publisher(BACKGROUND, Image, queue_size=1, latch=True)

    def play(self, until_s, messages_for):
        """Publishes the stream and a clock in real time (after advertise()): at each message,
        messages_for(offset, topic, message, stamp) gives what to publish instead."""
        start_sim = rospy.Time.from_sec(self.t0)
        wall0 = time.time() + 0.5
        stop = threading.Event()

        def clock():  # at 100 Hz, as rosbag play --clock: every node of the graph hears each tick
            while not stop.is_set():
                self.clock.publish(Clock(clock=start_sim + rospy.Duration.from_sec(max(0.0, time.time() - wall0))))
                time.sleep(0.01)

        threading.Thread(target=clock, daemon=True).start()
        self.tf_static.publish(TFMessage(transforms=self.statics))
        if self.background is not None:
            self.background_pub.publish(self.background)
        try:
            for offset, topic, msg in self.stream(until_s):
                if offset > until_s:
                    break
                delay = wall0 + offset - time.time()
                if delay > 0:
                    time.sleep(delay)
                for m in messages_for(offset, topic, msg, start_sim + rospy.Duration.from_sec(offset)):
                    self.pubs[topic].publish(m)
        finally:
            stop.set()


class Faults(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("check_faults")
        cls.lock = threading.Lock()
        cls.events, cls.status, cls.augmented = [], [], []  # (wall time, ...)
        rospy.Subscriber("/rosout", Log, cls.on_log, queue_size=500)  # rostest starts no rosout node
        rospy.Subscriber("/diagnostics", DiagnosticArray, cls.on_diagnostics, queue_size=100)
        rospy.Subscriber("/marvis/tracking/status", TrackingStatus, cls.on_status, queue_size=100)
        # The augmented images, as a viewer takes them (the chain works only for a subscriber);
        # of each only its stamp, read from the raw bytes.
        rospy.Subscriber("/marvis/augmented/image_raw", rospy.AnyMsg, cls.on_augmented, queue_size=10,
                         buff_size=1 << 24)
        cls.rng = random.Random(7)

    # --- what the chain says -------------------------------------------------------------
    @classmethod
    def on_log(cls, m):
        if m.name in CHAIN_NODES and m.level >= Log.WARN:
            with cls.lock:
                cls.events.append((time.time(), m.name, "log", m.msg, 1))

    @classmethod
    def on_diagnostics(cls, m):
        """Each status's drops and input problems of the period (with how many frames each),
        or its warning when it counts none."""
        now = time.time()
        with cls.lock:
            for st in m.status:
                if not st.name.startswith(CHAIN_STATUS):
                    continue
                values = {kv.key: kv.value for kv in st.values}
                counted = False
                for n_key, why_key in (("dropped this period", "last drop"),
                                       ("input problems this period", "last input problem")):
                    n = int(values.get(n_key, "0") or 0)
                    if n > 0:
                        cls.events.append((now, st.name, "diagnostics", values.get(why_key, ""), n))
                        counted = True
                if st.level >= DiagnosticStatus.WARN and not counted:
                    cls.events.append((now, st.name, "diagnostics", st.message, 1))

    @classmethod
    def on_status(cls, m):
        with cls.lock:
            cls.status.append((time.time(), m.header.stamp.to_sec(), m.state))

    @classmethod
    def on_augmented(cls, m):
        with cls.lock:
            cls.augmented.append((time.time(), stamp_of(m._buff)))

    # --- the camera ----------------------------------------------------------------------
    def tracker_pid(self):
        master = rosgraph.Master("/check_faults")
        try:
            uri = master.lookupNode("/kinfu_tracker")
            return xmlrpc.client.ServerProxy(uri).getPid("/check_faults")[2]
        except Exception:
            return None

    def spoil(self, fault, topic, msg, stamp, state):
        """The messages to publish instead of msg under `fault` (a list; empty drops it)."""
        def restamped(m, s=stamp):
            m.header.stamp = s
            return m
        if fault is None:
            return [restamped(msg)]
        if fault == "frames_dropped_10pct" and topic in IMAGES and self.rng.random() < 0.1:
            return []
        if fault == "frames_out_of_order" and topic in IMAGES:
            held = state.pop(topic, None)
            if held is None:  # each first of two is held back and sent after the second
                state[topic] = (msg, stamp)
                return []
            return [restamped(msg), restamped(held[0], held[1])]
        if fault == "duplicated_stamps" and topic in (RGB, RGB_INFO, DEPTH, DEPTH_INFO):
            n, last = state.get(topic, (0, None))
            if n % 2 == 1:  # every second frame carries the stamp of the one before
                stamp = last
            state[topic] = (n + 1, stamp)
            return [restamped(msg, stamp)]
        if fault == "colour_without_depth" and topic in (DEPTH, DEPTH_INFO):
            return []
        if fault == "depth_without_colour" and topic in (RGB, RGB_INFO):
            return []
        if fault == "camera_info_changes_size" and topic in (RGB_INFO, DEPTH_INFO):
            info = CameraInfo(header=msg.header, width=msg.width // 2, height=msg.height // 2,
                              distortion_model=msg.distortion_model, D=msg.D, R=msg.R,
                              K=[v / 2 if i < 6 else v for i, v in enumerate(msg.K)],
                              P=[v / 2 if i < 8 else v for i, v in enumerate(msg.P)])
            return [restamped(info)]
        if fault == "nan_depth" and topic == DEPTH:
            n = state["n"] = state.get("n", 0) + 1
            if n % 4 == 0:  # a frame of NaN alone
                return [restamped(Image(header=msg.header, height=msg.height, width=msg.width, encoding="32FC1",
                                        is_bigendian=0, step=msg.width * 4,
                                        data=np.full(msg.height * msg.width, np.nan, np.float32).tobytes()))]
            d = np.frombuffer(msg.data, np.uint16).reshape(msg.height, msg.width).astype(np.float32) / 1000
            d[d == 0] = np.nan
            noise = np.random.default_rng(self.rng.randrange(1 << 30)).random(d.shape)
            d[noise < 0.3] = np.nan
            d[noise > 0.98] = np.inf
            d[(noise > 0.96) & (noise <= 0.98)] = -1.0
            return [restamped(Image(header=msg.header, height=msg.height, width=msg.width, encoding="32FC1",
                                    is_bigendian=0, step=msg.width * 4, data=d.tobytes()))]
        if fault == "garbage_depth" and topic == DEPTH:
            data = np.random.default_rng(self.rng.randrange(1 << 30)).integers(0, 65536, msg.height * msg.width,
                                                                             dtype=np.uint16)
            return [restamped(Image(header=msg.header, height=msg.height, width=msg.width, encoding=msg.encoding,
                                    is_bigendian=0, step=msg.step, data=data.tobytes()))]
        if fault == "saturated_probe" and topic == PROBE:
            return [restamped(Image(header=msg.header, height=msg.height, width=msg.width, encoding=msg.encoding,
                                    is_bigendian=0, step=msg.step, data=b"\xff" * len(msg.data)))]
        if fault == "head_out_of_view" and topic in IMAGES:
            if topic == DEPTH:  # a wall 2.5 m away, beyond the 1.3 m cut
                data = np.full(msg.height * msg.width, 2500, np.uint16).tobytes()
                return [restamped(Image(header=msg.header, height=msg.height, width=msg.width, encoding=msg.encoding,
                                        is_bigendian=0, step=msg.step, data=data))]
            bg = self.camera.background  # the empty room
            if bg is not None and (bg.width, bg.height, bg.encoding) == (msg.width, msg.height, msg.encoding):
                return [restamped(Image(header=msg.header, height=msg.height, width=msg.width, encoding=msg.encoding,
                                        is_bigendian=0, step=msg.step, data=bg.data))]
            return [restamped(Image(header=msg.header, height=msg.height, width=msg.width, encoding=msg.encoding,
                                    is_bigendian=0, step=msg.step, data=b"\x80" * len(msg.data)))]
        if fault == "camera_unplugged" and topic in CAMERA:
            return []
        return [restamped(msg)]

    def play(self, schedule, until_s):
        """Plays the camera, spoiled by the schedule's faults; kills the tracker when its fault
        begins. Returns the wall time of each fault's start and end, and the kill's record."""
        walls, kill, state, current = {}, [{}], {}, [None]

        def messages_for(offset, topic, msg, stamp):
            fault = next((name for name, a, b in schedule if a <= offset < b), None)
            if fault != current[0]:
                if current[0] is not None:
                    walls[current[0]] = (walls[current[0]][0], time.time())
                if fault is not None:
                    walls[fault] = (time.time(), None)
                    rospy.loginfo("check_faults: %s for %.1f s", fault,
                                  next(b - a for name, a, b in schedule if name == fault))
                    if fault == "tracker_killed":
                        kill[0] = self.kill_tracker()  # the record its watcher completes
                current[0] = fault
                state.clear()
            return self.spoil(fault, topic, msg, stamp, state)

        self.camera.play(until_s, messages_for)
        if current[0] is not None:
            walls[current[0]] = (walls[current[0]][0], time.time())
        return walls, kill[0]

    def kill_tracker(self):
        pid = self.tracker_pid()
        if pid is None:
            return {"error": "no tracker process found"}
        os.kill(pid, signal.SIGKILL)
        killed = time.time()
        record = {"pid": pid, "killed": killed}

        def watch():  # the respawned process: a new pid registered under the same name
            while time.time() < killed + 20:
                new = self.tracker_pid()
                if new is not None and new != pid:
                    record["respawned"] = time.time()
                    return
                time.sleep(0.02)

        threading.Thread(target=watch, daemon=True).start()
        return record

    # --- the test ------------------------------------------------------------------------
    def test_the_graph_survives_every_fault(self):
        work = rospy.get_param("~work")
        recovery = rospy.get_param("~recovery_s", 3.0)
        self.camera = Camera(rospy.get_param("~bag"), rospy.get_param("~live_seconds", 3.0))
        self.camera.advertise()
        session_s = self.camera.t1 - self.camera.t0
        settle = session_s + 5.0  # the scan, then tracking undisturbed
        schedule, t = [], settle
        for name, seconds, _ in FAULTS:
            schedule.append((name, t, t + seconds))
            t += seconds + recovery
        time.sleep(rospy.get_param("~start_delay", 6.0))  # the chain's nodes start and subscribe
        saved = {}

        def watch_saved():  # the model and its registration as they are first saved
            model, registration = work + "/model.tsdf", work + "/model.registration"
            while not saved.get("done"):
                for path in (model, registration):
                    if path not in saved and os.path.exists(path):
                        time.sleep(0.5)  # written atomically; a moment for the registration's fit
                        saved[path] = sha256(path)
                time.sleep(0.2)

        threading.Thread(target=watch_saved, daemon=True).start()
        walls, kill = self.play(schedule, t + 1.0)
        time.sleep(1.0)
        saved["done"] = True

        with self.lock:
            events, status, augmented = list(self.events), list(self.status), list(self.augmented)
        first = walls[FAULTS[0][0]][0]
        baseline = [e for e in events if first - 4.0 <= e[0] < first]
        rows, lines = [], []
        for name, _, expected in FAULTS:
            begin, end = walls[name]
            if name == "tracker_killed":  # never respawned: never back
                since = kill.get("respawned", float("inf"))
                bound = 1.0
            else:
                since, bound = end, recovery
            tracked = [w for w, _, s in status if w > since and s in TRACKED]
            shown = [w for w, _ in augmented if w > since]
            back_s = max(tracked[0] if tracked else float("inf"), shown[0] if shown else float("inf")) - since
            said = sorted({"%s (%s): %s" % (who, kind, text[:160]) for w, who, kind, text, _ in events
                           if begin <= w <= end + 1.5 and re.search(expected, who + " " + text)})
            # The report must come from the fault: what the undisturbed replay also says (a frame
            # lost to a full queue on this loaded machine) must be far rarer there.
            during = per_second([e for e in events if begin <= e[0] <= end + 1.5], expected, end + 1.5 - begin)
            before = per_second(baseline, expected, 4.0)
            caused = bool(said) and during > 3 * before
            row = {"fault": name, "seconds": round(end - begin, 2), "recovered_s": round(back_s, 3),
                   "recovery_bound_s": bound, "reported": said[:4],
                   "reports_per_s": {"during": round(during, 2), "before_the_faults": round(before, 2)},
                   "survived": back_s <= bound and caused}
            if name == "tracker_killed":
                row["respawn_s"] = round(kill["respawned"] - kill["killed"], 3) if "respawned" in kill else None
            rows.append(row)
            lines.append("%-26s back in %6.2f s (bound %.1f), %d reports%s" %
                         (name, back_s, bound, len(said), ": " + said[0] if said else ""))
        print("check_faults:\n  " + "\n  ".join(lines))
        print("check_faults: before the first fault (4 s): %s" % sorted({e[3][:100] for e in baseline}))
        print("check_faults: heard %d log lines, %d diagnostics warnings, %d tracking statuses, %d augmented images" %
              (sum(e[2] == "log" for e in events), sum(e[2] == "diagnostics" for e in events), len(status),
               len(augmented)))

        # Nothing saved is lost: the model and registration as first saved, still there.
        kept = {p: os.path.exists(p) and sha256(p) == h for p, h in saved.items() if p != "done"}
        report = rospy.get_param("~report", "")
        if report:
            self.write_report(report, rows, kept)
        for row in rows:
            self.assertTrue(row["reported"], "%s: not reported by any node of the chain" % row["fault"])
            self.assertGreater(row["reports_per_s"]["during"], 3 * row["reports_per_s"]["before_the_faults"],
                               "%s: reported as often before the fault" % row["fault"])
            self.assertLessEqual(row["recovered_s"], row["recovery_bound_s"],
                                 "%s: the chain did not track and show the head again in time" % row["fault"])
        self.assertIn(work + "/model.tsdf", kept, "the model was never saved")
        self.assertIn(work + "/model.registration", kept, "the registration was never saved")
        for path, same in kept.items():
            self.assertTrue(same, "%s changed or is gone" % path)

    @staticmethod
    def write_report(path, rows, kept):
        path = os.path.abspath(path)
        report = json.load(open(path)) if os.path.exists(path) else {}
        report["faults"] = {"rows": rows, "saved_files_kept": kept,
                            "how": "check_faults.py (faults_chain.test): one replay of the whole graph, each fault "
                                   "followed by a recovery time; survived = reported by the chain and the head "
                                   "tracked and shown again in time"}
        summary = report.setdefault("summary", {})
        summary["faults_tried"] = len(rows)
        summary["faults_survived"] = sum(r["survived"] for r in rows) if all(kept.values()) else 0
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path, "w") as f:
            json.dump(report, f, indent=2, sort_keys=True)
            f.write("\n")


if __name__ == "__main__":
    rostest.rosrun("marvis_sim", "faults", Faults)
