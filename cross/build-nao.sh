#!/usr/bin/env bash
# Builds the NAO V6 binary: one self-contained x86_64 nao-camcal for stock NAO OS 2.8
# (glibc <= 2.28 symbols, no libstdc++, Silvermont instructions only). docs/nao-build.md
# explains the how and the why.
#
#   cross/build-nao.sh                      # -> target/nao/x86_64-unknown-linux-gnu/release/nao-camcal
#   cross/build-nao.sh --rust-cpu haswell --opt-level 0 --target-dir target/nao-haswell   # the AVX2 control
#
# zig (PyPI `ziglang`, through `cargo-zigbuild`) is the C/C++ compiler and the linker, for
# glibc 2.28 with libc++ linked in statically. OpenCV (core, imgproc, calib3d, features2d,
# flann) is built once, statically, from Debian's `opencv` source package with the same zig
# and -mcpu=silvermont, and cached outside the repository under a key of its version and
# flags, so a warm run is only the incremental cargo build.
#
# Needs: cargo, cmake, ninja, python3 with venv, apt-get (for the source), Debian's libz.a
# (zlib1g-dev). .ci/check-nao-build installs them on a fresh Debian 12.
set -euo pipefail
cd "$(dirname "$0")/.."
repo="$PWD"

# ---- pinned versions and flags (changing any of them starts a new cache entry)
ZIGLANG_VERSION=0.17.1
CARGO_ZIGBUILD_VERSION=0.24.1
OPENCV_DEB_VERSION=4.6.0+dfsg-12 # Debian 12 (bookworm)
GLIBC=2.28
CPU=silvermont # NAO V6: Atom E3845
RUST_TARGET="x86_64-unknown-linux-gnu.$GLIBC"
ZIG_TARGET="x86_64-linux-gnu.$GLIBC"

rust_cpu="$CPU"
opt_level=""
target_dir="$repo/target/nao"
usage="usage: cross/build-nao.sh [--rust-cpu CPU] [--opt-level N] [--target-dir DIR]"
while (($#)); do
    case "$1" in
    --rust-cpu)
        rust_cpu="${2:?$usage}"
        shift 2
        ;;
    --target-dir)
        target_dir="${2:?$usage}"
        shift 2
        ;;
    --opt-level) # the release profile's, for a quicker control build
        opt_level="${2:?$usage}"
        shift 2
        ;;
    -h | --help)
        echo "$usage"
        exit 0
        ;;
    *)
        echo "cross/build-nao.sh: unknown argument '$1' ($usage)" >&2
        exit 2
        ;;
    esac
done
[[ "$target_dir" = /* ]] || target_dir="$repo/$target_dir"

cache="${XDG_CACHE_HOME:-$HOME/.cache}/nao-camcal"
mkdir -p "$cache"

die() {
    echo "cross/build-nao.sh: $*" >&2
    exit 1
}
step() { echo "--- $*"; }
now() { date +%s; }

for tool in cargo cmake ninja apt-get tar ar ranlib; do
    command -v "$tool" >/dev/null || die "$tool not found (on Debian 12: .ci/check-nao-build installs what is missing)"
done
if [ ! -f /usr/lib/x86_64-linux-gnu/libz.a ] || [ ! -f /usr/include/zlib.h ]; then
    die "Debian's static zlib is missing (apt-get install zlib1g-dev)"
fi

# ---- 1. zig and cargo-zigbuild, pinned, in a venv in the cache
venv="$cache/zig-venv-$ZIGLANG_VERSION-$CARGO_ZIGBUILD_VERSION"
if [ ! -f "$venv/.complete" ]; then
    step "installing ziglang==$ZIGLANG_VERSION cargo-zigbuild==$CARGO_ZIGBUILD_VERSION into $venv"
    python3 -m venv --clear "$venv" ||
        die "python3 -m venv failed (apt-get install python3-venv)"
    "$venv/bin/pip" install --quiet --disable-pip-version-check \
        "ziglang==$ZIGLANG_VERSION" "cargo-zigbuild==$CARGO_ZIGBUILD_VERSION"
    zig_exe="$("$venv/bin/python" -c 'import ziglang, os; print(os.path.join(os.path.dirname(ziglang.__file__), "zig"))')"
    mkdir -p "$venv/zig-bin"
    ln -sf "$zig_exe" "$venv/zig-bin/zig"
    touch "$venv/.complete"
fi
# The zig executable itself first on PATH: cargo-zigbuild takes it from there, and it spares
# the compiler wrappers a Python start per compiled file.
export PATH="$venv/zig-bin:$venv/bin:$PATH"
zig_version="$(zig version)"
export ZIG_GLOBAL_CACHE_DIR="$cache/zig-cache" ZIG_LOCAL_CACHE_DIR="$cache/zig-cache"

# ---- 2. static OpenCV, built with zig, cached under a key of its version and flags
# shellcheck disable=SC2054 # the commas are cmake's list syntax
ocv_flags=(
    -DCMAKE_BUILD_TYPE=Release -DBUILD_SHARED_LIBS=OFF
    -DBUILD_LIST=core,imgproc,calib3d,features2d,flann
    # Silvermont has SSE4.2 and nothing wider; no run-time dispatch to AVX code paths.
    -DCPU_BASELINE=SSE4_2 -DCPU_DISPATCH=
    -DWITH_TBB=OFF -DWITH_OPENMP=OFF -DWITH_IPP=OFF -DWITH_ITT=OFF -DWITH_OPENCL=OFF
    -DWITH_OPENGL=OFF -DWITH_LAPACK=OFF -DWITH_EIGEN=OFF -DWITH_VA=OFF -DWITH_GTK=OFF
    -DWITH_QT=OFF -DWITH_FFMPEG=OFF -DWITH_GSTREAMER=OFF -DWITH_V4L=OFF -DWITH_PROTOBUF=OFF
    -DWITH_ADE=OFF -DWITH_CAROTENE=OFF -DWITH_QUIRC=OFF -DWITH_JPEG=OFF -DWITH_PNG=OFF
    -DWITH_TIFF=OFF -DWITH_WEBP=OFF -DWITH_OPENJPEG=OFF -DWITH_JASPER=OFF -DWITH_OPENEXR=OFF
    -DBUILD_ZLIB=OFF -DBUILD_TESTS=OFF -DBUILD_PERF_TESTS=OFF -DBUILD_EXAMPLES=OFF
    -DBUILD_opencv_apps=OFF -DBUILD_JAVA=OFF -DBUILD_opencv_python2=OFF
    -DBUILD_opencv_python3=OFF -DBUILD_DOCS=OFF -DOPENCV_ENABLE_NONFREE=OFF
    -DOPENCV_GENERATE_PKGCONFIG=ON
)
key="$(printf '%s\n' "$OPENCV_DEB_VERSION" "zig $zig_version" "$ZIG_TARGET" "$CPU" "${ocv_flags[@]}" |
    sha256sum | cut -c1-12)"
ocv="$cache/opencv-$OPENCV_DEB_VERSION-$CPU-glibc$GLIBC-$key"

if [ -f "$ocv/.complete" ]; then
    step "static OpenCV: cached in $ocv"
else
    t0=$(now)
    # Debian's source package, fetched with apt's own signature and hash checks but with a
    # private source list and state (deb-src of the system's mirrors): the system's apt
    # configuration stays as it is.
    src="$cache/opencv-src-$OPENCV_DEB_VERSION"
    upstream="${OPENCV_DEB_VERSION%-*}"
    orig="$src/opencv_$upstream.orig.tar.xz"
    if [ ! -f "$src/.complete" ]; then
        step "downloading Debian source package opencv=$OPENCV_DEB_VERSION into $src"
        apt_dir="$src/apt"
        mkdir -p "$apt_dir/sources" "$apt_dir/lists/partial" "$apt_dir/cache/archives/partial"
        rm -f "$apt_dir/sources/"*
        for f in /etc/apt/sources.list.d/*.sources; do
            [ -f "$f" ] && sed -E 's/^Types:.*/Types: deb-src/' "$f" >"$apt_dir/sources/$(basename "$f")"
        done
        for f in /etc/apt/sources.list /etc/apt/sources.list.d/*.list; do
            [ -f "$f" ] && sed -nE 's/^deb[[:space:]]+/deb-src /p' "$f" >"$apt_dir/sources/src-$(basename "$f")"
        done
        apt_opts=(-o Dir::Etc::SourceList=/dev/null -o "Dir::Etc::SourceParts=$apt_dir/sources"
            -o "Dir::State::Lists=$apt_dir/lists" -o "Dir::Cache=$apt_dir/cache")
        # apt hands downloads to the _apt user, who cannot enter a private cache under $HOME.
        [ "$(id -u)" -eq 0 ] && apt_opts+=(-o APT::Sandbox::User=root)
        apt-get "${apt_opts[@]}" -qq update
        (cd "$src" && apt-get "${apt_opts[@]}" -q source --download-only "opencv=$OPENCV_DEB_VERSION")
        [ -f "$orig" ] || die "apt-get source gave no $orig"
        rm -f "$src"/opencv_"$upstream".orig-contrib.tar.xz # the contrib modules are not used
        touch "$src/.complete"
    fi

    # A build folder of the same key left by an interrupted run is resumed (ninja).
    build="$cache/opencv-build-$key"
    step "building static OpenCV (zig cc for $ZIG_TARGET -mcpu=$CPU) in $build"
    mkdir -p "$build/wrap" "$build/zlib-include"
    if [ ! -f "$build/.extracted" ]; then
        rm -rf "$build"/opencv-* "$build/out"
        tar -xJf "$orig" -C "$build"
        touch "$build/.extracted"
    fi
    srcdir="$(find "$build" -mindepth 1 -maxdepth 1 -type d -name 'opencv-*' | head -n 1)"
    [ -n "$srcdir" ] || die "no opencv-* folder in $orig"
    for lang in cc c++; do
        name=zcc
        [ "$lang" = c++ ] && name=zcxx
        printf '#!/bin/sh\nexec %q %s -target %s -mcpu=%s "$@"\n' \
            "$venv/zig-bin/zig" "$lang" "$ZIG_TARGET" "$CPU" >"$build/wrap/$name"
        chmod +x "$build/wrap/$name"
    done
    # Only zlib's two headers: the rest of /usr/include is glibc 2.36 and must not mix in.
    cp /usr/include/zlib.h /usr/include/zconf.h "$build/zlib-include/"
    mkdir -p "$ocv/lib"
    cp /usr/lib/x86_64-linux-gnu/libz.a "$ocv/lib/"
    cmake -S "$srcdir" -B "$build/out" -G Ninja \
        -DCMAKE_C_COMPILER="$build/wrap/zcc" -DCMAKE_CXX_COMPILER="$build/wrap/zcxx" \
        -DCMAKE_AR="$(command -v ar)" -DCMAKE_RANLIB="$(command -v ranlib)" \
        -DCMAKE_INSTALL_PREFIX="$ocv" \
        -DZLIB_LIBRARY="$ocv/lib/libz.a" -DZLIB_INCLUDE_DIR="$build/zlib-include" \
        "${ocv_flags[@]}" >"$build/cmake.log" 2>&1 ||
        {
            tail -n 30 "$build/cmake.log"
            die "cmake configure of OpenCV failed (log: $build/cmake.log)"
        }
    ninja -C "$build/out" -j "$(nproc)" >"$build/ninja.log" 2>&1 ||
        {
            tail -n 30 "$build/ninja.log"
            die "OpenCV build failed (log: $build/ninja.log)"
        }
    ninja -C "$build/out" install >"$build/install.log" 2>&1 ||
        die "OpenCV install failed (log: $build/install.log)"
    printf '%s\n' "$OPENCV_DEB_VERSION" "zig $zig_version" "$ZIG_TARGET" "$CPU" "${ocv_flags[@]}" >"$ocv/flags.txt"
    touch "$ocv/.complete"
    rm -rf "$build"
    step "static OpenCV built in $(($(now) - t0)) s: $ocv"
fi

# ---- 3. the crate, with cargo-zigbuild, in its own target dir (never the host's target/release)
export OPENCV_INCLUDE_PATHS="$ocv/include/opencv4"
export OPENCV_LINK_PATHS="$ocv/lib"
export OPENCV_LINK_LIBS="static=opencv_calib3d,static=opencv_features2d,static=opencv_flann,static=opencv_imgproc,static=opencv_core,static=z"
# Nothing of the host's OpenCV (pkg-config, cmake) may leak into this build.
export OPENCV_DISABLE_PROBES="pkg_config,cmake,vcpkg_cmake,vcpkg"
export RUSTFLAGS="-C target-cpu=$rust_cpu"
export CARGO_TARGET_DIR="$target_dir"
cargo_opts=(--release --locked --target "$RUST_TARGET" --bin nao-camcal)
[ -z "$opt_level" ] || cargo_opts+=(--config "profile.release.opt-level=$opt_level")
step "cargo zigbuild ${cargo_opts[*]} (RUSTFLAGS='$RUSTFLAGS', target dir $target_dir)"
t0=$(now)
cargo zigbuild "${cargo_opts[@]}"
bin="$target_dir/x86_64-unknown-linux-gnu/release/nao-camcal"
[ -x "$bin" ] || die "cargo zigbuild gave no $bin"
size="$(stat -c %s "$bin")"
echo "--- built in $(($(now) - t0)) s: $bin ($size bytes, $(numfmt --to=iec-i --suffix=B "$size"))"
