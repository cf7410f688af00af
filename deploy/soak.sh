#!/usr/bin/env bash
# The soak (issue 19): N consecutive lockstep landings through the distributed pipeline
# (flowindi_launch flight: simulator, vision, estimator, controller, recorder, console, each its
# own process over DDS). While each flight runs, every process of it is sampled twice a second
# (RSS, open descriptors, threads, the Fast DDS shared-memory files it maps or holds open);
# after it, what is left is counted: processes of the flight, and shared-memory files the flight
# used that still exist with no live process using them. Long: not part of CI.
set -euo pipefail
usage() {
  cat <<'TXT'
Usage: deploy/soak.sh [--landings N] [--scenario NAME] [--domain ID] [--out DIR]

  --landings N     consecutive landings (default 200)
  --scenario NAME  scenario flown every time (default static_landing_020)
  --domain ID      DDS domain of the flights (default 0)
  --out DIR        where the flights and soak.csv go (default ./flowindi_out/soak-<time>)
Writes DIR/soak.csv (one row per landing and process: peak RSS [kB], peak descriptors, peak
threads, the launcher's exit status, wall time [s]), DIR/leftovers.csv (per landing: processes
and shared-memory files left) and DIR/summary.txt (per process the mean peaks of the first and
the last ten landings, and the largest); exit 1 if a landing failed or anything was left behind.
The binaries are those of ${FLOWINDI_BUILD_DIR:-./build}/bin.
TXT
}
landings=200
scenario=static_landing_020
domain=0
out=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    -h|--help) usage; exit 0 ;;
    --landings) landings="${2:?}"; shift 2 ;;
    --scenario) scenario="${2:?}"; shift 2 ;;
    --domain) domain="${2:?}"; shift 2 ;;
    --out) out="${2:?}"; shift 2 ;;
    *) echo "soak.sh: unknown option '$1'" >&2; usage >&2; exit 2 ;;
  esac
done
if ! [[ "$landings" =~ ^[1-9][0-9]*$ ]]; then
  echo "soak.sh: --landings takes a positive number, got '$landings'" >&2; exit 2
fi
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bin="${FLOWINDI_BUILD_DIR:-$root/build}/bin"
[[ -x "$bin/flowindi_launch" ]] || { echo "soak.sh: no $bin/flowindi_launch; build first" >&2; exit 2; }
out="${out:-$root/flowindi_out/soak-$(date -u +%Y%m%dT%H%M%S)}"
mkdir -p "$out"
csv="$out/soak.csv"
leftovers="$out/leftovers.csv"
echo "landing,process,peak_rss_kB,peak_fds,peak_threads,status,wall_s" > "$csv"
echo "landing,processes_left,shm_files_left" > "$leftovers"

# The Fast DDS shared-memory files (/dev/shm/fastrtps_*) that process $1 maps or holds open.
shm_files_of() {
  { grep -o '/dev/shm/fastrtps_[^ ]*' "/proc/$1/maps" 2>/dev/null || true
    ls -l "/proc/$1/fd" 2>/dev/null | grep -o '/dev/shm/fastrtps_[^ ]*' || true; } |
    sed 's|^/dev/shm/||; s| (deleted)$||'
}
# Every shared-memory file some live process uses, of anyone's.
shm_files_in_use() {
  local p
  for p in /proc/[0-9]*; do shm_files_of "${p#/proc/}"; done | sort -u
}

# SIGINT or SIGTERM: the landing in flight is finished, then the summary covers those flown.
stop=0
trap 'stop=1' INT TERM
failed=0
left_total=0
shm_left_total=0
width=${#landings}
for ((i = 1; i <= landings && stop == 0; ++i)); do
  # Same width for every landing: no vehicle name is a prefix of another's.
  vehicle=$(printf "soak%d_%0${width}d" $$ "$i")
  samples="$out/samples_$i.txt"
  seen="$out/shm_seen_$i.txt"
  : > "$samples"
  : > "$seen"
  started=$(date +%s.%N)
  "$bin/flowindi_launch" flight --output "$out/flight_$i" --set "scenario=$scenario" \
    --vehicle "$vehicle" --domain "$domain" > "$out/flight_$i.log" 2>&1 &
  launcher=$!
  while kill -0 "$launcher" 2>/dev/null; do
    for pid in $(pgrep -f -- "--vehicle $vehicle" || true); do
      [[ -r /proc/$pid/status ]] || continue
      # A process of the flight may end between two reads: each read may come back empty.
      name=$( (tr '\0' ' ' < "/proc/$pid/cmdline") 2>/dev/null | awk '{n = $1; sub(".*/", "", n); print n}' || true)
      rss=$(awk '/^VmRSS/ {print $2}' "/proc/$pid/status" 2>/dev/null || echo 0)
      threads=$(awk '/^Threads/ {print $2}' "/proc/$pid/status" 2>/dev/null || echo 0)
      fds=$(ls "/proc/$pid/fd" 2>/dev/null | wc -l || true)
      [[ -n "$name" ]] && echo "$name ${rss:-0} $fds ${threads:-0}" >> "$samples"
      shm_files_of "$pid" >> "$seen"
    done
    sleep 0.5
  done
  status=0
  until wait "$launcher"; do
    status=$?
    kill -0 "$launcher" 2>/dev/null || break  # a signal ended wait, not the launcher
  done
  wall=$(awk -v a="$started" -v b="$(date +%s.%N)" 'BEGIN {printf "%.1f", b - a}')
  [[ $status -eq 0 ]] || failed=1
  left=$(pgrep -f -- "--vehicle $vehicle" | wc -l || true)
  left_total=$((left_total + left))
  # Left behind: files this flight used that still exist and that no process uses any more.
  in_use=$(shm_files_in_use)
  shm_left=0
  for f in $(sort -u "$seen"); do
    [[ -e "/dev/shm/$f" ]] || continue
    grep -qxF -- "$f" <<< "$in_use" || { shm_left=$((shm_left + 1)); echo "landing $i left /dev/shm/$f"; }
  done
  shm_left_total=$((shm_left_total + shm_left))
  echo "$i,$left,$shm_left" >> "$leftovers"
  awk -v i="$i" -v s="$status" -v w="$wall" '
    { if ($2 > r[$1]) r[$1] = $2; if ($3 > f[$1]) f[$1] = $3; if ($4 > t[$1]) t[$1] = $4 }
    END { for (p in r) printf "%d,%s,%d,%d,%d,%d,%s\n", i, p, r[p], f[p], t[p], s, w }' \
    "$samples" >> "$csv"
  rm -f "$samples" "$seen"
  echo "landing $i/$landings: exit $status in ${wall} s, processes left $left, shm files left $shm_left"
done
flown=$((i - 1))
{
  echo "landings $flown of $landings asked, $scenario, failed runs: $(awk -F, 'NR > 1 && $6 != 0 {print $1}' "$csv" | sort -u | wc -l)"
  echo "wall time per landing [s]: $(awk -F, 'NR > 1 && !seen[$1]++ {s += $7; n++; if ($7 > m) m = $7}
    END {printf "mean %.1f, max %.1f", s / n, m}' "$csv")"
  echo "processes left after the landings: $left_total; Fast DDS shm files left: $shm_left_total"
  echo "per process, mean of the per-landing peaks over the first and the last 10 landings:"
  printf "%-20s %8s %8s %6s %6s %6s %6s %10s\n" process rss_first rss_last fds_f fds_l thr_f thr_l rss_max
  awk -F, -v n="$flown" 'NR > 1 {
      k = ($1 <= 10) ? "f" : ""; if ($1 > n - 10) k = k "l"
      if (k ~ /f/) { rf[$2] += $3; ff[$2] += $4; tf[$2] += $5; cf[$2]++ }
      if (k ~ /l/) { rl[$2] += $3; fl[$2] += $4; tl[$2] += $5; cl[$2]++ }
      if ($3 > m[$2]) m[$2] = $3 }
    END { for (p in m) if (cf[p] && cl[p])
      printf "%-20s %8d %8d %6.1f %6.1f %6.1f %6.1f %10d\n", p, rf[p] / cf[p], rl[p] / cl[p],
        ff[p] / cf[p], fl[p] / cl[p], tf[p] / cf[p], tl[p] / cl[p], m[p] }' "$csv" | sort
} | tee "$out/summary.txt"
[[ $failed -eq 0 && $left_total -eq 0 && $shm_left_total -eq 0 ]]
