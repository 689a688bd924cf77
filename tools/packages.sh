# shellcheck shell=bash
# Sourced, not run. Each entry script installs, on first use, the Debian 12 packages it
# needs and no more (docs/install.md): command 1 what building and the main job need,
# command 2 the test tooling, the sanitizer, fuzz, ARM64 and benchmark scripts theirs.
#   need_packages PKG...   installs the missing ones (without recommends: a batch
#                          machine needs none of the desktop packages Blender's pull in)
#   need_arch ARCH         adds a dpkg architecture (multiarch libraries of a cross build)
# As root, or through sudo.
_imutext_sudo=; [[ $(id -u) -ne 0 ]] && _imutext_sudo=sudo
_imutext_apt_updated=0

_imutext_installed() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q "install ok installed"; }

need_packages() {
  local missing=() p
  for p in "$@"; do _imutext_installed "$p" || missing+=("$p"); done
  ((${#missing[@]})) || return 0
  echo "== apt-get install ${missing[*]}"
  if [[ $_imutext_apt_updated == 0 ]]; then
    $_imutext_sudo apt-get update -q
    _imutext_apt_updated=1
  fi
  DEBIAN_FRONTEND=noninteractive $_imutext_sudo apt-get install -y -q --no-install-recommends "${missing[@]}"
}

need_arch() {
  dpkg --print-foreign-architectures | grep -qx "$1" && return 0
  echo "== dpkg --add-architecture $1"
  $_imutext_sudo dpkg --add-architecture "$1"
  _imutext_apt_updated=0  # the new architecture's lists are not fetched yet
}

# What building the library and the CLI, and making and checking the base model files
# (the PyTorch reference on the reference BLAS, tools/reference/python.sh), need.
IMUTEXT_BUILD_PACKAGES=(build-essential cmake ninja-build pkg-config git ca-certificates
  libeigen3-dev libxsimd-dev nlohmann-json3-dev zlib1g-dev
  python3-torch python3-numpy libblas3 liblapack3)
