#!/usr/bin/env bash
# Installs every Debian 12 package clearance builds, tests and runs with.
# Returns at once when all of them are already installed.
set -euo pipefail

packages=(
  build-essential cmake pkg-config
  clang-format       # scripts/format.sh, checked by scripts/test.sh
  libeigen3-dev
  libompl-dev
  libfcl-dev
  liboctomap-dev
  libnlopt-dev libnlopt-cxx-dev
  liburdfdom-dev libtinyxml-dev
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler
  libgtest-dev libgmock-dev
  libpng-dev
  libsqlite3-dev
  libyaml-cpp-dev
  libarchive-dev
  libcli11-dev       # the CLI's command lines (CLI11)
  openssl
  python3 python3-grpcio python3-protobuf
  python3-venv python3-pip python3-setuptools  # the pip-installed client's test
  libjs-three        # three.js for `clearance view`, served from /usr/share/javascript/three
  python3-matplotlib # scripts/plot-bench.py
)

# --fuzz: also clang and its sanitizer/libFuzzer runtimes (scripts/fuzz.sh, the sanitizer pass).
# --browser: also Chromium, for the viewer's browser test and scripts/view-demo.sh --screenshot.
for option in "$@"; do
  case "$option" in
    --fuzz) packages+=(clang-14 libclang-rt-14-dev) ;;
    --browser) packages+=(chromium) ;;
    *) echo "install-deps: unknown option $option (--fuzz, --browser)" >&2; exit 2 ;;
  esac
done

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi

echo "install-deps: installing ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  SUDO="sudo"
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
