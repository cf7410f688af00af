#!/usr/bin/env bash
# The onboard systemd units (deploy/systemd, staged and installed in share/flowindi/systemd) as
# deploy/systemd/README.md installs them, with the install paths pointed at this build:
#   1. systemd-analyze verify finds nothing to say about the services and the target;
#   2. under a systemd user manager, `start flowindi-onboard.target` starts the hal and the
#      vehicle process (the vision, the estimator and the controller composed in one
#      flowindi_container, the onboard default), which stay up, and `stop` stops both by SIGTERM
#      within the units' TimeoutStopSec, each exiting 0 (systemd never had to kill one).
# This machine's PID 1 is not systemd, and a user manager refuses to start where the system was
# not booted with systemd (/run/systemd/system missing); as root the test gives it that folder,
# and the inaccessible nodes PID 1 would have made, in a mount namespace of its own (unshare -m),
# which leaves the machine as it is. Without root that cannot be done: step 2 is skipped
# (exit 77), step 1 still runs.
# Environment (set by ctest): FLOWINDI_BIN_DIR, FLOWINDI_SOURCE_DIR; works in the current folder.
set -euo pipefail
fail() { echo "FAIL: $*" >&2; exit 1; }
bin="${FLOWINDI_BIN_DIR:?}"
src="${FLOWINDI_SOURCE_DIR:?}"
# The units as the build stages and installs them (share/flowindi/systemd, also in the bundle).
units_src="$bin/../share/flowindi/systemd"
[[ -f "$units_src/flowindi-onboard.target" ]] || fail "no systemd units staged in $units_src"
services=(hal vehicle)  # what the target starts
vehicle="systemd_$$"
domain=$((100 + $$ % 100))

# Not under /tmp: the units have PrivateTmp=true, so a config there is not where they look.
work="$(mktemp -d "$PWD/flowindi_systemd_XXXXXX")"
cleanup() { rm -rf "$work"; }
trap cleanup EXIT

# The files deploy/systemd/README.md installs, with /opt/flowindi/bin and /etc/flowindi here.
etc="$work/etc/flowindi"
units="$work/units"
mkdir -p "$etc" "$units"
sed -e "s|^FLOWINDI_CONFIG_DIR=.*|FLOWINDI_CONFIG_DIR=$etc|" -e "s|^FLOWINDI_VEHICLE=.*|FLOWINDI_VEHICLE=$vehicle|" \
  -e "s|^FLOWINDI_DOMAIN=.*|FLOWINDI_DOMAIN=$domain|" "$units_src/onboard.env" >"$etc/onboard.env"
cp "$src/deploy/config/vision.pbtxt" "$src/deploy/config/estimator.pbtxt" "$etc/"
cp "$src/deploy/config/controller_bebop.pbtxt" "$etc/controller.pbtxt"
# No camera and no Paparazzi here: the hal runs its link and failsafe without either.
cat >"$etc/hal.pbtxt" <<EOF
camera { source: "none" }
autopilot { type: "paparazzi" paparazzi { autopilot_address: "127.0.0.1" autopilot_port: 9
            listen_address: "127.0.0.1" listen_port: 0 } }
EOF
for f in "$units_src"/flowindi-*.service "$units_src"/flowindi-onboard.target; do
  sed -e "s|/opt/flowindi/bin|$bin|g" -e "s|/etc/flowindi/onboard.env|$etc/onboard.env|" \
    "$f" >"$units/$(basename "$f")"
done

echo "== systemd-analyze verify"
verify_out="$(cd "$units" && systemd-analyze verify ./*.service ./*.target 2>&1)" ||
  fail "systemd-analyze verify failed: $verify_out"
[[ -z "$verify_out" ]] || fail "systemd-analyze verify has something to say: $verify_out"
echo "   no finding for $(ls "$units"/*.service | wc -l) services and the target"

if [[ $(id -u) -ne 0 ]] || ! command -v unshare >/dev/null; then
  echo "SKIP: the user-manager run needs root for its mount namespace (see the header)"
  exit 77
fi

# A user manager runs its units as its own user: User=, Group= and SupplementaryGroups= (the
# system units' flowindi user and video group) have no place there. Everything else as shipped.
user_units="$work/config/systemd/user"
mkdir -p "$user_units" "$work/exits"
for f in "$units"/*; do
  sed -e '/^User=/d' -e '/^Group=/d' -e '/^SupplementaryGroups=/d' "$f" >"$user_units/$(basename "$f")"
done
# How each main process ended, as systemd tells ExecStopPost= (a stopped unit's own record is
# gone once the manager unloads it): a drop-in, the shipped unit left as it is.
for s in hal vehicle vision estimator controller; do
  mkdir -p "$user_units/flowindi-$s.service.d"
  cat >"$user_units/flowindi-$s.service.d/test-exit.conf" <<DROPIN
[Service]
ReadWritePaths=$work/exits
ExecStopPost=/bin/sh -c 'echo "\$\${SERVICE_RESULT} \$\${EXIT_CODE} \$\${EXIT_STATUS}" > $work/exits/%n; date +%%s%%N > $work/exits/%n.at'
DROPIN
done

cat >"$work/run.sh" <<'EOF'
set -euo pipefail
mount -t tmpfs tmpfs /run/systemd
mkdir -p /run/systemd/system /run/systemd/inaccessible
# What PID 1 makes at boot for ProtectHome= and the like: the nodes hidden paths are mounted from.
( cd /run/systemd/inaccessible && mkdir dir && touch reg && mkfifo fifo && mknod chr c 0 0 &&
  mknod blk b 0 0 && chmod 0000 dir reg fifo chr blk )
/lib/systemd/systemd --user >"$WORK/manager.log" 2>&1 &
manager=$!
trap 'kill $manager 2>/dev/null; wait $manager 2>/dev/null || true' EXIT
for _ in $(seq 100); do
  state="$(systemctl --user is-system-running 2>/dev/null || true)"
  [[ "$state" == running || "$state" == degraded ]] && break
  sleep 0.1
done
[[ "$state" == running || "$state" == degraded ]] || { echo "user manager: '$state'"; cat "$WORK/manager.log"; exit 1; }
systemctl --user start flowindi-onboard.target
# Up, and still up 3 s later without a restart (a node that failed would be restarting).
sleep 3
for s in $SERVICES; do
  unit="flowindi-$s.service"
  [[ "$(systemctl --user is-active "$unit")" == active ]] || {
    echo "$unit is not active"; systemctl --user status "$unit" --no-pager; exit 1; }
  [[ "$(systemctl --user show -p NRestarts --value "$unit")" == 0 ]] || {
    echo "$unit restarted"; systemctl --user status "$unit" --no-pager; exit 1; }
  pid="$(systemctl --user show -p MainPID --value "$unit")"
  binary="flowindi_$s"
  [[ $s == vehicle ]] && binary=flowindi_container
  grep -q "$binary" "/proc/$pid/cmdline" || { echo "$unit: pid $pid is not $binary"; exit 1; }
  echo "   $unit active, pid $pid"
done
started=$(date +%s%N)
# The target's stop returns at once; PartOf= queues a stop job for each unit, which runs in the
# reverse of their After= order.
systemctl --user stop flowindi-onboard.target
for _ in $(seq 200); do
  active=0
  for s in $SERVICES; do
    [[ "$(systemctl --user is-active "flowindi-$s.service" || true)" == inactive ]] || active=1
  done
  (( active == 0 )) && break
  sleep 0.05
done
stopped=$(date +%s%N)
echo "   stop of flowindi-onboard.target and its units took $(( (stopped - started) / 1000000 )) ms"
previous=0
for s in vehicle hal; do
  at="$(cat "$WORK/exits/flowindi-$s.service.at" 2>/dev/null || echo 0)"
  (( at > previous )) || { echo "flowindi-$s.service stopped before the one after it in the chain"; exit 1; }
  previous=$at
done
echo "   in the order vehicle, hal (the hal releases the autopilot last)"
for s in $SERVICES; do
  unit="flowindi-$s.service"
  ended="$(cat "$WORK/exits/$unit" 2>/dev/null || echo "no record")"
  echo "   $unit: $ended"
  # "exited 0": the node ended by itself with status 0 ("killed TERM" would be a node that did
  # not handle SIGTERM, "timeout killed KILL" one systemd had to kill).
  [[ "$ended" == "success exited 0" ]] || { echo "$unit did not stop cleanly: $ended"; exit 1; }
done
# Within the units' own TimeoutStopSec (5 s), with room to spare.
(( (stopped - started) < 4000000000 )) || { echo "the stop took too long"; exit 1; }
EOF

echo "== under a systemd user manager (private mount namespace)"
mkdir -p "$work/xdg"
chmod 700 "$work/xdg"
WORK="$work" SERVICES="${services[*]}" XDG_RUNTIME_DIR="$work/xdg" XDG_CONFIG_HOME="$work/config" \
  timeout 120 unshare -m --propagation private bash "$work/run.sh" || fail "the user-manager run failed"
echo "PASS"
