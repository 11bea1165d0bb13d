#!/usr/bin/env python3
"""Puts make fuzz's figures into build/bench/reliability.json (issue 16), keeping what other
reliability checks wrote there: per target, the executions, their rate and the crash inputs
found (build/fuzz/crashes/<target>/); the summary's fuzz_targets, fuzz_execs_min and
fuzz_crashes_open (crash, hang, out-of-memory and leak inputs that are still in the crashes
folder, i.e. not yet fixed and moved into the target's regression corpus)."""
import argparse
import json
import os
import re
import sys


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--out', required=True)
    ap.add_argument('--logs', required=True, help='build/fuzz: <target>.log and crashes/<target>/')
    ap.add_argument('--seconds', type=float, required=True)
    ap.add_argument('targets', nargs='+')
    a = ap.parse_args()

    report = {}
    if os.path.exists(a.out):
        with open(a.out) as f:
            report = json.load(f)
    rows = {}
    for t in a.targets:
        log = os.path.join(a.logs, t + '.log')
        text = open(log, errors='replace').read() if os.path.exists(log) else ''
        execs = [int(x) for x in re.findall(r'stat::number_of_executed_units:\s*(\d+)', text)]
        rss = [int(x) for x in re.findall(r'stat::peak_rss_mb:\s*(\d+)', text)]
        # libFuzzer's own rate: a target that stopped at a crash ran less than the time given.
        rate = [int(x) for x in re.findall(r'stat::average_exec_per_sec:\s*(\d+)', text)]
        crash_dir = os.path.join(a.logs, 'crashes', t)
        crashes = sorted(os.listdir(crash_dir)) if os.path.isdir(crash_dir) else []
        rows[t] = {
            'executions': execs[-1] if execs else 0,
            'seconds_given': a.seconds,
            'executions_per_s': rate[-1] if rate else 0,
            'peak_rss_mb': rss[-1] if rss else None,
            'crash_inputs': crashes,
        }
    fuzz = report.setdefault('fuzz', {})
    fuzz.setdefault('targets', {}).update(rows)
    fuzz['how'] = ('tools/fuzz.sh (make fuzz): clang-16 libFuzzer with ASan + UBSan, each target for a '
                   'fixed time on a corpus seeded from its committed inputs and the shared data')
    every = fuzz['targets']
    summary = report.setdefault('summary', {})
    summary['fuzz_targets'] = len(every)
    summary['fuzz_execs_min'] = min(r['executions'] for r in every.values())
    summary['fuzz_crashes_open'] = sum(len(r['crash_inputs']) for r in every.values())
    os.makedirs(os.path.dirname(a.out) or '.', exist_ok=True)
    with open(a.out, 'w') as f:
        json.dump(report, f, indent=2, sort_keys=True)
        f.write('\n')
    least = min(every, key=lambda t: every[t]['executions'])
    print('fuzz: %d targets, the least run %s with %d executions, %d crash inputs open (%s)' %
          (len(every), least, every[least]['executions'], summary['fuzz_crashes_open'], a.out))
    return 0


if __name__ == '__main__':
    sys.exit(main())
