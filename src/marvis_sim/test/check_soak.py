#!/usr/bin/env python3
"""rostest of the whole graph under load (issue 16, item 4): check_faults.py's camera plays the
recorded session (the scan, then its live part back and forth) at 30 Hz for ~minutes, with no
fault. Every 10 s (~sample_s) it samples the chain's resident memory (every process of the graph but this
one), the augmented images' rate and their latency (arrival minus when their colour frame was
published), and it keeps every error the chain logs. After the warm-up, memory must stay flat
(its fitted growth over the run), rate and latency must not decay (the last third against the
first, allowing for the stages' own work per frame when the host ran them slower), and no error
may be logged. make soak runs it for an hour; make test for a minute."""
import collections
import json
import os
import sys
import threading
import time
import unittest
import xmlrpc.client

import numpy as np
import rosgraph
import rospy
import rostest
from marvis_msgs.msg import StageTiming
from rosgraph_msgs.msg import Log

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from check_faults import CHAIN_NODES, RGB, Camera, stamp_of  # noqa: E402



# The stages a frame passes through in turn, whose summed work (median ms in a window) stands
# for how fast the host runs the chain then.
WORK_STAGES = ("segmentation", "tracking", "rendering", "compositing")


def rss_mb(pid):
    try:
        with open("/proc/%d/status" % pid) as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return None


class Soak(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("check_soak")
        cls.lock = threading.Lock()
        # arrivals: only the current sampling window's, pruned by the sampler, so that an hour's
        # run neither grows the harness nor lengthens the scan it makes under the lock.
        cls.errors, cls.arrivals, cls.published = [], collections.deque(), {}
        cls.timings = collections.deque()  # (arrival, stage, ms): the current window's, as arrivals
        rospy.Subscriber("/rosout", Log, cls.on_log, queue_size=500)
        rospy.Subscriber("/marvis/timing", StageTiming, cls.on_timing, queue_size=500)
        # The augmented images, as a viewer takes them (the chain composes only for one); of
        # each only its stamp, read from the raw bytes.
        rospy.Subscriber("/marvis/augmented/image_raw", rospy.AnyMsg, cls.on_augmented, queue_size=10,
                         buff_size=1 << 24)

    @classmethod
    def on_log(cls, m):
        if m.name in CHAIN_NODES and m.level >= Log.ERROR:
            with cls.lock:
                cls.errors.append((time.time(), m.name, m.msg))

    @classmethod
    def on_timing(cls, m):
        if m.stage in WORK_STAGES:
            with cls.lock:
                cls.timings.append((time.time(), m.stage, m.ms))

    @classmethod
    def on_augmented(cls, m):
        now, stamp = time.time(), round(stamp_of(m._buff), 6)
        with cls.lock:
            sent = cls.published.pop(stamp, None)
            cls.arrivals.append((now, None if sent is None else 1000 * (now - sent)))

    def chain_pids(self):
        """The graph's processes: every node registered with the master except this one."""
        master = rosgraph.Master("/check_soak")
        pids = {}
        _, _, services = master.getSystemState()
        nodes = {n for _, ns in services for n in ns}
        for node in sorted(nodes):
            if node in ("/check_soak", rospy.get_name()):
                continue
            try:
                pids[node] = xmlrpc.client.ServerProxy(master.lookupNode(node)).getPid("/check_soak")[2]
            except Exception:
                pass
        return pids

    def test_memory_rate_and_latency_hold(self):
        minutes = rospy.get_param("~minutes", 1.0)
        warm_up_s = rospy.get_param("~warm_up_s", 30.0)
        camera = Camera(rospy.get_param("~bag"), rospy.get_param("~live_seconds", 3.0))
        camera.advertise()
        time.sleep(rospy.get_param("~start_delay", 6.0))
        session_s = camera.t1 - camera.t0
        until_s = session_s + 60.0 * minutes
        sample_s = rospy.get_param("~sample_s", 10.0)
        samples, done = [], threading.Event()

        def sample():
            pids = self.chain_pids()
            start = time.time()
            while not done.wait(sample_s):
                now = time.time()
                with self.lock:
                    while self.arrivals and self.arrivals[0][0] < now - sample_s:
                        self.arrivals.popleft()
                    window = [lat for w, lat in self.arrivals if w < now]
                    while self.timings and self.timings[0][0] < now - sample_s:
                        self.timings.popleft()
                    by_stage = collections.defaultdict(list)
                    for _, stage, ms in self.timings:
                        by_stage[stage].append(ms)
                rss = {n: rss_mb(p) for n, p in pids.items()}
                lat = [v for v in window if v is not None]
                samples.append({"t_s": round(now - start, 1), "rss_mb": round(sum(v for v in rss.values() if v), 1),
                                "rss_mb_by_node": {n: round(v, 1) for n, v in rss.items() if v},
                                "fps": round(len(window) / sample_s, 2),
                                "work_ms": round(sum(float(np.median(v)) for v in by_stage.values()), 1)
                                if len(by_stage) == len(WORK_STAGES) else None,
                                "latency_ms_p95": round(float(np.percentile(lat, 95)), 1) if lat else None})

        def messages_for(offset, topic, msg, stamp):
            msg.header.stamp = stamp
            if topic == RGB:
                with self.lock:
                    self.published[round(stamp.to_sec(), 6)] = time.time() + 0.0005  # published just after
                    if len(self.published) > 600:  # colour frames whose augmented image never came
                        for k in sorted(self.published)[:300]:
                            del self.published[k]
            return [msg]

        threading.Thread(target=sample, daemon=True).start()
        t_start = time.time()
        camera.play(until_s, messages_for)
        done.set()
        time.sleep(0.5)
        with self.lock:
            errors = [e for e in self.errors if e[0] > t_start + session_s + warm_up_s]

        # After the scan and the warm-up: memory's fitted growth over the run, rate and latency.
        steady = [s for s in samples if s["t_s"] > session_s + warm_up_s and s["rss_mb"] > 0]
        self.assertGreaterEqual(len(steady), 3, "too few samples after the warm-up: %d" % len(steady))
        t = np.array([s["t_s"] for s in steady])
        rss = np.array([s["rss_mb"] for s in steady])
        slope = float(np.polyfit(t, rss, 1)[0]) if len(t) > 1 else 0.0
        growth_mb = slope * (t[-1] - t[0])
        third = max(1, len(steady) // 3)
        first, last = steady[:third], steady[-third:]
        fps_first, fps_last = np.mean([s["fps"] for s in first]), np.mean([s["fps"] for s in last])
        # The median window: one window holding the allocator's periodic trim (frame_memory.h) is not a trend.
        lat_first = np.median([s["latency_ms_p95"] for s in first if s["latency_ms_p95"] is not None] or [np.nan])
        lat_last = np.median([s["latency_ms_p95"] for s in last if s["latency_ms_p95"] is not None] or [np.nan])
        # How much longer the stages worked on a frame in the last third than in the first: the
        # host's speed and load, which swing by 2-3x within minutes on a 2-core machine. A queue
        # that builds up lengthens the latency and lowers the rate without lengthening the work,
        # so rate and latency are judged against the work's own change.
        work_first = np.median([s["work_ms"] for s in first if s["work_ms"]] or [np.nan])
        work_last = np.median([s["work_ms"] for s in last if s["work_ms"]] or [np.nan])
        slower = max(1.0, float(work_last / work_first)) if work_first > 0 and work_last > 0 else 1.0
        result = {"minutes": round((time.time() - t_start - session_s) / 60.0, 2), "warm_up_s": warm_up_s,
                  "sample_s": sample_s,
                  "rss_growth_mb": round(growth_mb, 2), "rss_mb_first": float(rss[0]), "rss_mb_last": float(rss[-1]),
                  "fps_min": min(s["fps"] for s in steady), "fps_first_third": round(float(fps_first), 2),
                  "fps_last_third": round(float(fps_last), 2),
                  "latency_ms_p95_first_third": round(float(lat_first), 1),
                  "latency_ms_p95_last_third": round(float(lat_last), 1),
                  "work_ms_first_third": round(float(work_first), 1), "work_ms_last_third": round(float(work_last), 1),
                  "errors_logged": len(errors), "first_errors": [e[2][:160] for e in errors[:5]], "samples": samples}
        print("check_soak: %.1f min after the scan: RSS %.1f -> %.1f MB (fitted growth %.2f MB), %.1f -> %.1f "
              "augmented images/s (min %.1f), latency p95 %.0f -> %.0f ms, stages' work %.1f -> %.1f ms a frame, "
              "%d errors logged" %
              (result["minutes"], rss[0], rss[-1], growth_mb, fps_first, fps_last, result["fps_min"], lat_first,
               lat_last, work_first, work_last, len(errors)))
        report = rospy.get_param("~report", "")
        if report:
            write_report(report, result)
        self.assertLessEqual(growth_mb, rospy.get_param("~max_rss_growth_mb", 5.0), "memory grows")
        self.assertGreaterEqual(fps_last, 0.9 * fps_first / slower, "the rate decays")
        self.assertLessEqual(lat_last, (1.5 * lat_first + 5.0) * slower, "the latency grows")
        self.assertEqual(errors, [], "errors logged under load")


def write_report(path, result):
    path = os.path.abspath(path)
    report = json.load(open(path)) if os.path.exists(path) else {}
    report["soak"] = dict(result, how="check_soak.py (soak_chain.test): the recorded session looped through the "
                                      "whole graph at 30 Hz; RSS of every process of the graph")
    summary = report.setdefault("summary", {})
    summary["soak_minutes"] = result["minutes"]
    summary["soak_rss_growth_mb"] = result["rss_growth_mb"]
    summary["soak_fps_min"] = result["fps_min"]
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as f:
        json.dump(report, f, indent=2, sort_keys=True)
        f.write("\n")


if __name__ == "__main__":
    rostest.rosrun("marvis_sim", "soak", Soak)
