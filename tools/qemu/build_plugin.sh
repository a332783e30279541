#!/bin/sh
# Build the instruction-counting QEMU plugin (tools/qemu/insn_count.c) against the qemu-plugin.h of
# the installed qemu-system-arm. Debian ships no plugin header, so it is taken from Debian's QEMU
# source package of the same version (apt-get source --download-only; ~23 MB, once per build dir).
# A deb-src entry is added as a private list (/etc/apt/sources.list.d/lineloc-deb-src.sources) only
# when apt has none. Usage: tools/qemu/build_plugin.sh OUTDIR [PLUGIN]   -> OUTDIR/libPLUGIN.so
# (PLUGIN insn_count, the default, or insn_prof: tools/qemu/PLUGIN.c with plugin_args.c)
set -eu
out=${1:?usage: build_plugin.sh OUTDIR [insn_count|insn_prof]}
here=$(cd "$(dirname "$0")" && pwd)
mkdir -p "$out"
out=$(cd "$out" && pwd)
hdr="$out/qemu-include/qemu-plugin.h"
if [ ! -f "$hdr" ]; then
    ver=$(dpkg-query -W -f='${source:Version}' qemu-system-arm 2>/dev/null || true)
    [ -n "$ver" ] || { echo "error: qemu-system-arm is not installed (dpkg)" >&2; exit 1; }
    SUDO=""; [ "$(id -u)" = 0 ] || SUDO="sudo"
    src="$out/qemu-src"
    mkdir -p "$src"
    if ! (cd "$src" && apt-get source --download-only "qemu=$ver" >/dev/null 2>&1); then
        if ! grep -rqsE '^(Types:.*deb-src|deb-src )' /etc/apt/sources.list /etc/apt/sources.list.d/; then
            echo "  adding a deb-src list: /etc/apt/sources.list.d/lineloc-deb-src.sources" >&2
            $SUDO tee /etc/apt/sources.list.d/lineloc-deb-src.sources >/dev/null <<'SRC'
# added by lineloc tools/qemu/build_plugin.sh: source packages only (qemu-plugin.h)
Types: deb-src
URIs: http://deb.debian.org/debian
Suites: bookworm bookworm-updates
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg

Types: deb-src
URIs: http://deb.debian.org/debian-security
Suites: bookworm-security
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg
SRC
        fi
        $SUDO apt-get update -qq
        (cd "$src" && apt-get source --download-only "qemu=$ver")
    fi
    orig=$(ls "$src"/qemu_*.orig.tar.* | head -1)
    member=$(tar tf "$orig" | grep '/include/qemu/qemu-plugin.h$' | head -1)
    [ -n "$member" ] || { echo "error: no qemu-plugin.h in $orig" >&2; exit 1; }
    mkdir -p "$out/qemu-include"
    tar xf "$orig" -O "$member" > "$hdr.tmp" && mv "$hdr.tmp" "$hdr"
fi
# the plugins' shared argument parsing: tools/qemu/plugin_args.c
name=${2:-insn_count}
case "$name" in insn_count|insn_prof) ;; *) echo "error: no plugin '$name'" >&2; exit 1;; esac
${CC:-gcc} -std=c11 -O2 -Wall -Wextra -Werror -fPIC -shared -I"$out/qemu-include" \
    "$here/$name.c" "$here/plugin_args.c" -o "$out/lib$name.so"
echo "  built $out/lib$name.so"
