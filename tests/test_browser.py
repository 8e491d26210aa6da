"""The workshop in a real browser: JupyterLab in headless Chromium runs notebooks 00, 04 and 06.

A JupyterLab server on localhost (autosave off, a copy of the notebooks in a temporary folder,
``MIXEDTRAFFIC_SMOKE=1``, no ``RERUN_NOTEBOOK_ASSET``) is driven by Playwright in Debian's
Chromium (``/usr/bin/chromium``, or ``MIXEDTRAFFIC_CHROMIUM``; Playwright's own browser download
is never used). Each notebook is run with *Run All Cells*; the test asserts that every code cell
ran with no traceback, that the widgets rendered, that a rollout panel answers a click of its
Run button, and that the rerun viewer rendered a canvas with no failed asset fetch, offline.
Screenshots go to ``MIXEDTRAFFIC_ARTIFACTS`` (``.ci/run`` keeps them in ``ci-artifacts/``),
else to the test's temporary folder.

Without Chromium or Playwright the module is skipped with a one-line reason.
"""

from __future__ import annotations

import os
import secrets
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

CHROMIUM = os.environ.get("MIXEDTRAFFIC_CHROMIUM", "/usr/bin/chromium")
if not Path(CHROMIUM).is_file():
    pytest.skip(f"no Chromium at {CHROMIUM} (apt-get install chromium)", allow_module_level=True)
sync_api = pytest.importorskip(
    "playwright.sync_api", reason="no playwright (pip install playwright)"
)

NOTEBOOKS = Path(__file__).parent.parent / "notebooks"
BROWSER_NOTEBOOKS = ("00-quickstart", "04-safety-mask", "06-replay-with-rerun")
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
]
SETTINGS = {  # JupyterLab user settings: nothing written back, no news popup, every cell drawn
    "@jupyterlab/docmanager-extension/plugin.jupyterlab-settings": '{"autosave": false}',
    "@jupyterlab/notebook-extension/tracker.jupyterlab-settings": '{"windowingMode": "none"}',
    "@jupyterlab/apputils-extension/notification.jupyterlab-settings": (
        '{"fetchNews": "false", "checkForUpdates": false}'
    ),
}
RUN_TIMEOUT_S = 600  # [s] a notebook that hangs fails; how long it takes is a benchmark's business
TRACEBACK = "Traceback (most recent call last)"


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    """A JupyterLab server on a copy of the notebooks; yields its URL, token and folders."""
    base = tmp_path_factory.mktemp("lab")
    root = base / "root"
    (root / "notebooks").mkdir(parents=True)
    for name in BROWSER_NOTEBOOKS:
        shutil.copy(NOTEBOOKS / f"{name}.ipynb", root / "notebooks")
    settings = base / "settings"
    for relative, text in SETTINGS.items():
        (settings / relative).parent.mkdir(parents=True, exist_ok=True)
        (settings / relative).write_text(text)
    port, token = _free_port(), secrets.token_hex(16)
    env = dict(
        os.environ,
        MIXEDTRAFFIC_SMOKE="1",
        MIXEDTRAFFIC_OUT=str(root / "out"),
        JUPYTERLAB_SETTINGS_DIR=str(settings),
        JUPYTERLAB_WORKSPACES_DIR=str(base / "workspaces"),
        MPLBACKEND="module://matplotlib_inline.backend_inline",
    )
    env.pop("RERUN_NOTEBOOK_ASSET", None)  # the viewer must work offline with nothing set
    log = (base / "lab.log").open("w")
    server = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "jupyter",
            "lab",
            "--no-browser",
            "--allow-root",
            "--ip=127.0.0.1",
            f"--port={port}",
            f"--IdentityProvider.token={token}",
            f"--ServerApp.root_dir={root}",
        ],
        env=env,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 120
        while True:
            try:
                urllib.request.urlopen(f"{url}/api/status?token={token}", timeout=2)
                break
            except OSError:
                if server.poll() is not None or time.monotonic() > deadline:
                    pytest.fail(
                        f"JupyterLab did not start: {(base / 'lab.log').read_text()[-2000:]}"
                    )
                time.sleep(0.5)
        yield {"url": url, "token": token, "root": root}
    finally:
        server.terminate()
        try:
            server.wait(timeout=30)
        except subprocess.TimeoutExpired:
            server.kill()
        log.close()


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    with sync_api.sync_playwright() as playwright:
        chromium = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield chromium
        chromium.close()


@pytest.fixture(scope="module")
def artifacts(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = Path(
        os.environ.get("MIXEDTRAFFIC_ARTIFACTS") or tmp_path_factory.mktemp("screenshots")
    )
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def _run_all(page: Any, lab: dict[str, Any], name: str) -> Any:
    """Open a notebook, run all its cells and wait until the kernel is idle; the notebook panel."""
    page.goto(f"{lab['url']}/lab/tree/notebooks/{name}.ipynb?reset&token={lab['token']}")
    panel = page.locator(".jp-NotebookPanel:visible").first
    panel.wait_for(timeout=120_000)
    indicator = page.locator(".jp-Notebook-ExecutionIndicator:visible").first
    sync_api.expect(indicator).to_have_attribute("data-status", "idle", timeout=120_000)
    # the status bar names the kernel once it is connected and idle (before that, Run All is lost)
    sync_api.expect(page.locator(".jp-StatusBar-Widget", has_text="| Idle").first).to_be_visible(
        timeout=120_000
    )
    prompts = panel.locator(".jp-CodeCell .jp-InputArea-prompt")
    for _ in range(3):  # a click that lands while the kernel still starts is repeated
        page.locator(".lm-MenuBar-itemLabel", has_text="Run").first.click()
        page.locator(".lm-Menu-itemLabel", has_text="Run All Cells").first.click()
        started = time.monotonic()
        while time.monotonic() - started < 20 and all(
            p.strip() in ("", "[ ]:") for p in prompts.all_inner_texts()
        ):
            time.sleep(0.5)
        if not all(p.strip() in ("", "[ ]:") for p in prompts.all_inner_texts()):
            break
    deadline = time.monotonic() + RUN_TIMEOUT_S
    time.sleep(2)
    while True:
        busy = any("*" in prompt for prompt in prompts.all_inner_texts())
        if not busy and indicator.get_attribute("data-status") == "idle":
            break
        assert time.monotonic() < deadline, f"{name}: still running after {RUN_TIMEOUT_S} s"
        time.sleep(1)
    return panel


def _check_ran(panel: Any, name: str) -> None:
    prompts = [
        p.strip() for p in panel.locator(".jp-CodeCell .jp-InputArea-prompt").all_inner_texts()
    ]
    assert prompts and all(p.startswith("[") and p[1:-2].isdigit() for p in prompts), (
        f"{name}: cells not run: {prompts}"
    )
    tracebacks = [
        t for t in panel.locator(".jp-OutputArea-output").all_inner_texts() if TRACEBACK in t
    ]
    assert not tracebacks, f"{name} raised:\n{tracebacks[0][-1500:]}"


@pytest.mark.slow
@pytest.mark.parametrize("name", BROWSER_NOTEBOOKS)
def test_notebook_runs_in_chromium(
    name: str, lab: dict[str, Any], browser: Any, artifacts: Path
) -> None:
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    failed: list[str] = []
    page.on("requestfailed", lambda request: failed.append(request.url))
    try:
        panel = _run_all(page, lab, name)
        _check_ran(panel, name)
        assert panel.locator(".jupyter-widgets").count() > 0, f"{name}: no widget rendered"
        if name in ("00-quickstart", "04-safety-mask"):
            run = panel.locator(".widget-button", has_text="Run").last
            run.scroll_into_view_if_needed()
            tables = panel.locator("th", has_text="mission")  # a panel's metrics table
            before = tables.count()
            run.click()
            deadline = time.monotonic() + RUN_TIMEOUT_S
            while tables.count() <= before:
                assert panel.get_by_text("The run failed").count() == 0, (
                    f"{name}: the panel's run failed"
                )
                assert time.monotonic() < deadline, f"{name}: no answer to Run in {RUN_TIMEOUT_S} s"
                time.sleep(0.5)
            assert panel.get_by_text("running one seeded episode").count() == 0
            tables.last.scroll_into_view_if_needed()
        if name == "06-replay-with-rerun":
            canvas = panel.locator(".jp-OutputArea canvas").first
            canvas.wait_for(timeout=120_000)
            canvas.scroll_into_view_if_needed()
            sync_api.expect(panel.get_by_text("Click + to add a recording")).to_have_count(
                0, timeout=60_000
            )
            assert panel.get_by_text("Failed to fetch the following assets").count() == 0
            local = [
                url for url in failed if url.startswith(("http://localhost", "http://127.0.0.1"))
            ]
            assert not local, f"viewer assets not served: {local}"
            time.sleep(3)  # let the viewer draw its first frame for the screenshot
        page.screenshot(path=str(artifacts / f"{name}.png"))
    finally:
        page.close()
