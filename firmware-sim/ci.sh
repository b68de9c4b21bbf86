#!/usr/bin/env bash
# Cross-target CI for firmware-sim: installs what the firmware needs (idempotent), builds the firmware images and
# runs the host-versus-emulator comparison tests, then prints the cost and footprint table.
#
#   bash firmware-sim/ci.sh            # install if missing, test, report
#   bash firmware-sim/ci.sh --install  # only install
#
# With CI=true a missing QEMU (after the install attempt) is a failure; otherwise the tests skip with a message.
set -euo pipefail
cd "$(dirname "$0")/.."

SUDO=""
if [ "$(id -u)" != 0 ]; then SUDO="sudo"; fi

log() { echo "[firmware-sim/ci] $*"; }

install_rust_bits() {
    local have
    have="$(rustup target list --installed)"
    for t in thumbv7em-none-eabihf riscv32imac-unknown-none-elf; do
        if ! grep -qx "$t" <<<"$have"; then
            log "rustup target add $t"
            rustup target add "$t"
        fi
    done
    if ! rustup component list --installed | grep -q '^llvm-tools'; then
        log "rustup component add llvm-tools"
        rustup component add llvm-tools
    fi
}

# QEMU from bookworm-backports: bookworm's own qemu-system-arm (7.2) would remove the preinstalled qemu-utils 10.0
# from backports. The suite is added to the machine's existing Debian source (same URIs).
install_qemu() {
    if command -v qemu-system-arm >/dev/null && command -v qemu-system-riscv32 >/dev/null; then
        return 0
    fi
    if ! command -v apt-get >/dev/null; then
        log "no apt-get: install qemu-system-arm and qemu-system-riscv32 by hand"
        return 1
    fi
    local src=/etc/apt/sources.list.d/debian.sources
    if ! grep -rqs 'bookworm-backports' /etc/apt/sources.list /etc/apt/sources.list.d/; then
        if [ -f "$src" ] && grep -q '^Suites:.*\bbookworm\b' "$src"; then
            log "adding bookworm-backports to $src"
            # Only the entry whose suites include plain `bookworm` (not bookworm-security).
            $SUDO sed -i -E '/^Suites:.*(^|[[:space:]])bookworm([[:space:]]|$)/ s/$/ bookworm-backports/' "$src"
        else
            local uri
            uri="$(grep -rhoE 'https?://[^ ]*/debian/?( |$)' /etc/apt/sources.list /etc/apt/sources.list.d/ 2>/dev/null | head -n1 | tr -d ' ')"
            uri="${uri:-http://deb.debian.org/debian}"
            log "adding bookworm-backports ($uri) in /etc/apt/sources.list.d/bookworm-backports.sources"
            printf 'Types: deb\nURIs: %s\nSuites: bookworm-backports\nComponents: main\nSigned-By: /usr/share/keyrings/debian-archive-keyring.gpg\n' \
                "$uri" | $SUDO tee /etc/apt/sources.list.d/bookworm-backports.sources >/dev/null
        fi
    fi
    log "installing qemu-system-arm qemu-system-riscv from bookworm-backports"
    $SUDO apt-get update -qq
    $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends -t bookworm-backports \
        qemu-system-arm qemu-system-riscv
}

install_rust_bits
install_qemu || log "QEMU install failed"

have_qemu() { command -v qemu-system-arm >/dev/null && command -v qemu-system-riscv32 >/dev/null; }
if ! have_qemu; then
    if [ "${CI:-}" = "true" ] || [ "${CI:-}" = "1" ]; then
        log "FAIL: CI=true and qemu-system-arm / qemu-system-riscv32 are missing after the install attempt"
        exit 1
    fi
    log "QEMU missing: the cross-target tests will skip"
fi
if [ "${1:-}" = "--install" ]; then exit 0; fi

# Lint the crates outside the workspace (the loop shared with the images, and both images).
log "clippy: fw-common (host) and both firmware images"
(cd firmware-sim/targets/fw-common && cargo clippy --quiet --target-dir ../target --all-targets -- -D warnings)
# The suite the images lint with (written again every time: its format follows the loop's).
cargo run --quiet -p firmware-sim --release -- gen
for t in cortex-m4f rv32; do
    (cd "firmware-sim/targets/$t" && cargo clippy --quiet --release -- -D warnings)
done

# The comparison: builds both images with every test stream built in, runs them under QEMU, compares bit for bit.
log "cross-target tests"
cargo test -p firmware-sim --release
cargo test -p consistency-tests --release --test cross_target

if have_qemu; then
    log "cost and footprint"
    cargo run --quiet -p firmware-sim --release -- cost
fi
