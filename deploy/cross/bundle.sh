#!/usr/bin/env bash
# Packs the cross-built onboard set into a self-contained folder (and .tar.gz) for the Bebop 2:
# the binaries, every shared library they need from the armhf sysroot (glibc and its loader
# included), the share/flowindi data, and one launcher script per binary that runs it with the
# bundled loader. The vehicle's own C library is never used (deploy/cross/README.md says why).
set -euo pipefail

usage() {
  cat <<'TXT'
Usage: deploy/cross/bundle.sh BUILD_DIR SYSROOT OUT_DIR

BUILD_DIR  an armhf build (deploy/cross/build-armhf.sh makes build-armhf)
SYSROOT    the armhf sysroot it was built against (deploy/cross/make-sysroot.sh)
OUT_DIR    where to write the bundle; OUT_DIR.tar.gz is written next to it

Bundles those of flowindi_hal, flowindi_container, flowindi_vision, flowindi_estimator,
flowindi_controller and flowindi_health that BUILD_DIR/bin holds. Exit status: 0 done, 1 failed,
2 bad usage.
TXT
}
if [[ "${1:-}" == "-h" || "${1:-}" == "--help" ]]; then usage; exit 0; fi
if [[ $# -ne 3 ]]; then usage >&2; exit 2; fi
build="$(cd "$1" && pwd)"
sysroot="$(cd "$2" && pwd)"
out="$3"
readelf=arm-linux-gnueabihf-readelf
command -v "$readelf" >/dev/null || { echo "bundle: $readelf missing (crossbuild-essential-armhf)" >&2; exit 1; }

binaries=()
for b in flowindi_hal flowindi_container flowindi_vision flowindi_estimator flowindi_controller flowindi_health; do
  [[ -x "$build/bin/$b" ]] && binaries+=("$b")
done
[[ ${#binaries[@]} -gt 0 ]] || { echo "bundle: no onboard binary in $build/bin" >&2; exit 1; }

rm -rf "$out"
mkdir -p "$out/bin" "$out/libexec" "$out/lib" "$out/share"

# Library search order of the sysroot (ld.so's default paths for armhf, then any subfolder such
# as blas/ or lapack/ that Debian's alternatives would point at on an installed system).
search=("$sysroot/lib/arm-linux-gnueabihf" "$sysroot/usr/lib/arm-linux-gnueabihf" "$sysroot/lib"
        "$sysroot/usr/lib")
while IFS= read -r d; do search+=("$d"); done < <(find "$sysroot/usr/lib/arm-linux-gnueabihf" -mindepth 1 -maxdepth 1 -type d | sort)

find_library() {
  local soname="$1" d
  for d in "${search[@]}"; do
    if [[ -e "$d/$soname" ]]; then realpath "$d/$soname"; return 0; fi
  done
  return 1
}

declare -A seen=()
queue=()
for b in "${binaries[@]}"; do
  cp "$build/bin/$b" "$out/libexec/$b"
  queue+=("$build/bin/$b")
done
while [[ ${#queue[@]} -gt 0 ]]; do
  file="${queue[0]}"
  queue=("${queue[@]:1}")
  while read -r soname; do
    [[ -n "${seen[$soname]:-}" ]] && continue
    seen[$soname]=1
    path="$(find_library "$soname")" || { echo "bundle: $soname (needed by $(basename "$file")) is not in the sysroot" >&2; exit 1; }
    cp "$path" "$out/lib/$soname"
    queue+=("$path")
  done < <("$readelf" -d "$file" | sed -n 's/.*(NEEDED).*\[\(.*\)\]/\1/p')
done
loader="$(find_library ld-linux-armhf.so.3)"
cp "$loader" "$out/lib/ld-linux-armhf.so.3"
cp -r "$build/share/flowindi" "$out/share/flowindi"
cp "$(dirname "${BASH_SOURCE[0]}")/flowindi-onboard.sh" "$out/flowindi-onboard.sh"

for b in "${binaries[@]}"; do
  cat > "$out/bin/$b" <<SH
#!/bin/sh
# Runs $b with the C library and loader bundled next to it, whatever the vehicle's own is.
here=\$(cd "\$(dirname "\$0")/.." && pwd)
FLOWINDI_SHARE_DIR="\$here/share/flowindi"
export FLOWINDI_SHARE_DIR
exec "\$here/lib/ld-linux-armhf.so.3" --library-path "\$here/lib" "\$here/libexec/$b" "\$@"
SH
  chmod +x "$out/bin/$b"
done

# The glibc symbol versions a file requires: its version references (.gnu.version_r) only, not
# the versions a library defines (libc.so.6 defines all of its own).
glibc_needed() {
  "$readelf" -V "$1" 2>/dev/null | awk '/^Version needs section/ { on = 1; next }
    /^Version (symbols|definition) section/ { on = 0 } on' | grep -o 'GLIBC_[0-9][0-9.]*' || true
}
newest() { sort -uV | tail -1; }
binaries_glibc="$(for f in "$out"/libexec/*; do glibc_needed "$f"; done | newest)"
bundle_glibc="$(for f in "$out"/libexec/* "$out"/lib/*.so*; do glibc_needed "$f"; done | newest)"
needing_newest="$(for f in "$out"/libexec/* "$out"/lib/*.so*; do
  if glibc_needed "$f" | grep -x "$bundle_glibc" >/dev/null; then basename "$f"; fi
done | tr '\n' ' ')"
bundled_glibc="$(grep -a -o -m1 'GNU C Library ([^)]*) [a-z ]*version [0-9.]*' "$out/lib/libc.so.6" ||
  echo "glibc (version string not found)")"
cat > "$out/MANIFEST" <<TXT
FlowINDI onboard bundle for armhf (ARMv7-A, hard-float EABI), Debian 12 userland libraries.
binaries: ${binaries[*]}
libraries: $(ls "$out/lib" | wc -l) files, $(du -sh "$out/lib" | cut -f1)
newest glibc symbol version the binaries require: ${binaries_glibc}
newest glibc symbol version the bundle requires: ${bundle_glibc} (by ${needing_newest% })
bundled C library, used through lib/ld-linux-armhf.so.3: ${bundled_glibc}
TXT
tar -C "$(dirname "$out")" -czf "$out.tar.gz" "$(basename "$out")"
cat "$out/MANIFEST"
echo "bundle: $out.tar.gz ($(du -sh "$out.tar.gz" | cut -f1))"
