#!/usr/bin/env bash
# The main job: a simulated landing through the whole distributed pipeline (simulator, vision,
# estimator, controller, recorder and a scripted ground-station console, each its own process
# over DDS, in lockstep), then the flight report and its plots.
set -euo pipefail
usage() {
  cat <<'TXT'
Usage: deploy/run.sh [SCENARIO] [--controller FILE] [--out DIR] [--list] [-- LAUNCH_ARGS...]

Installs what is missing (deploy/bootstrap.sh), builds in ./build (FLOWINDI_BUILD_DIR), then
flies SCENARIO (default static_landing_020: the Bebop 2 lands on flat ground at
theta_z* = -0.2 rad/s) with deploy/launch/flight.pbtxt: the mission, controller, vision and
estimator configs its flight block names. Writes the flight log, the truth log, report.txt,
report.json and the plots to --out (default ./flowindi_out/<scenario>-<UTC time>) and prints
a summary.

  SCENARIO          a name from --list, or the path of a scenario file in any folder (a copy
                    of one with another seed, say); its flight block's bare names are looked
                    up beside it first, then among the project's missions and configs
  --controller F    controller config instead of the scenario's flight.controller
  --out DIR         output folder
  --list            list the scenarios and exit
  -- LAUNCH_ARGS    passed to flowindi_launch (e.g. --profile udp, --set wait_for_setpoint=false;
                    --profile secure flies with DDS Security, keys in ./build/security, made
                    by deploy/security/make-keys when missing)

Exit status: 0 the flight met its goals (the report's checks against
share/flowindi/config/success.pbtxt, deploy/config/ in the source), 1 it did not, 2 bad usage or
a scenario that cannot fly (one line names the file, the field and the reason; nothing started).
TXT
}
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
scenario="static_landing_020"
controller=""
out=""
launch_args=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    -h|--help) usage; exit 0 ;;
    --list)
      for f in "$root"/deploy/config/scenarios/*.pbtxt; do
        printf '  %-24s %s\n' "$(basename "$f" .pbtxt)" \
          "$(sed -n 's/^description: *"\(.*\)"/\1/p' "$f")"
      done
      exit 0 ;;
    --controller) controller="${2:?--controller needs a file}"; shift 2 ;;
    --out) out="${2:?--out needs a folder}"; shift 2 ;;
    --) shift; launch_args=("$@"); break ;;
    -*) echo "deploy/run.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
    *) scenario="$1"; shift ;;
  esac
done
name="$(basename "$scenario" .pbtxt)"
out="${out:-$PWD/flowindi_out/$name-$(date -u +%Y%m%dT%H%M%SZ)}"
if [[ -e "$out/flight.flog" ]]; then
  echo "deploy/run.sh: $out already holds a flight; choose another --out" >&2
  exit 2
fi

source "$root/deploy/common.sh"
flowindi_build
bin="$FLOWINDI_BUILD_DIR/bin"
# The simulator reads and checks the scenario and names the files that fly it: the one rule the
# launcher's flight setup uses too. A scenario that cannot fly ends here, before any process.
setup="$("$bin/flowindi_simulation" --scenario "$scenario" --print-flight-setup)" || {
  status=$?
  [[ $status -eq 2 && "$scenario" != */* && "$scenario" != *.pbtxt ]] &&
    echo "deploy/run.sh: scenarios by name: deploy/run.sh --list" >&2
  exit "$status"
}
setting() { sed -n "s/^$1=//p" <<<"$setup"; }
controller_args=()
[[ -n "$controller" ]] && controller_args=(--set "controller=$controller")
echo "== flying $(setting scenario_file)"
echo "   mission $(setting mission), controller ${controller:-$(setting controller)}"
if [[ "$(setting vision_in_the_loop)" == true ]]; then
  echo "   vision $(setting vision), estimator $(setting estimator)"
else
  echo "   ideal flow: the simulator publishes flow/state, no vision or estimator runs"
fi
echo "   output in $out"
# A secure flight (-- --profile secure) takes its keys from the launch file's security folder,
# build/security by default: made here the first time, never overwritten.
if [[ " ${launch_args[*]} " =~ " --profile secure"(_udp)?" " && ! " ${launch_args[*]} " =~ " --security-dir " ]]; then
  keys="$FLOWINDI_BUILD_DIR/security"
  [[ -d "$keys" ]] || "$root/deploy/security/make-keys" "$keys" >/dev/null
  echo "   secure: DDS Security with the keys of $keys"
fi
status=0
"$bin/flowindi_launch" flight --output "$out" --set "scenario=$scenario" \
  "${controller_args[@]}" "${launch_args[@]}" || status=$?
[[ $status -eq 2 ]] && exit 2  # refused before anything started; the launcher said why

echo
echo "================================ summary ================================"
echo "scenario   $name    controller ${controller:-$(basename "$(setting controller)")}"
if [[ -f "$out/report/report.txt" ]]; then
  sed 's/^/  /' "$out/report/report.txt"
else
  echo "  no report was written (see the output above)"
fi
for f in "$out"/report/*.png; do [[ -e "$f" ]] && echo "plot       $f"; done
echo "log        $out/flight.flog (export: $bin/flowindi_log_export $out/flight.flog --out DIR)"
echo "result     $([[ $status -eq 0 ]] && echo "PASS: the flight met its goals" || echo "FAIL (exit $status)")"
exit "$status"
