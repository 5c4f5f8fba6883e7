#!/bin/sh
# Install gloved system-wide: venv in /opt/gloved, systemd unit, udev rules, config, group.
#   sudo deploy/install.sh [--studio]        from a checkout, onto this machine
#   deploy/install.sh --root DIR [--no-venv] into DIR only (a staging tree, an image; DESTDIR=DIR
#                                            works too): nothing outside DIR is touched, no
#                                            groupadd, udevadm or systemctl, no root needed
# Options:
#   --root DIR   install under DIR (paths below are then inside DIR)
#   --no-venv    install the unit, rules and config only (the Python package comes otherwise)
#   --studio     also install deploy/zenoh-studio.json5 as the service's credential (mode 0600,
#                read by systemd's LoadCredential=, docs/configuration.md "Access control")
# Environment: PREFIX (/opt/gloved), CONF_DIR (/etc/gloved), UNIT_DIR (/etc/systemd/system),
# UDEV_DIR (/etc/udev/rules.d), PYTHON (python3). The unit reads $CONF_DIR/gloved.toml.
# Re-running upgrades in place and keeps $CONF_DIR/gloved.toml and the saved profiles.
# Every file and folder this script creates is listed in $PREFIX/install-manifest, which
# deploy/uninstall.sh reads: it removes those and nothing else.
set -eu

PREFIX=${PREFIX:-/opt/gloved}
PYTHON=${PYTHON:-python3}
HERE=$(cd "$(dirname "$0")/.." && pwd)
UNIT_DIR=${UNIT_DIR:-/etc/systemd/system}
UDEV_DIR=${UDEV_DIR:-/etc/udev/rules.d}
CONF_DIR=${CONF_DIR:-/etc/gloved}
DEST=${DESTDIR:-}
VENV=1
STUDIO=0

die() {
    echo "install.sh: $*" >&2
    exit 2
}

while [ $# -gt 0 ]; do
    case $1 in
        --root) [ $# -ge 2 ] || die "--root needs a folder"; DEST=$2; shift 2 ;;
        --root=*) DEST=${1#--root=}; shift ;;
        --no-venv) VENV=0; shift ;;
        --studio) STUDIO=1; shift ;;
        -h|--help) sed -n '2,17p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) die "unknown option $1; fix: see $0 --help" ;;
    esac
done

for var in PREFIX UNIT_DIR UDEV_DIR CONF_DIR; do
    eval "value=\$$var"
    case $value in
        *[[:space:]]*) die "$var may not contain spaces, got '$value'" ;;
        /?*) ;;
        *) die "$var must be an absolute path, got '$value'" ;;
    esac
    [ "$value" != / ] || die "$var may not be /"
done
if [ -n "$DEST" ]; then
    mkdir -p "$DEST" || die "cannot create $DEST"
    DEST=$(cd "$DEST" && pwd)
    [ "$DEST" != / ] || DEST=
fi
HOST=1  # touch the running system (group, udev, systemd)?
[ -z "$DEST" ] || HOST=0

if [ "$HOST" = 1 ] && [ "$(id -u)" -ne 0 ] && [ -z "${GLOVED_INSTALL_UNPRIVILEGED:-}" ]; then
    echo "install.sh: run as root (sudo $0), or install into a folder with --root DIR" >&2
    exit 1
fi

# the manifest lives in $PREFIX: note which of its folders are new before making them
PREFIX_NEW=""
_d=$PREFIX
while [ "$_d" != / ] && [ ! -d "$DEST$_d" ]; do
    PREFIX_NEW="$_d $PREFIX_NEW"
    _d=$(dirname "$_d")
done
mkdir -p "$DEST$PREFIX"
MANIFEST="$DEST$PREFIX/install-manifest"
NEW_MANIFEST="$MANIFEST.new"
: > "$NEW_MANIFEST"
# entries of an earlier install stay owned by the installer (a re-run keeps them listed)
if [ -f "$MANIFEST" ]; then
    cat "$MANIFEST" >> "$NEW_MANIFEST"
fi
for _d in $PREFIX_NEW; do
    echo "dir $_d" >> "$NEW_MANIFEST"
done

record() {  # record KIND PATH (PATH without $DEST)
    grep -qxF "$1 $2" "$NEW_MANIFEST" || echo "$1 $2" >> "$NEW_MANIFEST"
}

make_dir() {  # make_dir PATH: create it (and missing parents), recording what was new
    _missing=""
    _d=$1
    while [ -n "$_d" ] && [ "$_d" != / ] && [ ! -d "$DEST$_d" ]; do
        _missing="$_d $_missing"
        _d=$(dirname "$_d")
    done
    for _d in $_missing; do
        mkdir -m 0755 "$DEST$_d"
        record dir "$_d"
    done
}

put() {  # put MODE SOURCE TARGET [KIND]
    make_dir "$(dirname "$3")"
    install -m "$1" "$2" "$DEST$3"
    record "${4:-file}" "$3"
}

echo "== group gloved (owner of glove devices)"
if [ "$HOST" = 0 ]; then
    echo "   (not created: --root; the unit's SupplementaryGroups= names it)"
elif ! getent group gloved >/dev/null; then
    if groupadd --system gloved; then
        record group gloved
    else
        echo "   could not create the group gloved" >&2
    fi
fi

if [ "$VENV" = 1 ]; then
    echo "== venv in $DEST$PREFIX"
    if [ ! -f "$DEST$PREFIX/pyvenv.cfg" ]; then
        "$PYTHON" -m venv "$DEST$PREFIX"
    fi
    record venv "$PREFIX"
    # the venv's own pip, as it came (no self-upgrade: what is installed stays what was tested)
    "$DEST$PREFIX/bin/python" -m pip install --quiet --disable-pip-version-check "$HERE"
fi

echo "== config in $DEST$CONF_DIR"
make_dir "$CONF_DIR"
if [ ! -e "$DEST$CONF_DIR/gloved.toml" ]; then
    put 0644 "$HERE/deploy/gloved.toml" "$CONF_DIR/gloved.toml" conf
    if [ "$STUDIO" = 1 ]; then  # the studio's Zenoh file, from the credential; no own listener
        sed -i -e 's|^listen = |# listen = |' \
            -e 's|^# config_file = .*|config_file = "/run/credentials/gloved.service/zenoh.json5"|' \
            "$DEST$CONF_DIR/gloved.toml"
    fi
else
    echo "   keeping the existing $CONF_DIR/gloved.toml (new example: $CONF_DIR/gloved.toml.example)"
fi
put 0644 "$HERE/deploy/gloved.toml" "$CONF_DIR/gloved.toml.example"
for f in zenoh-one-pc.json5 zenoh-studio.json5 zenohd-studio.json5; do
    put 0644 "$HERE/deploy/$f" "$CONF_DIR/$f.example"
done
if [ "$STUDIO" = 1 ]; then
    # holds the daemon's router password: root only; systemd hands the service its own copy
    make_dir "$CONF_DIR/credentials"
    chmod 0700 "$DEST$CONF_DIR/credentials"
    if [ ! -e "$DEST$CONF_DIR/credentials/zenoh-studio.json5" ]; then
        put 0600 "$HERE/deploy/zenoh-studio.json5" "$CONF_DIR/credentials/zenoh-studio.json5" conf
        echo "   set the router address and the password in $CONF_DIR/credentials/zenoh-studio.json5"
    fi
    chmod 0600 "$DEST$CONF_DIR/credentials/zenoh-studio.json5"
fi
if [ "$VENV" = 1 ]; then
    # the config as the service will read it: the credential where systemd will put it
    CHECK="$DEST$CONF_DIR/.gloved.toml.check"
    sed "s|/run/credentials/gloved.service/zenoh.json5|$DEST$CONF_DIR/credentials/zenoh-studio.json5|" \
        "$DEST$CONF_DIR/gloved.toml" > "$CHECK"
    # (from / so that the checkout's gloved/ folder does not shadow the installed package)
    if ! (cd / && "$DEST$PREFIX/bin/python" -c \
        "import sys; from gloved.daemon import config; config.load(sys.argv[1])" "$CHECK"); then
        rm -f "$CHECK"
        die "$CONF_DIR/gloved.toml is not a valid config (above: what to fix)"
    fi
    rm -f "$CHECK"
fi

echo "== udev rules in $DEST$UDEV_DIR"
put 0644 "$HERE/deploy/70-gloved.rules" "$UDEV_DIR/70-gloved.rules"
if [ "$HOST" = 1 ] && command -v udevadm >/dev/null; then
    udevadm control --reload-rules || true
    udevadm trigger --subsystem-match=tty --subsystem-match=hidraw --subsystem-match=usb || true
fi

echo "== systemd unit in $DEST$UNIT_DIR"
make_dir "$UNIT_DIR"
sed -e "s|/opt/gloved/bin/gloved|$PREFIX/bin/gloved|" \
    -e "s|--config /etc/gloved/gloved.toml|--config $CONF_DIR/gloved.toml|" \
    "$HERE/systemd/gloved.service" > "$DEST$UNIT_DIR/gloved.service"
chmod 0644 "$DEST$UNIT_DIR/gloved.service"
record file "$UNIT_DIR/gloved.service"
if [ "$STUDIO" = 1 ]; then
    make_dir "$UNIT_DIR/gloved.service.d"
    printf '%s\n' "# written by deploy/install.sh --studio: the studio's Zenoh config (it holds" \
        "# the daemon's password) as a credential only the service can read" \
        "[Service]" \
        "LoadCredential=zenoh.json5:$CONF_DIR/credentials/zenoh-studio.json5" \
        > "$DEST$UNIT_DIR/gloved.service.d/studio.conf"
    chmod 0644 "$DEST$UNIT_DIR/gloved.service.d/studio.conf"
    record file "$UNIT_DIR/gloved.service.d/studio.conf"
fi
mv "$NEW_MANIFEST" "$MANIFEST"
if [ "$HOST" = 1 ] && command -v systemctl >/dev/null && [ -d /run/systemd/system ]; then
    systemctl daemon-reload
    systemctl enable --now gloved.service
    systemctl --no-pager status gloved.service || true
fi

if [ "$HOST" = 1 ]; then
    echo "gloved installed. Let a desktop user run glovectl on gloves directly: usermod -aG gloved USER"
    echo "Status: $PREFIX/bin/glovectl status    Logs: journalctl -u gloved -f"
else
    echo "gloved installed into $DEST (manifest: $PREFIX/install-manifest there)"
fi
