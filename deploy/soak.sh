#!/usr/bin/env bash
# The soak (issue 19): N consecutive lockstep landings through the distributed pipeline
# (flowindi_launch flight: simulator, vision, estimator, controller, recorder, console, each its
# own process over DDS). While each flight runs, every process of it is sampled twice a second
# (RSS, open descriptors, threads); after it, what is left (processes, Fast DDS shared memory)
# is counted. Long: not part of CI.
set -euo pipefail
usage() {
  cat <<'TXT'
Usage: deploy/soak.sh [--landings N] [--scenario NAME] [--out DIR]

  --landings N     consecutive landings (default 200)
  --scenario NAME  scenario flown every time (default static_landing_020)
  --out DIR        where the flights and soak.csv go (default ./flowindi_out/soak-<time>)
Writes DIR/soak.csv (one row per landing and process: peak RSS [kB], peak descriptors, peak
threads) and DIR/summary.txt (per process the first and last landings' peaks, leftovers);
exit 1 if a landing failed or anything was left behind.
TXT
}
landings=200
scenario=static_landing_020
out=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    -h|--help) usage; exit 0 ;;
    --landings) landings="${2:?}"; shift 2 ;;
    --scenario) scenario="${2:?}"; shift 2 ;;
    --out) out="${2:?}"; shift 2 ;;
    *) echo "soak.sh: unknown option '$1'" >&2; usage >&2; exit 2 ;;
  esac
done
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bin="${FLOWINDI_BUILD_DIR:-$root/build}/bin"
out="${out:-$root/flowindi_out/soak-$(date -u +%Y%m%dT%H%M%S)}"
mkdir -p "$out"
csv="$out/soak.csv"
echo "landing,process,peak_rss_kB,peak_fds,peak_threads,status" > "$csv"
shm_before=$(ls /dev/shm | grep -c '^fastrtps_' || true)
failed=0
left_total=0
for ((i = 1; i <= landings; ++i)); do
  vehicle="soak$$_$i"
  samples="$out/samples_$i.txt"
  : > "$samples"
  "$bin/flowindi_launch" flight --output "$out/flight_$i" --set "scenario=$scenario" \
    --vehicle "$vehicle" > "$out/flight_$i.log" 2>&1 &
  launcher=$!
  while kill -0 "$launcher" 2>/dev/null; do
    for pid in $(pgrep -f -- "$vehicle" || true); do
      [[ -r /proc/$pid/status ]] || continue
      name=$(tr '\0' ' ' < "/proc/$pid/cmdline" 2>/dev/null | awk '{n = $1; sub(".*/", "", n); print n}')
      rss=$(awk '/^VmRSS/ {print $2}' "/proc/$pid/status" 2>/dev/null || echo 0)
      threads=$(awk '/^Threads/ {print $2}' "/proc/$pid/status" 2>/dev/null || echo 0)
      fds=$(ls "/proc/$pid/fd" 2>/dev/null | wc -l)
      echo "$name ${rss:-0} $fds ${threads:-0}" >> "$samples"
    done
    sleep 0.5
  done
  status=0
  wait "$launcher" || status=$?
  [[ $status -eq 0 ]] || failed=1
  left=$(pgrep -f -- "$vehicle" | wc -l || true)
  left_total=$((left_total + left))
  awk -v i="$i" -v s="$status" '
    { if ($2 > r[$1]) r[$1] = $2; if ($3 > f[$1]) f[$1] = $3; if ($4 > t[$1]) t[$1] = $4 }
    END { for (p in r) printf "%d,%s,%d,%d,%d,%d\n", i, p, r[p], f[p], t[p], s }' \
    "$samples" >> "$csv"
  rm -f "$samples"
  echo "landing $i/$landings: exit $status, processes left $left"
done
shm_after=$(ls /dev/shm | grep -c '^fastrtps_' || true)
{
  echo "landings $landings of $scenario, failed runs: $(awk -F, 'NR > 1 && $6 != 0 {print $1}' "$csv" | sort -u | wc -l)"
  echo "processes left after the runs: $left_total; Fast DDS shm files before $shm_before, after $shm_after"
  echo "process            first: rss_kB fds threads   last: rss_kB fds threads   max rss_kB"
  awk -F, 'NR > 1 {
      if (!($2 in first)) first[$2] = $3 " " $4 " " $5
      last[$2] = $3 " " $4 " " $5
      if ($3 > max[$2]) max[$2] = $3 }
    END { for (p in first) printf "%-18s %-28s %-28s %d\n", p, first[p], last[p], max[p] }' "$csv"
} | tee "$out/summary.txt"
[[ $failed -eq 0 && $left_total -eq 0 ]]
