#!/bin/bash
# Installs the Debian packages listed in tools/debian-packages.txt that are missing.
# Does nothing (and needs no network) when all are present.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
wanted=$(grep -v '^#' "$here/debian-packages.txt" | tr -s ' \n' '\n' | sed '/^$/d' | sort -u)
missing=()
for pkg in $wanted; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing+=("$pkg")
done
# ROS's roslaunch always addresses this machine as 'localhost' (roslaunch/core.py); a minimal
# root or container without /etc/hosts cannot resolve it and every launch fails.
if ! getent hosts localhost >/dev/null 2>&1; then
  echo "install_deps: 'localhost' does not resolve; adding '127.0.0.1 localhost' to /etc/hosts (roslaunch needs it)"
  if [ "$(id -u)" -eq 0 ]; then echo "127.0.0.1 localhost" >> /etc/hosts
  else echo "127.0.0.1 localhost" | sudo tee -a /etc/hosts >/dev/null; fi
fi
# Every program the project runs must be on PATH once its package is in (tools/required-programs.txt).
check_programs() {
  local absent=()
  while read -r program package _; do
    [[ -z $program || $program == \#* ]] && continue
    PATH=/usr/bin:/bin:/usr/sbin:/sbin:$PATH command -v "$program" >/dev/null 2>&1 || absent+=("$program (Debian package $package)")
  done < "$here/required-programs.txt"
  if ((${#absent[@]} > 0)); then
    printf 'install_deps: programs the project runs are missing: %s\n' "${absent[*]}" >&2
    exit 1
  fi
}
if ((${#missing[@]} == 0)); then
  check_programs
  echo "install_deps: all $(echo "$wanted" | wc -l) Debian packages present"
  exit 0
fi
echo "install_deps: installing ${#missing[@]} missing Debian packages: ${missing[*]}"
sudo=""
[ "$(id -u)" -eq 0 ] || sudo="sudo"
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -q
$sudo apt-get install -y -q --no-install-recommends "${missing[@]}"
check_programs
