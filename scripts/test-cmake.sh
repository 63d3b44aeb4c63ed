#!/usr/bin/env bash
# C/C++ side: configure and build the CMake package (Rust C ABI via cargo, C and C++ tests,
# examples), run ctest (incl. valgrind runs), install into a scratch prefix, then build and run
# two consumer projects against the installed package: find_package(teleskill) and pkg-config.
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p build
BUILD=build/cmake
PREFIX="$PWD/build/install"
cmake -S . -B "$BUILD" -DCMAKE_BUILD_TYPE=Release -DCMAKE_INSTALL_PREFIX="$PREFIX" -DTELESKILL_BUILD_TESTS=ON -DTELESKILL_BUILD_EXAMPLES=ON -DTELESKILL_REQUIRE_PEERS=ON > "$BUILD.configure.log" 2>&1 || { cat "$BUILD.configure.log"; exit 1; }
cmake --build "$BUILD" -j2
(cd "$BUILD" && ctest --output-on-failure)
rm -rf "$PREFIX"
cmake --install "$BUILD" > /dev/null

echo "== consumer: find_package(teleskill CONFIG REQUIRED)"
rm -rf build/consumer-cmake
cmake -S tests/consumer/cmake -B build/consumer-cmake -DCMAKE_PREFIX_PATH="$PREFIX" > /dev/null
cmake --build build/consumer-cmake -j2 > /dev/null
LD_LIBRARY_PATH="$PREFIX/lib" build/consumer-cmake/consumer_shared
build/consumer-cmake/consumer_static

echo "== consumer: pkg-config"
export PKG_CONFIG_PATH="$PREFIX/lib/pkgconfig"
cc tests/consumer/pkgconfig/main.c -o build/consumer-pkgconfig $(pkg-config --cflags --libs teleskill)
LD_LIBRARY_PATH="$(pkg-config --variable=libdir teleskill)" build/consumer-pkgconfig

echo "== relocatable package: install to a second prefix, move it, consume it from there"
SECOND="$PWD/build/install-second"
rm -rf "$SECOND" "$SECOND-moved"
cmake --install "$BUILD" --prefix "$SECOND" > /dev/null
mv "$SECOND" "$SECOND-moved"
export PKG_CONFIG_PATH="$SECOND-moved/lib/pkgconfig"
test "$(pkg-config --variable=includedir teleskill | xargs realpath)" = "$(realpath "$SECOND-moved/include")"
cc tests/consumer/pkgconfig/main.c -o build/consumer-pkgconfig-moved $(pkg-config --cflags --libs teleskill)
LD_LIBRARY_PATH="$(pkg-config --variable=libdir teleskill)" build/consumer-pkgconfig-moved
rm -rf build/consumer-cmake-moved
cmake -S tests/consumer/cmake -B build/consumer-cmake-moved -DCMAKE_PREFIX_PATH="$SECOND-moved" > /dev/null
cmake --build build/consumer-cmake-moved -j2 > /dev/null
LD_LIBRARY_PATH="$SECOND-moved/lib" build/consumer-cmake-moved/consumer_shared

echo "== consumer without Eigen: a clear configure-time message; C-only mode works"
rm -rf build/consumer-no-eigen
if cmake -S tests/consumer/cmake -B build/consumer-no-eigen -DCMAKE_PREFIX_PATH="$PREFIX" -DCMAKE_DISABLE_FIND_PACKAGE_Eigen3=ON > build/consumer-no-eigen.log 2>&1; then
  echo "configure without Eigen should have failed"; exit 1
fi
grep -q "teleskill needs Eigen 3.3" build/consumer-no-eigen.log || { cat build/consumer-no-eigen.log; exit 1; }
rm -rf build/consumer-c-only
cmake -S tests/consumer/c_only -B build/consumer-c-only -DCMAKE_PREFIX_PATH="$PREFIX" -DCMAKE_DISABLE_FIND_PACKAGE_Eigen3=ON > /dev/null
cmake --build build/consumer-c-only -j2 > /dev/null
LD_LIBRARY_PATH="$PREFIX/lib" build/consumer-c-only/consumer_c
