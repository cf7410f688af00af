#!/usr/bin/env bash
# Installs every Debian 12 package that FlowINDI's build, tests and main job need.
# Idempotent and non-interactive: packages already present are left alone, and apt is only
# called when something is missing. Run as root, or as a user with passwordless sudo.
set -euo pipefail

usage() {
  cat <<'TXT'
Usage: deploy/bootstrap.sh [--check] [--with-cross] [--help]

Installs the Debian 12 packages FlowINDI needs (build tools, Fast DDS, Eigen, OpenCV,
Protobuf, ODE, GoogleTest, Google Benchmark, clang (libFuzzer), CLI11, matplotlib, scikit-image's sample
photographs (ground textures for the vision tests and campaigns), network tools for the
multi-host tests, zstd, OpenSSL and nlohmann-json for MCAP files and the Foxglove bridge,
the openssl tool for the DDS Security keys,
Node.js), then the npm packages of tests/node (the MCAP reader and Foxglove's WebSocket
client that check them) with npm ci.

  --check       only report what is missing; exit 1 if anything is
  --with-cross  also install the armhf cross toolchain, qemu-user and mmdebstrap for the
                Bebop 2 build (deploy/cross/build-armhf.sh)
  --help        show this text
TXT
}

check_only=0
with_cross=0
for arg in "$@"; do
  case "$arg" in
    --check) check_only=1 ;;
    --with-cross) with_cross=1 ;;
    -h|--help) usage; exit 0 ;;
    *) echo "bootstrap: unknown option '$arg'" >&2; usage >&2; exit 2 ;;
  esac
done

packages=(
  # build
  build-essential cmake ninja-build pkg-config git clang-format
  # middleware and interface generation
  libfastrtps-dev libfastcdr-dev fastddsgen fastdds-tools
  # maths, vision, physics, config
  libeigen3-dev libopencv-dev libode-dev libprotobuf-dev protobuf-compiler
  # command line, tests, benchmarks
  libcli11-dev libgtest-dev libgmock-dev googletest libbenchmark-dev
  # the fuzz targets (deploy/fuzz.sh): clang's libFuzzer
  clang
  # line editing of the ground-station console (BSD-licensed editline)
  libedit-dev
  # analysis and plots (Debian's interpreter, not a user-installed one)
  python3 python3-matplotlib python3-numpy
  # photographs of real ground (grass, gravel, brick) for the vision's rendered sequences
  python3-skimage
  # multi-host tests: network namespaces, veth, netem
  iproute2 procps psmisc
  # MCAP chunks (zstd), the bridge's WebSocket handshake (SHA-1) and its JSON
  libzstd-dev libssl-dev nlohmann-json3-dev
  # DDS Security: deploy/security/make-keys makes the CAs, keys and signed documents
  openssl
)
# The MCAP and Foxglove checks run on Node.js: Debian's, unless the machine has one already
# (a node from elsewhere brings its own npm, which Debian's npm package would conflict with).
if ! command -v node >/dev/null 2>&1 || ! command -v npm >/dev/null 2>&1; then
  packages+=(nodejs npm)
fi
if [[ "$with_cross" == 1 ]]; then
  # Bebop 2 cross-build (deploy/cross/README.md): the armhf cross compiler, user-mode
  # emulation for the unit tests, and mmdebstrap to extract the armhf sysroot
  packages+=(crossbuild-essential-armhf qemu-user mmdebstrap)
fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q " ok installed$"; then
    missing+=("$p")
  fi
done

# tests/node: installed from its package-lock.json, nothing fetched at test time.
node_dir="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)/tests/node"
# npm ci writes node_modules/.package-lock.json: newer than the lock file means up to date.
node_packages_ok() {
  [[ "$node_dir/node_modules/.package-lock.json" -nt "$node_dir/package-lock.json" ]]
}
install_node_packages() {
  if node_packages_ok; then return 0; fi
  echo "bootstrap: npm ci in tests/node"
  (cd "$node_dir" && npm ci --no-audit --no-fund --loglevel=error)
}

if [[ ${#missing[@]} -eq 0 ]]; then
  echo "bootstrap: all ${#packages[@]} packages present"
  if [[ "$check_only" == 1 ]]; then
    node_packages_ok || { echo "bootstrap: tests/node packages missing (npm ci)"; exit 1; }
    exit 0
  fi
  install_node_packages
  exit 0
fi
if [[ "$check_only" == 1 ]]; then
  echo "bootstrap: missing: ${missing[*]}"
  exit 1
fi

sudo_cmd=()
if [[ "$(id -u)" != 0 ]]; then
  if command -v sudo >/dev/null 2>&1; then sudo_cmd=(sudo -n); else
    echo "bootstrap: need root (or sudo) to install: ${missing[*]}" >&2; exit 1
  fi
fi

echo "bootstrap: installing ${#missing[@]} packages: ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
"${sudo_cmd[@]}" apt-get update -qq
"${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
install_node_packages
echo "bootstrap: done"
