#!/bin/bash
# Prints the shared data folder (../shared/data beside the project; see its README): MARVIS_DATA
# when set, else ../shared/data beside this checkout, else, for a clone of a local checkout made
# elsewhere (git clone . /tmp/x), ../shared/data beside the checkout it was cloned from.
# Exits 1 with a message naming where it looked when there is none.
top=$(cd "$(dirname "$0")/.." && pwd)
candidates=()
[[ -n ${MARVIS_DATA:-} ]] && candidates+=("$MARVIS_DATA")
candidates+=("$top/../shared/data")
origin=$(git -C "$top" remote get-url origin 2>/dev/null || true)
[[ -n $origin && -d $origin ]] && candidates+=("$origin/../shared/data")
for d in "${candidates[@]}"; do
  if [[ -d $d/volumes ]]; then (cd "$d" && pwd -P); exit 0; fi
done
echo "data_dir: no shared data folder (with volumes/) in: ${candidates[*]}; set MARVIS_DATA" >&2
exit 1
