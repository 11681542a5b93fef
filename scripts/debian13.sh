#!/usr/bin/env bash
# Runs a command in a Debian 13 (trixie) root, with this repository read-only at /recad.
#
#   bash scripts/debian13.sh [COMMAND [ARG...]]        (as root; COMMAND defaults to bash)
#
# Why: Blender 5.1 and later run Python 3.13 (bpy 5.1+ has cp313 wheels only), which Debian 12
# lacks. Trixie has Python 3.13 and a real `blender` executable (4.3.2, built on that Python),
# so the root has both: /usr/bin/blender and the venv /opt/v313 with bpy 5.3.1, numpy 2, and
# recad's base dependencies and its test, step and fusion360 extras, as pyproject.toml pins
# them. The recipe is shared/notes/python313-and-a-real-blender.md.
#
# The root is made at ${RECAD_DEBIAN13:-/var/tmp/recad-debian13} (about 5 GB, outside the
# repository) on first use and reused: a phase already done is skipped, and the venv is made
# anew only when its requirements change. COMMAND runs in /recad with a clean
# environment (the host's PIP_* variables would pass through chroot) and writes only outside
# /recad: /tmp, or /out, where $RECAD_DEBIAN13_OUT (a host folder) is mounted when set.
# ../shared, when it is there, is mounted read-only at /shared (the tests' data). Everything
# mounted is unmounted on exit, after a failure too; runs wait for each other (a lock).
# Each phase's seconds go to stderr. The exit status is COMMAND's, 1 when making the root
# failed, and 77 when this machine cannot make it (not root, no apt or debootstrap, no network).
# RECAD_DEBIAN_MIRROR overrides the Debian mirror (default: the one this machine's apt uses).
set -euo pipefail

ROOT=${RECAD_DEBIAN13:-/var/tmp/recad-debian13}
REPO=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
VENV=/opt/v313
BPY=bpy==5.3.1  # the newest bpy module; 5.1 to 5.3 are cp313 only
# Blender, numpy for its Python (Blender ships numpy, Debian's does not), and the X and EGL
# libraries that the bpy module and a background render load
PACKAGES=(blender python3-numpy libsm6 libxt6t64 libegl1 libegl-mesa0)

say() { echo "debian13: $*" >&2; }
die() { say "error: $*"; exit 1; }
cannot() { say "cannot run here: $*"; exit 77; }
now() { date +%s.%N; }
took() { say "$1 $(awk -v a="$2" -v b="$(now)" 'BEGIN { printf "%.1f", b - a }')s"; }

[[ $(id -u) == 0 ]] || cannot "must run as root (debootstrap, chroot and mount need it)"
for tool in chroot flock mount timeout; do command -v $tool >/dev/null || cannot "no $tool"; done

mkdir -p "$(dirname "$ROOT")"
exec 9>"$ROOT.lock"
flock 9  # the runs share the mount points

# What is mounted under the root, deepest first (also what a killed run left behind).
mounted() { awk -v r="$ROOT/" 'index($2, r) == 1 { print $2 }' /proc/self/mounts | sort -r; }
unmount_all() {
  local m
  for m in $(mounted); do umount "$m" 2>/dev/null || umount -l "$m" || say "could not unmount $m"; done
}
unmount_all
trap unmount_all EXIT
trap 'exit 129' HUP
trap 'exit 130' INT
trap 'exit 143' TERM

mirror() {  # the Debian mirror this machine's apt uses (it has trixie too)
  local uri
  uri=$(awk '/^URIs:/ { print $2; exit }' /etc/apt/sources.list.d/debian.sources 2>/dev/null || true)
  [[ -n $uri ]] || uri=$(awk '$1 == "deb" && $2 !~ /security/ { print $2; exit }' /etc/apt/sources.list 2>/dev/null || true)
  echo "${RECAD_DEBIAN_MIRROR:-${uri:-http://deb.debian.org/debian}}"
}

reachable() { timeout 10 bash -c "exec 3<>/dev/tcp/$1/$2" 2>/dev/null; }
online=
need_network() {  # once, before the first phase that downloads
  [[ -z $online ]] || return 0
  local url host port
  url=$(mirror)
  host=${url#*://}; host=${host%%/*}; host=${host%%:*}
  port=80; [[ $url != https:* ]] || port=443
  reachable "$host" "$port" || cannot "no network to the Debian mirror $url"
  reachable pypi.org 443 || cannot "no network to the package registry (pypi.org)"
  online=1
}

in_root() {
  chroot "$ROOT" /usr/bin/env -i HOME=/root LANG=C.UTF-8 TERM="${TERM:-dumb}" DEBIAN_FRONTEND=noninteractive \
    PYTHONDONTWRITEBYTECODE=1 PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin "$@"
}

# 1. The base system, into a side folder first, so that a failed debootstrap leaves no half root.
if [[ ! -x $ROOT/usr/bin/python3 ]]; then
  t=$(now)
  if ! command -v debootstrap >/dev/null; then
    command -v apt-get >/dev/null || cannot "no debootstrap, and no apt-get to install it"
    need_network
    { apt-get update -qq && apt-get install -y -qq debootstrap >/dev/null; } || die "apt-get install debootstrap failed"
  fi
  need_network
  rm -rf "$ROOT.part"
  debootstrap --variant=minbase --include=python3,python3-venv,python3-pip trixie "$ROOT.part" "$(mirror)" \
    >"$ROOT.debootstrap.log" 2>&1 || die "debootstrap trixie from $(mirror) failed; see $ROOT.debootstrap.log"
  [[ -z $(mounted) ]] || die "cannot replace $ROOT: something is still mounted in it"
  rm -rf "$ROOT" && mv "$ROOT.part" "$ROOT"
  took "debootstrap" "$t"
fi

# 2. What every run needs: name resolution, the host's CA bundle (without it pip finds no
#    versions), /proc (Blender wants it), /dev, and the folders.
cp /etc/resolv.conf "$ROOT/etc/resolv.conf"
mkdir -p "$ROOT/etc/ssl/certs"
cp /etc/ssl/certs/ca-certificates.crt "$ROOT/etc/ssl/certs/"
mount -t proc proc "$ROOT/proc"
mount --bind /dev "$ROOT/dev"
mount -t tmpfs -o mode=1777 shm "$ROOT/dev/shm"
bind() {  # HOST_FOLDER IN_ROOT [ro]
  mkdir -p "$ROOT$2"
  mount --bind "$1" "$ROOT$2"
  [[ ${3:-} != ro ]] || mount -o remount,bind,ro "$ROOT$2"
}
bind "$REPO" /recad ro
[[ ! -d $REPO/../shared ]] || bind "$REPO/../shared" /shared ro
[[ -z ${RECAD_DEBIAN13_OUT:-} ]] || bind "$RECAD_DEBIAN13_OUT" /out

# 3. Debian's Blender (4.3.2, on Python 3.13; it has no numpy of its own).
if ! in_root dpkg-query -W "${PACKAGES[@]}" >/dev/null 2>&1; then
  t=$(now)
  need_network
  { in_root apt-get update -qq && in_root apt-get install -y -qq "${PACKAGES[@]}"; } >"$ROOT.apt.log" 2>&1 \
    || die "apt-get install ${PACKAGES[*]} failed in $ROOT; see $ROOT.apt.log"
  took "apt-get install ${PACKAGES[*]}" "$t"
fi

# 4. The venv, with the requirements read from pyproject.toml; made anew when they change, so
#    that it holds nothing they no longer ask for.
requirements=$(in_root python3 -c '
import sys, tomllib
project = tomllib.load(open("/recad/pyproject.toml", "rb"))["project"]
extras = project["optional-dependencies"]
print("\n".join([sys.argv[1], *project["dependencies"], *extras["test"], *extras["step"], *extras["fusion360"]]))' "$BPY")
if [[ $(cat "$ROOT$VENV/requirements.txt" 2>/dev/null) != "$requirements" ]]; then
  t=$(now)
  need_network
  rm -rf "$ROOT$VENV"
  in_root python3 -m venv "$VENV"
  printf '%s\n' "$requirements" >"$ROOT$VENV/requirements.in"
  in_root "$VENV/bin/pip" install --quiet --disable-pip-version-check -r "$VENV/requirements.in" \
    || die "pip could not install $VENV's requirements"
  mv "$ROOT$VENV/requirements.in" "$ROOT$VENV/requirements.txt"
  took "venv $VENV" "$t"
fi

# 5. The command.
t=$(now)
status=0
in_root /bin/sh -c 'cd /recad && exec "$@"' sh "${@:-bash}" || status=$?
took "command (exit $status)" "$t"
exit "$status"
