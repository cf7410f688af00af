# Shared by deploy/run.sh and deploy/test.sh: bootstrap the machine, configure and build.
# Sourced, not executed.

FLOWINDI_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
FLOWINDI_BUILD_DIR="${FLOWINDI_BUILD_DIR:-$FLOWINDI_ROOT/build}"
FLOWINDI_JOBS="${FLOWINDI_JOBS:-$(nproc)}"

# Extra arguments are cmake cache settings (-DFLOWINDI_SANITIZE=address).
flowindi_build() {
  "$FLOWINDI_ROOT/deploy/bootstrap.sh"
  echo "== configuring in $FLOWINDI_BUILD_DIR"
  cmake -S "$FLOWINDI_ROOT" -B "$FLOWINDI_BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    "$@" >/dev/null
  echo "== building with $FLOWINDI_JOBS jobs"
  cmake --build "$FLOWINDI_BUILD_DIR" -j "$FLOWINDI_JOBS"
}
