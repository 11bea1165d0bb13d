#!/bin/bash
# Filters catkin_make / roslaunch output down to progress, warnings and errors, so that a
# user sees what matters; the full output goes to build/logs/.
mode=${1:---build}
top=$(cd "$(dirname "$0")/.." && pwd)
mkdir -p "$top/build/logs"
log="$top/build/logs/${mode#--}.log"
: > "$log"
while IFS= read -r line; do
  printf '%s\n' "$line" >> "$log"
  case "$mode" in
    --build) [[ $line =~ (error|Error|warning:|Invoking|\[100%\]\ Built\ target\ (generate_recording|marvis_)) ]] && printf '%s\n' "$line" ;;
    --tests) [[ $line =~ (\[\ *(FAILED|PASSED)\ *\]|Failure|error:|Error|FAILURE|\[ROSTEST\]|SUMMARY|\*\ RESULT) ]] && printf '%s\n' "$line" ;;
    # The replay ending shuts the launch down on purpose: say so instead of the red banner.
    *) [[ $line =~ (REQUIRED\ process|process\ has\ finished\ cleanly|log\ file:|Initiating\ shutdown|^.\[0m$|^=+) ]] && continue
       [[ $line =~ killing\ on\ exit ]] && continue
       printf '%s\n' "$line" ;;
  esac
done
exit 0
