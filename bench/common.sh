# Shared set-up of the bench/run-*.sh scripts (sourced, not run): where things are, the venv
# with the Python peers, POV-Ray, the release build.
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$here")"
venv="$here/.venv"

# need_venv SPEC...: bench/.venv (git-ignored) with every pip requirement SPEC installed, NAME
# or NAME==VERSION (pinned); makes the venv if missing and installs what is missing or at
# another version.
need_venv() {
    [ -x "$venv/bin/python" ] || python3 -m venv "$venv"
    if ! "$venv/bin/python" - "$@" <<'PY' 2>/dev/null; then
import sys
from importlib.metadata import version
for spec in sys.argv[1:]:
    name, _, want = spec.partition("==")
    if version(name) != (want or version(name)):
        sys.exit(1)
PY
        "$venv/bin/pip" install --quiet --disable-pip-version-check "$@"
    fi
}

# need_povray: POV-Ray 3.7 (Debian's `povray` package, with apt) if missing.
need_povray() {
    if ! command -v povray >/dev/null 2>&1; then
        export DEBIAN_FRONTEND=noninteractive
        apt-get update
        apt-get install -y povray
    fi
}

# build PACKAGE: the release build of a workspace package (softex-cli, softex-bench).
build() {
    (cd "$root" && cargo build --release --quiet -p "$1")
}
