#!/bin/bash
# The chain split over two "hosts" (issue 16, item 5): two network namespaces joined by a link
# with 5 ms of delay each way and 1 % loss. Host A (10.203.0.1) runs the master, the sensor
# (ArBench replaying headsq's scan then live at 30 Hz), segmentation, tracking, registration and
# lighting; host B (10.203.0.2) runs rendering and compositing. Images, depth, tf and SH cross
# the link as TCPROS; the augmented images come back to ArBench on A, which scores rate and
# latency. The same bench runs first on one host (loopback, no delay) for comparison.
#
# The link is a veth pair with tc netem where the kernel has netem, else two TAP devices joined
# by tools/netem_tap.py (user space, the same delay and loss per frame). Needs root (ip netns).
# Usage: tools/two_hosts.sh OUT.json   (make bench-two-hosts; bags/headsq_{scan,live}.bag exist)
set -euo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-$top/build/bench/reliability.json}
work=$top/build/bench/two_hosts
logs=$top/build/logs
delay_ms=${DELAY_MS:-5}
loss_pct=${LOSS_PCT:-1}
mtu=${LINK_MTU:-64000}
A=marvis_host_a B=marvis_host_b IPA=10.203.0.1 IPB=10.203.0.2
mkdir -p "$work" "$logs"
set +u
source "$top/tools/ros_env.sh"
set -u
unset ROS_HOSTNAME ROS_IP  # each host's address is given below; ROS_HOSTNAME would override it
data=$("$top/tools/data_dir.sh")
bags="$top/bags/headsq_scan.bag $top/bags/headsq_live.bag"
for b in $bags; do [ -f "$b" ] || { echo "two_hosts: $b is missing (make bench-ar generates it)" >&2; exit 1; }; done
bench_args=(head:=headsq data:="$data" bags:="$bags" registration_study:=false
  volume:="$data/volumes/headsq_64x64x93_u16le.mhd" value_offset:=-1000 superior:=-z)

pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  sleep 1
  for p in "${pids[@]}"; do kill -9 "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true  # reaped quietly
  ip netns del $A 2>/dev/null || true
  ip netns del $B 2>/dev/null || true
}
trap cleanup EXIT

# 1. One host, for comparison (loopback).
echo "two_hosts: the chain on one host (log: build/logs/two_hosts_one.log)"
rm -rf "$work/one"
ROS_IP=127.0.0.1 ROS_MASTER_URI=http://127.0.0.1:11311 timeout 600 roslaunch --skip-log-check marvis_bringup \
  bench_ar.launch "${bench_args[@]}" out:="$work/one.json" work:="$work/one" > "$logs/two_hosts_one.log" 2>&1 || true

# 2. Two hosts.
ip netns del $A 2>/dev/null || true
ip netns del $B 2>/dev/null || true
ip netns add $A
ip netns add $B
link=""
if ip link add va type veth peer name vb 2>/dev/null; then
  ip link set va netns $A
  ip link set vb netns $B
  if ip -n $A tc qdisc add dev va root netem delay ${delay_ms}ms loss ${loss_pct}% 2>/dev/null &&
    ip -n $B tc qdisc add dev vb root netem delay ${delay_ms}ms loss ${loss_pct}% 2>/dev/null; then
    link="veth + tc netem"
    devA=va devB=vb
  else
    ip -n $A link del va 2>/dev/null || true
  fi
fi
if [ -z "$link" ]; then
  python3 "$top/tools/netem_tap.py" --a tapa --b tapb --delay-ms "$delay_ms" --loss "$(python3 -c "print($loss_pct / 100)")" \
    --seconds 900 --stats "$work/link.json" > "$logs/two_hosts_link.log" 2>&1 &
  pids+=($!)
  for _ in $(seq 50); do ip link show tapb > /dev/null 2>&1 && break; sleep 0.1; done
  ip link set tapa netns $A
  ip link set tapb netns $B
  link="TAP pair + tools/netem_tap.py (this kernel has no netem)"
  devA=tapa devB=tapb
fi
ip -n $A addr add $IPA/24 dev $devA
ip -n $B addr add $IPB/24 dev $devB
ip -n $A link set $devA mtu "$mtu" up
ip -n $B link set $devB mtu "$mtu" up
ip -n $A link set lo up
ip -n $B link set lo up
echo "two_hosts: $A ($IPA) and $B ($IPB) joined by $link: ${delay_ms} ms each way, ${loss_pct} % loss, MTU $mtu"

export ROS_MASTER_URI=http://$IPA:11311
ip netns exec $A env ROS_IP=$IPA roscore -p 11311 > "$logs/two_hosts_master.log" 2>&1 &
pids+=($!)
for _ in $(seq 100); do ip netns exec $A env ROS_IP=$IPA rosparam list > /dev/null 2>&1 && break; sleep 0.2; done
rx0=$(ip netns exec $B cat /sys/class/net/$devB/statistics/rx_bytes)
tx0=$(ip netns exec $B cat /sys/class/net/$devB/statistics/tx_bytes)
t0=$(date +%s.%N)
echo "two_hosts: host B: rendering and compositing (log: build/logs/two_hosts_b.log)"
ip netns exec $B env ROS_IP=$IPB roslaunch --skip-log-check marvis_bringup bench_ar.launch "${bench_args[@]}" \
  tracking_side:=false manager:=marvis_display_manager out:=/dev/null work:="$work/b" > "$logs/two_hosts_b.log" 2>&1 &
pids+=($!)
sleep 8  # the renderer loads the volume
echo "two_hosts: host A: master, sensor, tracking (log: build/logs/two_hosts_a.log)"
rm -rf "$work/a"
ip netns exec $A env ROS_IP=$IPA timeout 600 roslaunch --skip-log-check marvis_bringup bench_ar.launch \
  "${bench_args[@]}" display_side:=false out:="$work/two.json" work:="$work/a" > "$logs/two_hosts_a.log" 2>&1 || true
t1=$(date +%s.%N)
rx1=$(ip netns exec $B cat /sys/class/net/$devB/statistics/rx_bytes)
tx1=$(ip netns exec $B cat /sys/class/net/$devB/statistics/tx_bytes)

python3 - "$out" "$work" "$link" "$delay_ms" "$loss_pct" "$mtu" "$rx0" "$rx1" "$tx0" "$tx1" "$t0" "$t1" <<'EOF'
import json, os, sys
out, work, link, delay, loss, mtu = sys.argv[1:7]
rx0, rx1, tx0, tx1, t0, t1 = map(float, sys.argv[7:13])
def summary(name):
    try:
        return json.load(open(os.path.join(work, name)))["summary"]
    except (OSError, ValueError, KeyError):
        return {}
one, two = summary("one.json"), summary("two.json")
seconds = t1 - t0
row = {"link": link, "delay_ms_each_way": float(delay), "loss_pct": float(loss), "mtu": int(mtu),
       "split": "host A: master, sensor (ArBench), segmentation, tracking, registration, lighting; "
                "host B: rendering, compositing",
       "two_hosts": {k: two.get(k) for k in ("ar_fps", "latency_ms_p95", "dropped_ratio", "overlay_rms_mm")},
       "one_host": {k: one.get(k) for k in ("ar_fps", "latency_ms_p95", "dropped_ratio", "overlay_rms_mm")},
       "bandwidth_mb_s": {"a_to_b": round((rx1 - rx0) / seconds / 1e6, 1), "b_to_a": round((tx1 - tx0) / seconds / 1e6, 1),
                          "over_s": round(seconds, 1)},
       "how": "tools/two_hosts.sh: ArBench's live phase on each; bandwidth over the whole two-host run "
              "(scan, live and the wait for B), from host B's interface counters"}
report = json.load(open(out)) if os.path.exists(out) else {}
report["two_hosts"] = row
report.setdefault("summary", {})["two_hosts_fps"] = two.get("ar_fps")
os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
with open(out, "w") as f:
    json.dump(report, f, indent=2, sort_keys=True)
    f.write("\n")
print("two_hosts: %s augmented images/s, latency p95 %s ms (one host: %s/s, %s ms); A->B %.1f MB/s, B->A %.1f MB/s"
      % (two.get("ar_fps"), two.get("latency_ms_p95"), one.get("ar_fps"), one.get("latency_ms_p95"),
         row["bandwidth_mb_s"]["a_to_b"], row["bandwidth_mb_s"]["b_to_a"]))
EOF
