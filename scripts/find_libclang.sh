#!/usr/bin/env bash
# Prints the first libclang shared library that bindgen (clang-sys, runtime loading) would load,
# or exits 1 when there is none. Mirrors clang-sys's own search (build/dynamic.rs, common.rs):
#   $LIBCLANG_PATH, then `llvm-config --libdir`, then the Linux directories below;
#   file names libclang.so, libclang-N.so, libclang.so.N, libclang-N.so.M;
#   never libclang-cpp.so.N (the C++ interface, which Debian ships without libclang itself:
#   matching it was issue 11's "Unable to find libclang" on a stock machine).
# Usage: scripts/find_libclang.sh [ROOT]   ROOT (default /) prefixes the system directories, so
# the test suite can run this detection against a fake directory tree.
set -uo pipefail
root="${1:-}"
root="${root%/}"
shopt -s nullglob

is_libclang() { # file name -> 0 if clang-sys would take it
  case "$1" in
    *-cpp.*) return 1 ;;
    libclang.so | libclang-*.so | libclang.so.* | libclang-*.so.*) return 0 ;;
    *) return 1 ;;
  esac
}

search_dir() {
  local f
  for f in "$1"/libclang*; do
    if [ -f "$f" ] && is_libclang "$(basename "$f")"; then
      echo "$f"
      return 0
    fi
  done
  return 1
}

dirs=()
[ -n "${LIBCLANG_PATH:-}" ] && dirs+=("$LIBCLANG_PATH")
if [ -z "$root" ] && command -v llvm-config >/dev/null 2>&1; then
  dirs+=("$(llvm-config --libdir)")
fi
for pattern in /usr/local/llvm*/lib* /usr/local/lib*/*/* /usr/local/lib*/* /usr/local/lib* \
  /usr/lib*/*/* /usr/lib*/* /usr/lib*; do
  for d in "$root"$pattern; do
    [ -d "$d" ] && dirs+=("$d")
  done
done
for d in "${dirs[@]}"; do
  search_dir "$d" && exit 0
done
exit 1
