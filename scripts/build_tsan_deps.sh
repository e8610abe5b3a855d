#!/usr/bin/env bash
# Builds ThreadSanitizer-instrumented copies of the shared libraries whose synchronisation
# ThreadSanitizer must see to judge gRPC-facing code: Abseil and gRPC (core and C++; Debian's
# libgrpc++_reflection, a thin plugin whose generated code gRPC builds only with its code
# generators, stays uninstrumented and runs on the instrumented libgrpc++), from Debian's own source packages of the exact installed versions, with
# Debian's ABI-relevant options (C++17 Abseil, system protobuf / re2 / c-ares / OpenSSL / zlib).
# The sonames are Debian's, so `scripts/sanitize.sh thread` swaps them in with LD_LIBRARY_PATH
# for the test run only; the tests themselves are built against /usr/include as always.
#   scripts/build_tsan_deps.sh [DIR]    (default: $CPFLOC_TSAN_DEPS or ~/.cache/cpfloc/tsan-deps)
# Result: DIR/lib. About 16 min of both cores here (Abseil 1.5, gRPC 14.5); ccache makes re-runs quick.
# Needs dpkg-dev (dpkg-source) and network access to deb.debian.org; no root.
set -euo pipefail
dir=${1:-${CPFLOC_TSAN_DEPS:-$HOME/.cache/cpfloc/tsan-deps}}
jobs=${CPFLOC_JOBS:-2}
mkdir -p "$dir"
dir=$(cd "$dir" && pwd)
log() { echo "build_tsan_deps: $*" >&2; }
command -v dpkg-source >/dev/null || { log "dpkg-source missing: apt-get install dpkg-dev"; exit 1; }

installed_version() {  # the version of the installed binary package $1
  local version
  version=$(dpkg-query -W -f='${Version}' "$1" 2>/dev/null) || { log "$1 is not installed"; exit 1; }
  echo "${version%+b[0-9]*}"  # a binNMU (+bN) rebuilds the same source
}
grpc_version=$(installed_version libgrpc++-dev)
absl_version=$(installed_version libabsl-dev)
stamp="$dir/lib/.built-grpc-$grpc_version-absl-$absl_version"
if [ -e "$stamp" ]; then
  log "up to date: $dir/lib (gRPC $grpc_version, Abseil $absl_version)"
  exit 0
fi

# Source packages through a private apt configuration: the system's lists stay untouched.
apt_dir="$dir/apt"
mkdir -p "$apt_dir/lists/partial" "$apt_dir/sources.list.d" "$dir/src"
codename=$(. /etc/os-release && echo "$VERSION_CODENAME")
cat > "$apt_dir/sources.list" <<EOF
deb-src http://deb.debian.org/debian $codename main
deb-src http://deb.debian.org/debian-security $codename-security main
EOF
apt_options=(-o "Dir::Etc::sourcelist=$apt_dir/sources.list" -o "Dir::Etc::sourceparts=$apt_dir/sources.list.d"
             -o "Dir::State::Lists=$apt_dir/lists" -o "Debug::NoLocking=1")
log "downloading the source packages grpc=$grpc_version abseil=$absl_version"
apt-get "${apt_options[@]}" -qq update
(cd "$dir/src" && apt-get "${apt_options[@]}" -qq source --download-only \
  "grpc=$grpc_version" "abseil=$absl_version")
unpack() {  # unpacks package $1 version $2 (Debian's patches applied); prints its folder
  local upstream=${2#*:}
  upstream=${upstream%-*}
  local folder="$dir/src/$1-$upstream"
  [ -d "$folder" ] || (cd "$dir/src" && dpkg-source -x "${1}_${2#*:}.dsc" >/dev/null)
  echo "$folder"
}
absl_src=$(unpack abseil "$absl_version")
grpc_src=$(unpack grpc "$grpc_version")

# Built into a staging prefix: a failed or interrupted build leaves no lib/ behind.
staging="$dir/staging"
rm -rf "$staging"
flags="-fsanitize=thread -O1 -g1 -fno-omit-frame-pointer"
common=(-DCMAKE_BUILD_TYPE=None -DCMAKE_CXX_STANDARD=17 -DBUILD_SHARED_LIBS=ON
        "-DCMAKE_C_FLAGS=$flags" "-DCMAKE_CXX_FLAGS=$flags"
        -DCMAKE_SHARED_LINKER_FLAGS=-fsanitize=thread -DCMAKE_EXE_LINKER_FLAGS=-fsanitize=thread
        "-DCMAKE_INSTALL_PREFIX=$staging" -DCMAKE_INSTALL_LIBDIR=lib "-DCMAKE_PREFIX_PATH=$staging")
if command -v ccache >/dev/null; then
  common+=(-DCMAKE_C_COMPILER_LAUNCHER=ccache -DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
fi
log "Abseil: configure, build (-j$jobs), install"
cmake -S "$absl_src" -B "$dir/build-absl" "${common[@]}" -DBUILD_TESTING=OFF >"$dir/absl.log" 2>&1
cmake --build "$dir/build-absl" -j"$jobs" >>"$dir/absl.log" 2>&1 || { log "Abseil failed: $dir/absl.log"; exit 1; }
cmake --install "$dir/build-absl" >>"$dir/absl.log" 2>&1

log "gRPC: configure, build (-j$jobs; the long part, progress in $dir/grpc.log)"
plugins_off=()
for plugin in CPP CSHARP NODE OBJECTIVE_C PHP PYTHON RUBY; do plugins_off+=("-DgRPC_BUILD_GRPC_${plugin}_PLUGIN=OFF"); done
# libprotoc is not needed (no code generator is built), but gRPC's CMake looks for it.
cmake -S "$grpc_src" -B "$dir/build-grpc" "${common[@]}" -DgRPC_INSTALL_LIBDIR=lib \
  -DgRPC_ABSL_PROVIDER=package -DgRPC_CARES_PROVIDER=package -DgRPC_PROTOBUF_PROVIDER=package \
  -DgRPC_RE2_PROVIDER=package -DgRPC_SSL_PROVIDER=package -DgRPC_ZLIB_PROVIDER=package \
  -DgRPC_BENCHMARK_PROVIDER=none -DgRPC_BUILD_TESTS=OFF -DgRPC_BACKWARDS_COMPATIBILITY_MODE=OFF \
  -DgRPC_BUILD_CODEGEN=OFF -DgRPC_BUILD_CSHARP_EXT=OFF "${plugins_off[@]}" \
  "-DProtobuf_PROTOC_LIBRARY=$(pkg-config --variable=libdir protobuf)/libprotobuf.so" >"$dir/grpc.log" 2>&1
# Progress: make's own [ NN%] lines, one a minute.
cmake --build "$dir/build-grpc" -j"$jobs" --target grpc++ >>"$dir/grpc.log" 2>&1 &
build=$!
while kill -0 "$build" 2>/dev/null; do
  sleep 60
  kill -0 "$build" 2>/dev/null && log "gRPC: $(grep -o '^\[ *[0-9]*%\]' "$dir/grpc.log" | tail -1)"
done
wait "$build" || { log "gRPC failed: $dir/grpc.log"; exit 1; }
for library in libgrpc.so libgrpc++.so libgpr.so libupb.so libaddress_sorting.so; do
  cp -a "$dir/build-grpc/$library"* "$staging/lib/"
done

# Each instrumented library must carry the soname of the Debian library it stands in for.
soname() { objdump -p "$1" 2>/dev/null | awk '$1 == "SONAME" {print $2}'; }
system_lib=/usr/lib/$(gcc -print-multiarch)
for library in libgrpc libgrpc++ libgpr libupb libaddress_sorting \
               libabsl_base libabsl_synchronization; do
  expected=$(soname "$system_lib/$library.so")
  built=$(soname "$staging/lib/$library.so")
  if [ -z "$expected" ] || [ "$expected" != "$built" ]; then
    log "$library: Debian's soname '$expected', the build's '$built': they must match"
    exit 1
  fi
done
rm -rf "$dir/lib"
mv "$staging/lib" "$dir/lib"
rm -rf "$staging"
touch "$dir/lib/.built-grpc-$grpc_version-absl-$absl_version"
log "done: $dir/lib"
