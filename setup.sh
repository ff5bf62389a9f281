#!/usr/bin/env bash
# Sets up everything the project needs, idempotently:
#   1. the system part: a Vulkan driver SAPIEN can render with (Mesa >= 25 lavapipe on
#      machines without an NVIDIA driver), and headless Chromium, in which the tests open a
#      run's web page,
#   2. a local virtual environment in .venv with the pinned Python dependencies and this
#      project installed in editable mode.
# A second run finds its stamp and returns in seconds.  FORCE=1 ./setup.sh reinstalls.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$here"
venv="$here/.venv"
python="${PYTHON:-python3}"
stamp="$venv/.setup-stamp"

say() { printf 'setup: %s\n' "$*" >&2; }

# ----------------------------------------------------------------------------- system part
mesa_version() {
    dpkg-query -W -f='${Version}' mesa-vulkan-drivers 2>/dev/null | sed -E 's/^[0-9]+://; s/[^0-9.].*$//'
}

mesa_ok() {
    local v; v="$(mesa_version)"
    [ -n "$v" ] && [ "${v%%.*}" -ge 25 ] 2>/dev/null
}

ensure_vulkan() {
    if command -v nvidia-smi >/dev/null 2>&1 && nvidia-smi >/dev/null 2>&1; then
        return 0  # the NVIDIA driver brings its own Vulkan ICD
    fi
    if mesa_ok; then
        return 0
    fi
    if ! command -v apt-get >/dev/null 2>&1; then
        say "WARNING: no NVIDIA driver and no Mesa >= 25 Vulkan driver found, and this is not a"
        say "Debian-like system. Install Mesa >= 25 (lavapipe) yourself; SAPIEN cannot render without it."
        return 0
    fi
    local codename=""
    [ -r /etc/os-release ] && codename="$(. /etc/os-release && echo "${VERSION_CODENAME:-}")"
    if [ "$(id -u)" -ne 0 ]; then
        say "WARNING: SAPIEN needs a Vulkan driver: no NVIDIA driver and no Mesa >= 25 found."
        if [ "$codename" = "bookworm" ]; then
            say "  As root run: echo 'deb http://deb.debian.org/debian bookworm-backports main' > /etc/apt/sources.list.d/bookworm-backports.list"
            say "               apt-get update && apt-get install -y -t bookworm-backports mesa-vulkan-drivers libvulkan1"
        else
            say "  As root run: apt-get install -y mesa-vulkan-drivers libvulkan1   (needs version >= 25)"
        fi
        say "  Everything except rendering works without it."
        return 0
    fi
    say "installing Mesa >= 25 lavapipe (CPU Vulkan) for SAPIEN rendering"
    export DEBIAN_FRONTEND=noninteractive
    if [ "$codename" = "bookworm" ]; then
        echo 'deb http://deb.debian.org/debian bookworm-backports main' > /etc/apt/sources.list.d/bookworm-backports.list
        apt-get update -qq
        apt-get install -y -qq -t bookworm-backports mesa-vulkan-drivers libvulkan1 >/dev/null
    else
        apt-get update -qq
        apt-get install -y -qq mesa-vulkan-drivers libvulkan1 >/dev/null
    fi
    if ! mesa_ok; then
        say "WARNING: installed mesa-vulkan-drivers $(mesa_version), but SAPIEN needs >= 25"
    fi
}

ensure_chromium() {
    # only the tests need it (a run's index.html opened in a real browser); they skip without it
    if command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1; then
        return 0
    fi
    if ! command -v apt-get >/dev/null 2>&1 || [ "$(id -u)" -ne 0 ]; then
        say "note: no Chromium; the browser test of the run report will skip (Debian, as root: apt-get install chromium)"
        return 0
    fi
    say "installing headless Chromium for the run report's browser test"
    export DEBIAN_FRONTEND=noninteractive
    apt-get install -y -qq chromium >/dev/null 2>&1 || { apt-get update -qq && apt-get install -y -qq chromium >/dev/null; }
}

# ----------------------------------------------------------------------------- Python part
setup_inputs_hash() {
    # Everything that decides what gets installed; a change to any of them reinstalls.
    cat "$here/pyproject.toml" "$here/setup.sh" | sha256sum | cut -d' ' -f1
}

ensure_venv() {
    local want; want="$(setup_inputs_hash)"
    if [ "${FORCE:-0}" != 1 ] && [ -x "$venv/bin/python" ] && [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
        return 0
    fi
    if [ ! -x "$venv/bin/python" ]; then
        say "creating virtual environment in .venv"
        "$python" -m venv "$venv"
    fi
    say "installing pinned dependencies and the project into .venv (first time: a few minutes)"
    # torch and torchvision first and pinned: without an explicit pin a resolver may pick a
    # different (multi-GB) build when another package asks for plain "torch".
    # -qq: errors only (pip's exit status still stops this script through set -e)
    "$venv/bin/python" -m pip install -qq "torch==2.14.1" "torchvision==0.29.1"
    "$venv/bin/python" -m pip install -qq -e "$here[test]"
    "$venv/bin/python" -c "import executive, py_trees, zenoh, numpy, torch, sapien, mani_skill"
    echo "$want" > "$stamp"
}

ensure_vulkan
ensure_chromium
ensure_venv
say "ready: $venv"
