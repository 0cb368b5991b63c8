"""Shared fixtures for softex studio's browser tests (docs/studio.md).

The page: web/dist/ as `bash scripts/build-web.sh` builds it, served by `python3 -m http.server`
on 127.0.0.1 (the README's command). The browser: Debian's chromium (/usr/bin/chromium, from
scripts/setup-web-tools.sh) driven by Playwright for Python through `executable_path`, with
WebGL on SwiftShader. The `softex` binary: $SOFTEX_BIN if set, otherwise the target/debug/softex
that `cargo test` builds (as tests/python). A missing tool is an error, never a skip.
"""

import contextlib
import importlib.util
import json
import os
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

# What the tests need beyond the standard library: a missing one fails the run at once with how
# to install it (never a skip, never a bare ImportError).
_missing = [m for m in ["playwright", "numpy", "PIL", "skimage"] if importlib.util.find_spec(m) is None]
if _missing:
    raise pytest.UsageError(
        f"tests/web needs {', '.join(_missing)}, which this Python ({sys.executable}) lacks: "
        "run `bash scripts/setup-web-tools.sh`, then `.venv-web/bin/pytest -q tests/web`"
    )

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
DIST = REPO / "web" / "dist"
CHROMIUM = Path("/usr/bin/chromium")

# WebGL without a GPU (SwiftShader), and quiet on a machine without a network.
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
    "--disable-sync",
    "--force-color-profile=srgb",
]
VIEWPORT = {"width": 1280, "height": 800}
# A first load compiles the wasm module and shaders on SwiftShader: generous on a 2-core CI.
TIMEOUT_MS = 120_000


def pytest_sessionfinish(session, exitstatus):
    # A run that collected nothing, or skipped a test, did not test everything: make it fail.
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    skipped = len(reporter.stats.get("skipped", [])) if reporter else 0
    if exitstatus == 0 and (session.testscollected == 0 or skipped):
        print(f"\nerror: {skipped} test(s) skipped, {session.testscollected} collected; all must run")
        session.exitstatus = 1


def examples():
    """Every example the page offers: dist/examples/index.json ([{name, file}])."""
    index = DIST / "examples" / "index.json"
    assert index.is_file(), f"{index} is missing: run bash scripts/build-web.sh"
    return json.loads(index.read_text())


@pytest.fixture(scope="session")
def softex_bin():
    env = os.environ.get("SOFTEX_BIN")
    if env:
        path = Path(env)
        assert path.is_file(), f"SOFTEX_BIN={env} is not a file"
        return path
    subprocess.run(
        ["cargo", "build", "--locked", "--quiet", "--profile", "test", "-p", "softex-cli", "--bin", "softex"],
        cwd=REPO,
        check=True,
    )
    path = REPO / "target" / "debug" / "softex"
    assert path.is_file(), f"cargo built no {path}"
    return path


@pytest.fixture(scope="session")
def softex(softex_bin):
    def run(*args):
        r = subprocess.run([str(softex_bin), *map(str, args)], capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, f"softex {' '.join(map(str, args))} exited {r.returncode}:\n{r.stderr}"
        return r

    return run


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def serve_dist():
    """web/dist served on 127.0.0.1 as the README says; yields the base URL."""
    assert (DIST / "index.html").is_file(), f"{DIST / 'index.html'} is missing: run bash scripts/build-web.sh"
    port = free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "http.server", "-d", str(DIST), "--bind", "127.0.0.1", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 20
        while True:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                assert proc.poll() is None, "python3 -m http.server exited"
                assert time.monotonic() < deadline, "python3 -m http.server did not start"
                time.sleep(0.1)
        yield f"http://127.0.0.1:{port}/"
    finally:
        proc.terminate()
        proc.wait(timeout=10)


@pytest.fixture(scope="session")
def server():
    with serve_dist() as base:
        yield base


@pytest.fixture(scope="session")
def browser():
    assert CHROMIUM.is_file(), f"{CHROMIUM} is missing: run bash scripts/setup-web-tools.sh (apt-get install chromium)"
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        yield b
        b.close()


class Studio:
    """One page of softex studio, with its console errors collected."""

    def __init__(self, page, base):
        self.page = page
        self.base = base
        self.console_errors = []
        page.on("console", lambda m: m.type == "error" and self.console_errors.append(m.text))
        page.on("pageerror", lambda e: self.console_errors.append(f"page error: {e}"))
        page.set_default_timeout(TIMEOUT_MS)

    def open(self, example=""):
        """Open the page (`#example=NAME` when given) and wait for the first surface."""
        url = self.base + (f"#example={example}" if example else "")
        self.page.goto(url)
        self.wait_ready()
        return self

    def wait_ready(self):
        """Wait until the current remesh has settled (`document.body.dataset.ready === "1"`)."""
        # Let a just-made change reach the scheduler (it sets ready to "0" at once) first.
        self.page.wait_for_function("document.body.dataset.ready === '1'", timeout=TIMEOUT_MS)

    def js(self, expression, arg=None):
        return self.page.evaluate(expression, arg)

    def set_text(self, text):
        self.js("t => window.softexStudio.setSceneText(t)", text)
        self.wait_ready()

    def text(self):
        return self.js("window.softexStudio.getSceneText()")

    def stats(self):
        return self.js("window.softexStudio.getMeshStats()")

    def errors(self):
        """The entries of the `#errors` list, as text."""
        return self.page.locator("#errors li").all_inner_texts()

    def download(self, button_id, path):
        """Click a download button; save what it gives to `path`."""
        with self.page.expect_download() as d:
            self.page.click(f"#{button_id}")
        d.value.save_as(path)
        return path


@pytest.fixture
def studio(browser, server):
    context = browser.new_context(viewport=VIEWPORT, accept_downloads=True, device_scale_factor=1)
    page = context.new_page()
    s = Studio(page, server)
    yield s
    context.close()
    assert not s.console_errors, "console errors:\n" + "\n".join(s.console_errors)


def scene_line(text, pattern):
    """1-based number of the first line of `text` matching the regex `pattern`."""
    for i, line in enumerate(text.splitlines(), 1):
        if re.search(pattern, line):
            return i
    raise AssertionError(f"no line matches {pattern!r}")
