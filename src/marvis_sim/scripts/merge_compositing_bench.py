#!/usr/bin/env python3
"""Merges the bench_ar runs of make bench-compositing into build/bench/compositing.json: per
technique, the full chain's output rate and latency and the compositor's ms per frame (live
recording); per head, occlusion on the `occlusion` recording. Prints a table.
Usage: merge_compositing_bench.py OUT technique=RUN.json ... occlusion=RUN.json ..."""
import json
import sys


def load(path):
    with open(path) as f:
        return json.load(f)


def main(out, args):
    techniques, occlusion = {}, {}
    for a in args:
        kind, path = a.split("=", 1)
        r = load(path)
        if kind == "occlusion":
            phase = r["phases"].get("occlusion", {})
            occlusion[r["head"]] = {"occlusion": phase.get("occlusion"), "summary": r["summary"],
                                    "stage_ms": phase.get("stage_ms", {})}
        else:
            live = r["phases"].get("live", {})
            techniques[kind] = {"head": r["head"], "summary": r["summary"], "latency_ms": live.get("latency_ms"),
                                "stage_ms": live.get("stage_ms", {}), "fps": live.get("fps"),
                                "volume_fps": live.get("volume_fps"), "dropped_ratio": live.get("dropped_ratio")}

    def fps(name):
        t = techniques.get(name)
        return t["summary"]["ar_fps"] if t else None

    ms = [t["summary"].get("compositing_ms_median") for t in techniques.values()]
    ms += [o["stage_ms"].get("compositing", {}).get("median") for o in occlusion.values()]
    ms = [m for m in ms if m is not None]
    ious = [o["occlusion"]["iou"] for o in occlusion.values() if o["occlusion"] and o["occlusion"]["iou"] is not None]
    lat = [t["summary"]["latency_ms_p95"] for t in techniques.values() if t["summary"].get("latency_ms_p95") is not None]
    summary = {
        "cam_fps": fps("cam"),
        "smooth_contours_fps": fps("smooth_contours"),
        "vb_ct_fps": fps("visible_background_ct"),
        "vb_mri_fps": fps("visible_background_mri"),  # null until its TSDF cast exists
        "vb_mri_uniform_fps": None,
        "compositing_ms_max": max(ms) if ms else None,
        "vb_mri_ms": None,
        "occlusion_iou_min": min(ious) if len(ious) == len(occlusion) and ious else None,
        "latency_ms_p95_max": max(lat) if lat else None,
    }
    with open(out, "w") as f:
        json.dump({"techniques": techniques, "occlusion": occlusion, "summary": summary}, f, indent=1)
    fmt = lambda v, spec: format(v, spec) if isinstance(v, (int, float)) else "-"
    print(f"{'technique':24} {'fps':>6} {'p95 ms':>7} {'compositing ms':>15}")
    for name, t in techniques.items():
        print(f"{name:24} {fmt(t['summary']['ar_fps'], '6.1f')} {fmt(t['summary']['latency_ms_p95'], '7.1f')} "
              f"{fmt(t['summary'].get('compositing_ms_median'), '15.2f')}")
    for head, o in occlusion.items():
        x = o["occlusion"] or {}
        print(f"occlusion {head:14} IoU {fmt(x.get('iou'), '.3f')}, camera image on {fmt(100 * x['real_share'] if x.get('real_share') is not None else None, '.1f')} % "
              f"of the hidden pixels over {x.get('frames', 0)} frames")
    print("wrote", out)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2:])
