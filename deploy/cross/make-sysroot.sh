#!/usr/bin/env bash
# Builds the armhf sysroot the Bebop 2 cross-build compiles against, and that is shipped to the
# vehicle with the binaries (deploy/cross/README.md). Debian 12 armhf packages, extracted (not
# installed) with mmdebstrap into a folder: nothing on the build machine changes, so the
# host's own -dev packages (OpenCV's above all, which cannot be co-installed for two
# architectures) stay as they are.
set -euo pipefail

usage() {
  cat <<'TXT'
Usage: deploy/cross/make-sysroot.sh [--help] [DIR]

Creates (or refreshes) the Debian 12 armhf sysroot in DIR (default: build-armhf-sysroot next to
the source tree) with the libraries of the onboard set: glibc, libstdc++, Fast DDS, Protobuf,
OpenCV (core, imgproc, features2d, video, videoio, imgcodecs), Eigen, CLI11, GoogleTest.
Needs mmdebstrap (deploy/bootstrap.sh --with-cross) and the Debian mirror; about 630 MB.
Exit status: 0 done, 1 failed, 2 bad usage.
TXT
}

dir=""
for arg in "$@"; do
  case "$arg" in
    -h|--help) usage; exit 0 ;;
    -*) echo "make-sysroot: unknown option '$arg'" >&2; usage >&2; exit 2 ;;
    *) dir="$arg" ;;
  esac
done
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
dir="${dir:-$root/build-armhf-sysroot}"

packages=(
  # C and C++ runtime and development files the cross compiler links against
  libc6-dev libstdc++-12-dev libgcc-12-dev linux-libc-dev
  # middleware, config, maths, CLI
  libfastrtps-dev libfastcdr-dev libprotobuf-dev libeigen3-dev libcli11-dev
  # DDS Security: the runtime checks certificates and signed permissions with libcrypto
  libssl-dev
  # vision and camera input
  libopencv-core-dev libopencv-imgproc-dev libopencv-features2d-dev libopencv-video-dev
  libopencv-videoio-dev libopencv-imgcodecs-dev
  # unit tests (run under qemu-arm)
  libgtest-dev libgmock-dev
)

if ! command -v mmdebstrap >/dev/null; then
  echo "make-sysroot: mmdebstrap is missing; run deploy/bootstrap.sh --with-cross" >&2
  exit 1
fi
fix_up() {
  # Absolute symlinks inside the sysroot (lib/.../libfoo.so -> /lib/...) would point at the build
  # machine; make them relative.
  find "$dir" -type l -lname '/*' | while read -r link; do
    target="$(readlink "$link")"
    ln -sfn "$(realpath -m --relative-to="$(dirname "$link")" "$dir$target")" "$link"
  done
  # Debian's alternatives (libblas.so.3, liblapack.so.3, ...) are made by maintainer scripts,
  # which extraction does not run: link the default providers where ld.so looks for them.
  local multiarch="$dir/usr/lib/arm-linux-gnueabihf"
  for alt in blas lapack; do
    [[ -d "$multiarch/$alt" ]] || continue
    for lib in "$multiarch/$alt"/lib*.so.[0-9]; do
      if [[ -e "$lib" && ! -e "$multiarch/$(basename "$lib")" ]]; then
        ln -s "$alt/$(basename "$lib")" "$multiarch/"
      fi
    done
  done
  # Some packages' CMake files name their libraries by absolute /usr paths (Fast DDS's
  # fastrtps-dynamic-targets*.cmake); make them resolve inside whatever sysroot loads them.
  { grep -rlE '"/usr/(lib|include)' "$multiarch/cmake" 2>/dev/null || true; } | while read -r f; do
    sed -i -E 's#"/usr/(lib|include)#"${CMAKE_SYSROOT}/usr/\1#g; s#_IMPORT_PREFIX "/usr"#_IMPORT_PREFIX "${CMAKE_SYSROOT}/usr"#' "$f"
  done
  { grep -rl '_IMPORT_PREFIX "/usr"' "$multiarch/cmake" 2>/dev/null || true; } | while read -r f; do
    sed -i 's#_IMPORT_PREFIX "/usr"#_IMPORT_PREFIX "${CMAKE_SYSROOT}/usr"#' "$f"
  done
}

stamp="$dir/.flowindi-sysroot"
wanted="$(printf '%s\n' "${packages[@]}" | sort | tr '\n' ' ')"
if [[ -f "$stamp" && "$(cat "$stamp")" == "$wanted" ]]; then
  fix_up
  echo "make-sysroot: $dir is up to date"
  exit 0
fi
rm -rf "$dir"
echo "make-sysroot: extracting ${#packages[@]} armhf packages and their dependencies into $dir"
mmdebstrap --quiet --variant=extract --arch=armhf --mode=auto \
  --include="$(IFS=,; echo "${packages[*]}")" bookworm "$dir"
fix_up
echo "$wanted" > "$stamp"
echo "make-sysroot: done ($(du -sh "$dir" | cut -f1))"
