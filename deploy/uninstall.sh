#!/bin/sh
# Remove what deploy/install.sh installed, as listed in its manifest ($PREFIX/install-manifest),
# and nothing else. Keeps the config and the saved calibration profiles unless PURGE=1.
#   sudo deploy/uninstall.sh              from this machine
#   deploy/uninstall.sh --root DIR        from a tree installed with install.sh --root DIR
# Environment: PREFIX (/opt/gloved: where the manifest is), STATE_DIR (/var/lib/gloved: the
# unit's StateDirectory, with systemd's /var/lib/private/gloved behind it), PURGE=1 (also the
# config files install.sh wrote, the profiles and the group it created).
set -eu

PREFIX=${PREFIX:-/opt/gloved}
STATE_DIR=${STATE_DIR:-/var/lib/gloved}
DEST=${DESTDIR:-}

die() {
    echo "uninstall.sh: $*" >&2
    exit 2
}

while [ $# -gt 0 ]; do
    case $1 in
        --root) [ $# -ge 2 ] || die "--root needs a folder"; DEST=$2; shift 2 ;;
        --root=*) DEST=${1#--root=}; shift ;;
        -h|--help) sed -n '2,9p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) die "unknown option $1; fix: see $0 --help" ;;
    esac
done
for var in PREFIX STATE_DIR; do
    eval "value=\$$var"
    case $value in
        *[[:space:]]*) die "$var may not contain spaces, got '$value'" ;;
        /?*) ;;
        *) die "$var must be an absolute path, got '$value'" ;;
    esac
    [ "$value" != / ] || die "$var may not be /"
done
if [ -n "$DEST" ]; then
    [ -d "$DEST" ] || die "no folder $DEST"
    DEST=$(cd "$DEST" && pwd)
    [ "$DEST" != / ] || DEST=
fi
HOST=1
[ -z "$DEST" ] || HOST=0

MANIFEST="$DEST$PREFIX/install-manifest"
[ -f "$MANIFEST" ] || die "no manifest $MANIFEST: nothing removed (set PREFIX, or --root, to \
where install.sh installed gloved)"

if [ "$HOST" = 1 ] && [ "$(id -u)" -ne 0 ] && [ -z "${GLOVED_INSTALL_UNPRIVILEGED:-}" ]; then
    echo "uninstall.sh: run as root (sudo $0)" >&2
    exit 1
fi

if [ "$HOST" = 1 ] && command -v systemctl >/dev/null && [ -d /run/systemd/system ]; then
    systemctl disable --now gloved.service 2>/dev/null || true
fi

ENTRIES=$(cat "$MANIFEST")
kept=""
# files first (config files only with PURGE), then the venv, then folders, deepest first
echo "$ENTRIES" | while read -r kind path; do
    case $kind in
        file) rm -f "$DEST$path" ;;
        conf) [ "${PURGE:-0}" != 1 ] || rm -f "$DEST$path" ;;
    esac
done
for path in $(echo "$ENTRIES" | awk '$1 == "conf" { print $2 }'); do
    [ ! -e "$DEST$path" ] || kept="$kept $path"
done
for path in $(echo "$ENTRIES" | awk '$1 == "venv" { print $2 }'); do
    # only a folder that really is a venv, and only the venv's own parts
    if [ -f "$DEST$path/pyvenv.cfg" ]; then
        for sub in bin include lib lib64 share pyvenv.cfg; do
            if [ -L "$DEST$path/$sub" ] || [ -f "$DEST$path/$sub" ]; then
                rm -f "$DEST$path/$sub"
            elif [ -d "$DEST$path/$sub" ]; then
                rm -rf "$DEST$path/$sub"
            fi
        done
    fi
done
if [ "${PURGE:-0}" = 1 ]; then
    rm -f "$MANIFEST"
else  # what is kept stays listed, so that a later PURGE=1 run can still remove it
    echo "$ENTRIES" | while read -r kind path; do
        case $kind in
            conf) [ ! -e "$DEST$path" ] || echo "$kind $path" ;;
            dir|group) echo "$kind $path" ;;
        esac
    done > "$MANIFEST"
fi
# folders install.sh created, children before parents; only empty ones (anything else in them
# is someone else's)
for path in $(echo "$ENTRIES" | awk '$1 == "dir" { print $2 }' | sort -r); do
    [ ! -d "$DEST$path" ] || rmdir "$DEST$path" 2>/dev/null || kept="$kept $path"
done
if [ "${PURGE:-0}" != 1 ]; then  # drop the folders that are gone from the kept manifest
    grep -v '^dir ' "$MANIFEST" > "$MANIFEST.tmp" || true
    echo "$ENTRIES" | awk '$1 == "dir" { print $2 }' | while read -r path; do
        [ ! -d "$DEST$path" ] || echo "dir $path"
    done >> "$MANIFEST.tmp"
    mv "$MANIFEST.tmp" "$MANIFEST"
fi

if [ "$HOST" = 1 ]; then
    if command -v systemctl >/dev/null && [ -d /run/systemd/system ]; then
        systemctl daemon-reload
    fi
    if command -v udevadm >/dev/null; then
        udevadm control --reload-rules || true
    fi
fi
if [ "${PURGE:-0}" = 1 ]; then
    # the profiles: the unit's StateDirectory (systemd keeps a DynamicUser's under private/)
    rm -rf "${DEST}${STATE_DIR:?}"
    rm -rf "$DEST$(dirname "$STATE_DIR")/private/$(basename "$STATE_DIR")"
    if [ "$HOST" = 1 ] && echo "$ENTRIES" | grep -qx "group gloved" \
        && getent group gloved >/dev/null; then
        groupdel gloved || true
    fi
    echo "gloved removed, with the config install.sh wrote, the profiles and the group it made"
else
    echo "gloved removed; kept the config and the profiles (PURGE=1 removes them)"
fi
if [ -n "$kept" ]; then
    echo "kept (not empty, or yours):$kept"
fi
