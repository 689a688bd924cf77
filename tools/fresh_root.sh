#!/usr/bin/env bash
# The proof of README's two commands on a bare Debian 12: makes a debootstrap minbase
# bookworm root in a temporary folder, clones this repository's HEAD into it with
# ../shared beside it (read-only, as CI lays it), and runs `bash .ci/run` in it by
# chroot with CI=true and no standard input. Then checks that the clone is clean
# (`git status --porcelain` empty) and prints each command's time and apt download.
#
#   sudo bash tools/fresh_root.sh [--blas openblas|reference|both] [--keep] [--step CMD]
#
# --blas sets the root's libblas.so.3 alternative before .ci/run: `openblas` installs
# libopenblas0-pthread first (what a bare root ends up with once anything pulls in
# OpenBLAS: the alternative's priority 100 against the reference BLAS's 10);
# `reference` installs libblas3/liblapack3 and pins them in manual mode, so no later
# install moves it. `both` (the default) runs the two roots one after the other.
# --step runs CMD instead of .ci/run (e.g. 'bash tools/quickstart.sh --setup').
# --keep leaves the roots (and their logs) in place. Only committed work is cloned.
# Needs root (debootstrap, chroot, mounts) and the Debian archive the host's apt uses.
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
ROOT=$(cd "$HERE/.." && pwd)
blas=both keep=0 step="bash .ci/run"
while (($#)); do
  case $1 in
    --blas) blas=${2:?--blas needs openblas, reference or both}; shift ;;
    --keep) keep=1 ;;
    --step) step=${2:?--step needs a command}; shift ;;
    *) echo "usage: $0 [--blas openblas|reference|both] [--keep] [--step CMD]" >&2; exit 2 ;;
  esac
  shift
done
case $blas in
  openblas | reference) modes=("$blas") ;;
  both) modes=(openblas reference) ;;
  *) echo "fresh_root.sh: --blas must be openblas, reference or both, not '${blas//[^[:alnum:]_.-]/?}'" >&2; exit 2 ;;
esac
[[ $(id -u) == 0 ]] || { echo "fresh_root.sh: needs root (debootstrap, chroot)" >&2; exit 2; }
[[ -d $ROOT/../shared ]] || { echo "fresh_root.sh: no ../shared beside $ROOT" >&2; exit 2; }
source "$ROOT/tools/packages.sh"
need_packages debootstrap git

# The host's Debian archive (the first deb URI its apt lists).
mirror=$(cat /etc/apt/sources.list.d/*.sources /etc/apt/sources.list 2> /dev/null |
  grep -E '^(URIs:|deb )' | head -n 1 | awk '{print $2}' || true)
[[ -n $mirror ]] || { echo "fresh_root.sh: no Debian archive in the host's apt sources" >&2; exit 2; }

work=$(mktemp -d "${TMPDIR:-/var/tmp}/imutext-fresh.XXXXXX")
mounted=()
# shellcheck disable=SC2317  # run by the trap
cleanup() {
  for ((i = ${#mounted[@]} - 1; i >= 0; i--)); do umount -l "${mounted[i]}" 2> /dev/null || true; done
  if [[ $keep == 0 ]]; then rm -rf "$work"; else echo "== kept $work"; fi
}
trap cleanup EXIT

echo "== debootstrap --variant=minbase bookworm ($work/base)"
t0=$SECONDS
debootstrap --variant=minbase bookworm "$work/base" "$mirror" > "$work/debootstrap.log" 2>&1 ||
  { tail -n 20 "$work/debootstrap.log"; exit 1; }
echo "   $((SECONDS - t0)) s"

run_root() {  # mode
  local mode=$1 r=$work/root-$1 rc=0
  cp -a "$work/base" "$r"
  for m in proc sys dev dev/pts; do
    mount --bind "/$m" "$r/$m"
    mounted+=("$r/$m")
  done
  cp /etc/resolv.conf "$r/etc/resolv.conf"
  # A host behind a TLS-intercepting proxy names its CA bundle in NODE_EXTRA_CA_CERTS
  # (apt, pip and git here go through plain HTTP or the Debian archive; npm does not).
  # The root gets a copy under its own name, so the root's ca-certificates package,
  # installed later by command 1, cannot overwrite it.
  local node_ca=
  if [[ -n ${NODE_EXTRA_CA_CERTS:-} && -r $NODE_EXTRA_CA_CERTS ]]; then
    cp "$NODE_EXTRA_CA_CERTS" "$r/etc/imutext-host-ca.crt"
    node_ca=/etc/imutext-host-ca.crt
  fi
  mkdir -p "$r/work"
  git clone -q "$ROOT" "$r/work/imutext"
  # what this run proves: the commit it cloned (HEAD may move while it runs)
  echo "== [$mode] cloned $(git -C "$r/work/imutext" -c safe.directory='*' log -1 --format='%h %s' | cut -c1-100)"
  cp -a "$ROOT/../shared" "$r/work/shared"
  chmod -R a-w "$r/work/shared"
  local pkgs=(libopenblas0-pthread)
  [[ $mode == reference ]] && pkgs=(libblas3 liblapack3)
  echo "== [$mode] apt-get install ${pkgs[*]} (the libblas.so.3 alternative)"
  chroot "$r" /usr/bin/env -i PATH=/usr/sbin:/usr/bin:/sbin:/bin HOME=/root DEBIAN_FRONTEND=noninteractive \
    bash -c "apt-get update -q > /dev/null && apt-get install -y -q --no-install-recommends ${pkgs[*]} > /dev/null"
  if [[ $mode == reference ]]; then
    chroot "$r" update-alternatives --set libblas.so.3-x86_64-linux-gnu /usr/lib/x86_64-linux-gnu/blas/libblas.so.3
    chroot "$r" update-alternatives --set liblapack.so.3-x86_64-linux-gnu /usr/lib/x86_64-linux-gnu/lapack/liblapack.so.3
  fi
  echo "   libblas.so.3 -> $(chroot "$r" readlink -f /usr/lib/x86_64-linux-gnu/libblas.so.3)"
  echo "== [$mode] $step (log: $r/ci.log)"
  local t1=$SECONDS
  # The machine's environment as CI has it (OPENBLAS_* among it), CI=true, no stdin.
  chroot "$r" /usr/bin/env -i PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
    HOME=/root LANG=C.UTF-8 CI=true ${OPENBLAS_CORETYPE:+OPENBLAS_CORETYPE=$OPENBLAS_CORETYPE} \
    ${OPENBLAS_L2_SIZE:+OPENBLAS_L2_SIZE=$OPENBLAS_L2_SIZE} ${node_ca:+NODE_EXTRA_CA_CERTS=$node_ca} \
    bash -c "cd /work/imutext && $step" > "$r/ci.log" 2>&1 < /dev/null || rc=$?
  local took=$((SECONDS - t1))
  echo "== [$mode] rc=$rc in $took s; the last lines:"
  grep -E '^== ci:|tests passed|tests failed|^OK|^FAILED|PASSED|Need to get|SELF-CHECK|regeneration' "$r/ci.log" | tail -n 40
  tail -n 5 "$r/ci.log"
  local dirty
  # A --step that installs no git leaves the root without one: check from the host.
  if ! dirty=$(git -C "$r/work/imutext" -c safe.directory='*' status --porcelain); then
    echo "== [$mode] cannot check the clone (git status failed)"
    [[ $rc == 0 ]] && rc=1
  elif [[ -n $dirty ]]; then
    echo "== [$mode] the clone is not clean afterwards:"; echo "$dirty"
    [[ $rc == 0 ]] && rc=1
  else
    echo "== [$mode] git status clean"
  fi
  echo "fresh_root: blas=$mode rc=$rc seconds=$took"
  return "$rc"
}

status=0
for mode in "${modes[@]}"; do run_root "$mode" || status=1; done
exit $status
