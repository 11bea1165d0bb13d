#!/usr/bin/env python3
"""A network link with delay and loss between two TAP devices, in user space.

tools/two_hosts.sh joins two network namespaces with it. Linux's netem qdisc on a veth pair
would do this in the kernel, but some kernels (this machine's: CONFIG_NET_SCH_NETEM unset)
lack it. The forwarder creates both devices, the caller moves one into each namespace, and
every Ethernet frame read from one is written to the other after --delay-ms, unless it is lost
(--loss, independently per frame, as netem's loss). With a large MTU a frame carries what a
veth pair carries as one GSO packet, to which netem applies its loss as one packet too.

Runs until SIGTERM or --seconds, then writes the frames and bytes carried each way, and those
lost, to --stats (JSON)."""
import argparse
import fcntl
import heapq
import json
import os
import random
import select
import signal
import struct
import time

TUNSETIFF = 0x400454CA
IFF_TAP, IFF_NO_PI = 0x0002, 0x1000


def open_tap(name):
    fd = os.open("/dev/net/tun", os.O_RDWR | os.O_NONBLOCK)
    fcntl.ioctl(fd, TUNSETIFF, struct.pack("16sH", name.encode(), IFF_TAP | IFF_NO_PI))
    return fd


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--a", required=True, help="name of the first TAP device")
    ap.add_argument("--b", required=True, help="name of the second TAP device")
    ap.add_argument("--delay-ms", type=float, default=5.0, help="one-way delay")
    ap.add_argument("--loss", type=float, default=0.01, help="probability that a frame is lost")
    ap.add_argument("--seconds", type=float, default=3600.0, help="stop after this long (bounded)")
    ap.add_argument("--stats", help="JSON file for the counts, written at the end")
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()

    fds = {a.a: open_tap(a.a), a.b: open_tap(a.b)}
    other = {fds[a.a]: (fds[a.b], "%s->%s" % (a.a, a.b)), fds[a.b]: (fds[a.a], "%s->%s" % (a.b, a.a))}
    counts = {d: {"frames": 0, "bytes": 0, "lost": 0, "write_failed": 0} for _, d in other.values()}
    rng = random.Random(a.seed)
    delay = a.delay_ms / 1000.0
    due = []  # (when, order, destination fd, direction, frame)
    order = 0
    stop = [False]
    signal.signal(signal.SIGTERM, lambda *_: stop.__setitem__(0, True))
    signal.signal(signal.SIGINT, lambda *_: stop.__setitem__(0, True))
    start = time.monotonic()
    print("netem_tap: %s <-> %s, %.1f ms each way, %.2f %% loss" % (a.a, a.b, a.delay_ms, 100 * a.loss), flush=True)
    while not stop[0] and time.monotonic() - start < a.seconds:
        timeout = max(0.0, due[0][0] - time.monotonic()) if due else 0.1
        try:
            ready, _, _ = select.select(list(other), [], [], timeout)
        except InterruptedError:
            continue
        now = time.monotonic()
        for fd in ready:
            dst, direction = other[fd]
            while True:
                try:
                    frame = os.read(fd, 65536 + 64)
                except BlockingIOError:
                    break
                except OSError:  # the device is down (being moved or configured)
                    break
                c = counts[direction]
                if rng.random() < a.loss:
                    c["lost"] += 1
                    continue
                order += 1
                heapq.heappush(due, (now + delay, order, dst, direction, frame))
        now = time.monotonic()
        while due and due[0][0] <= now:
            _, _, dst, direction, frame = heapq.heappop(due)
            c = counts[direction]
            try:
                os.write(dst, frame)
                c["frames"] += 1
                c["bytes"] += len(frame)
            except OSError:
                c["write_failed"] += 1
    seconds = time.monotonic() - start
    if a.stats:
        with open(a.stats, "w") as f:
            json.dump({"seconds": round(seconds, 2), "delay_ms": a.delay_ms, "loss": a.loss, "directions": counts},
                      f, indent=2, sort_keys=True)
            f.write("\n")
    print("netem_tap: done after %.1f s: %s" % (seconds, counts), flush=True)


if __name__ == "__main__":
    main()
