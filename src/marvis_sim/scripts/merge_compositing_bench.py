#!/usr/bin/env python3
"""Merges the bench_ar runs of make bench-compositing into build/bench/compositing.json: per
technique, the full chain's output rate and latency and the compositor's ms per frame (live
recording); VB-MRI also with the uniformly fine step of the seed's comparison
(visible_background_mri_uniform), its cost being the compositor's plus the tracker's cast of
the clipped model (stage clipped_model_cast); per head, occlusion on the `occlusion`
recording. Prints a table.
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

    def median_ms(name, stage):
        t = techniques.get(name)
        return t["stage_ms"].get(stage, {}).get("median") if t else None

    vb_mri = ("visible_background_mri", "visible_background_mri_uniform")
    vb_mri_ms = None
    if median_ms(vb_mri[0], "compositing") is not None and median_ms(vb_mri[0], "clipped_model_cast") is not None:
        vb_mri_ms = median_ms(vb_mri[0], "compositing") + median_ms(vb_mri[0], "clipped_model_cast")
    # compositing_ms_max: blend, CAM, smooth contours, VB-CT and occlusion (VB-MRI has its own)
    ms = [t["summary"].get("compositing_ms_median") for n, t in techniques.items() if n not in vb_mri]
    ms += [o["stage_ms"].get("compositing", {}).get("median") for o in occlusion.values()]
    ms = [m for m in ms if m is not None]
    ious = [o["occlusion"]["iou"] for o in occlusion.values() if o["occlusion"] and o["occlusion"]["iou"] is not None]
    # The uniform step is the seed's slow comparison, not a way to run it.
    lat = [t["summary"]["latency_ms_p95"] for n, t in techniques.items()
           if n != vb_mri[1] and t["summary"].get("latency_ms_p95") is not None]
    summary = {
        "cam_fps": fps("cam"),
        "smooth_contours_fps": fps("smooth_contours"),
        "vb_ct_fps": fps("visible_background_ct"),
        "vb_mri_fps": fps(vb_mri[0]),
        "vb_mri_uniform_fps": fps(vb_mri[1]),
        "compositing_ms_max": max(ms) if ms else None,
        "vb_mri_ms": vb_mri_ms,
        "vb_mri_cast_ms": median_ms(vb_mri[0], "clipped_model_cast"),
        "vb_mri_uniform_cast_ms": median_ms(vb_mri[1], "clipped_model_cast"),
        "occlusion_iou_min": min(ious) if len(ious) == len(occlusion) and ious else None,
        "latency_ms_p95_max": max(lat) if lat else None,
    }
    with open(out, "w") as f:
        json.dump({"techniques": techniques, "occlusion": occlusion, "summary": summary}, f, indent=1)
    fmt = lambda v, spec: format(v, spec) if isinstance(v, (int, float)) else "-"
    print(f"{'technique':32} {'fps':>6} {'p95 ms':>7} {'compositing ms':>15} {'model cast ms':>14}")
    for name, t in techniques.items():
        print(f"{name:32} {fmt(t['summary']['ar_fps'], '6.1f')} {fmt(t['summary']['latency_ms_p95'], '7.1f')} "
              f"{fmt(t['summary'].get('compositing_ms_median'), '15.2f')} {fmt(median_ms(name, 'clipped_model_cast'), '14.2f')}")
    for head, o in occlusion.items():
        x = o["occlusion"] or {}
        print(f"occlusion {head:14} IoU {fmt(x.get('iou'), '.3f')}, camera image on {fmt(100 * x['real_share'] if x.get('real_share') is not None else None, '.1f')} % "
              f"of the hidden pixels over {x.get('frames', 0)} frames")
    print("wrote", out)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2:])
