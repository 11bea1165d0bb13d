#!/usr/bin/env python3
"""Merges the per-head results of bench_ar (build/bench/ar_<head>.json) into
build/bench/ar.json with the worst head's figures in "summary", and prints a table."""
import json
import sys


def main(out, inputs):
    heads = {}
    for path in inputs:
        with open(path) as f:
            r = json.load(f)
        heads[r["head"]] = r
    s = [h["summary"] for h in heads.values()]

    def worst(key, pick):
        values = [x[key] for x in s if x.get(key) is not None]
        return pick(values) if values else None

    summary = {
        "ar_fps_min": worst("ar_fps", min),
        "latency_ms_p95_max": worst("latency_ms_p95", max),
        "dropped_ratio_max": worst("dropped_ratio", max),
        "overlay_rms_mm_max": worst("overlay_rms_mm", max),
        "overlay_coarse_rms_mm_max": worst("overlay_coarse_rms_mm", max),
        "registration_success_ratio_min": worst("registration_success_ratio", min),
        "registration_s_max": worst("registration_s", max),
    }
    with open(out, "w") as f:
        json.dump({"heads": heads, "summary": summary}, f, indent=1)
    print(f"{'head':10} {'fps':>6} {'p50 ms':>7} {'p95 ms':>7} {'max ms':>7} {'dropped':>8} {'overlay':>8} {'coarse':>8} {'reg ok':>7} {'reg s':>6}")
    for name, h in heads.items():
        live = h["phases"].get("live", {})
        lat = live.get("latency_ms", {})
        x = h["summary"]
        fmt = lambda v, spec: format(v, spec) if isinstance(v, (int, float)) else "-"
        print(f"{name:10} {fmt(x['ar_fps'], '6.1f')} {fmt(lat.get('p50'), '7.1f')} {fmt(lat.get('p95'), '7.1f')} "
              f"{fmt(lat.get('max'), '7.1f')} {fmt(100 * x['dropped_ratio'] if x['dropped_ratio'] is not None else None, '7.2f')}% "
              f"{fmt(x['overlay_rms_mm'], '6.2f')}mm {fmt(x['overlay_coarse_rms_mm'], '6.2f')}mm "
              f"{fmt(100 * x['registration_success_ratio'] if x['registration_success_ratio'] is not None else None, '6.0f')}% "
              f"{fmt(x['registration_s'], '6.2f')}")
        stages = live.get("stage_ms", {})
        print("           stages (median ms): " + ", ".join(f"{k} {v['median']:.1f}" for k, v in stages.items()))
        print(f"           process: {h['process']}")
    print("summary:", json.dumps(summary))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2:])
