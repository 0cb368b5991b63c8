#!/usr/bin/env bash
# Install what softex studio's browser tests (tests/web) need; safe to run again.
#
#   chromium      Debian's package (apt, only if /usr/bin/chromium is missing): the browser that
#                 Playwright drives (executable_path; Playwright downloads no browser)
#   .venv-web/    Python venv with tests/web/requirements.txt (every package pinned): Playwright
#                 for Python, pytest, numpy, Pillow, scikit-image (SSIM)
#
# Needs python3 (>= 3.11, with the venv module) on PATH, PyPI reachable, and, where chromium is
# missing, apt-get with Debian's packages (as root, or with sudo). A second run only checks.
# Then: bash scripts/build-web.sh && .venv-web/bin/pytest -q tests/web
set -euo pipefail
cd "$(dirname "$0")/.."

REQUIREMENTS=tests/web/requirements.txt
VENV=.venv-web
CHROMIUM=/usr/bin/chromium

command -v python3 >/dev/null || { echo "setup-web-tools: python3 is not on PATH" >&2; exit 1; }

if [ ! -x "$CHROMIUM" ]; then
    command -v apt-get >/dev/null || {
        echo "setup-web-tools: $CHROMIUM is missing and there is no apt-get: install Debian's chromium package" >&2
        exit 1
    }
    sudo=()
    if [ "$(id -u)" -ne 0 ]; then sudo=(sudo); fi
    # Wait for another apt (a parallel set-up, unattended upgrades) instead of failing.
    lock=(-o DPkg::Lock::Timeout=600)
    "${sudo[@]}" apt-get "${lock[@]}" update -qq
    "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get "${lock[@]}" install -y -qq --no-install-recommends chromium >/dev/null
fi

if ! "$VENV/bin/python" -c 'import sys' 2>/dev/null; then
    rm -rf "$VENV"
    python3 -m venv "$VENV"
fi
# Install only when `pip freeze` differs from the pins.
wanted="$(grep -Ev '^\s*(#|$)' "$REQUIREMENTS" | tr 'A-Z' 'a-z' | sort)"
installed="$("$VENV/bin/python" -m pip freeze --disable-pip-version-check 2>/dev/null | tr 'A-Z' 'a-z' | sort)"
if [ "$wanted" != "$installed" ]; then
    "$VENV/bin/python" -m pip install --disable-pip-version-check --quiet -r "$REQUIREMENTS"
fi

echo "setup-web-tools: ok ($("$CHROMIUM" --version 2>/dev/null | head -n 1); $("$VENV/bin/python" --version); $(grep -Ec '^[A-Za-z]' "$REQUIREMENTS") Python packages)"
