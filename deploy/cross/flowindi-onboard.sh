#!/bin/sh
# Starts or stops FlowINDI's onboard set on a vehicle without systemd (the Bebop 2's firmware):
# the role flowindi-onboard.target plays elsewhere. POSIX sh (BusyBox ash on the Bebop).
#   flowindi-onboard.sh start | stop | status
# The hal, and the vision, estimator and controller composed in one vehicle process
# (flowindi_container); FLOWINDI_COMPOSED=0 runs the three as a process each.
# Runs from the bundle folder (deploy/cross/bundle.sh); configs from $FLOWINDI_CONFIG_DIR
# (default <bundle>/config: hal.pbtxt, vision.pbtxt, estimator.pbtxt, controller.pbtxt), logs
# to <bundle>/log/<node>.log. Settings: FLOWINDI_VEHICLE (mav1), FLOWINDI_DOMAIN (0).
set -eu
here=$(cd "$(dirname "$0")" && pwd)
config_dir=${FLOWINDI_CONFIG_DIR:-$here/config}
vehicle=${FLOWINDI_VEHICLE:-mav1}
domain=${FLOWINDI_DOMAIN:-0}
if [ "${FLOWINDI_COMPOSED:-1}" = 0 ]; then
  nodes="hal vision estimator controller"
else
  nodes="hal vehicle"
fi
mkdir -p "$here/log" "$here/run"

start_one() {
  node=$1
  pidfile="$here/run/$node.pid"
  if [ -f "$pidfile" ] && kill -0 "$(cat "$pidfile")" 2>/dev/null; then
    echo "$node already running (pid $(cat "$pidfile"))"
    return 0
  fi
  binary=flowindi_$node
  [ "$node" = vehicle ] && binary=flowindi_container
  if [ ! -x "$here/bin/$binary" ]; then
    echo "$node: $here/bin/$binary is not in this bundle, skipped"
    return 0
  fi
  if [ "$node" = vehicle ]; then
    set -- --name vehicle --component "vision=$config_dir/vision.pbtxt" \
      --component "estimator=$config_dir/estimator.pbtxt" \
      --component "controller=$config_dir/controller.pbtxt"
  else
    set -- --config "$config_dir/$node.pbtxt"
  fi
  "$here/bin/$binary" "$@" --vehicle "$vehicle" --domain "$domain" --log-format json \
    >>"$here/log/$node.log" 2>&1 &
  echo $! >"$pidfile"
  echo "$node started (pid $!)"
}

stop_one() {
  node=$1
  pidfile="$here/run/$node.pid"
  [ -f "$pidfile" ] || return 0
  pid=$(cat "$pidfile")
  if kill -0 "$pid" 2>/dev/null; then
    kill -TERM "$pid"
    i=0
    while kill -0 "$pid" 2>/dev/null && [ $i -lt 50 ]; do sleep 0.1; i=$((i + 1)); done
    kill -0 "$pid" 2>/dev/null && kill -KILL "$pid"
    echo "$node stopped"
  fi
  rm -f "$pidfile"
}

case "${1:-}" in
  start) for n in $nodes; do start_one "$n"; done ;;
  # The controller first, the hal last: the hal releases the autopilot when it stops.
  # Whichever form runs: a set started apart is stopped after a switch of FLOWINDI_COMPOSED.
  stop) for n in vehicle controller estimator vision hal; do stop_one "$n"; done ;;
  status)
    for n in $nodes; do
      if [ -f "$here/run/$n.pid" ] && kill -0 "$(cat "$here/run/$n.pid")" 2>/dev/null; then
        echo "$n running (pid $(cat "$here/run/$n.pid"))"
      else
        echo "$n stopped"
      fi
    done ;;
  -h|--help) sed -n '2,10p' "$0" ;;
  *) echo "usage: $0 start|stop|status" >&2; exit 2 ;;
esac
