"""A JupyterLab server on the loopback, a notebook run in it by headless Chromium, and
the widget's element found: what the live-widget tests and scripts/widget_fps.py share.

The server runs in a folder of its own, without a token (it listens on 127.0.0.1 only
and lives as long as one test module); ``expose_app_in_browser`` lets the test run all
cells through JupyterLab's own command.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
START_TIMEOUT_S = 90.0


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def write_notebook(path: Path, cells: list[str]) -> None:
    nb = {
        "cells": [
            {
                "cell_type": "code",
                "metadata": {},
                "source": src,
                "outputs": [],
                "execution_count": None,
            }
            for src in cells
        ],
        "metadata": {
            "kernelspec": {"name": "python3", "display_name": "Python 3", "language": "python"}
        },
        "nbformat": 4,
        "nbformat_minor": 5,
    }
    path.write_text(json.dumps(nb))


@contextlib.contextmanager
def jupyter_lab(root: Path):
    """A running JupyterLab serving ``root``; yields its base URL."""
    pytest.importorskip("jupyterlab", reason="jupyterlab not installed (softbody[notebook])")
    pytest.importorskip("anywidget", reason="anywidget not installed (softbody[notebook])")
    port = _free_port()
    env = dict(os.environ)
    # the kernel imports this checkout's softbody, as the test process does
    env["PYTHONPATH"] = os.pathsep.join(
        p for p in (str(REPO / "python"), env.get("PYTHONPATH")) if p
    )
    env["JUPYTER_CONFIG_DIR"] = str(root / ".jupyter")  # no user settings, no news popups
    labconfig = root / ".jupyter" / "labconfig"
    labconfig.mkdir(parents=True, exist_ok=True)
    # no "get notified about Jupyter news?" box over the page (and no request for news)
    (labconfig / "page_config.json").write_text(
        json.dumps({"disabledExtensions": {"@jupyterlab/apputils-extension:announcements": True}})
    )
    log = open(root / "jupyter.log", "w")  # noqa: SIM115 - closed below
    proc = subprocess.Popen(
        [
            sys.executable, "-m", "jupyterlab", "--no-browser", "--ip=127.0.0.1",
            f"--port={port}", "--allow-root", "--IdentityProvider.token=",
            "--ServerApp.password=", "--LabApp.extension_manager=readonly",
            "--ServerApp.disable_check_xsrf=True", f"--ServerApp.root_dir={root}",
            "--LabApp.expose_app_in_browser=True", "--LabApp.news_url=None",
            "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate",
        ],
        cwd=root, env=env, stdout=log, stderr=subprocess.STDOUT,
    )  # fmt: skip
    url = f"http://127.0.0.1:{port}"
    try:
        end = time.monotonic() + START_TIMEOUT_S
        while True:
            try:
                urllib.request.urlopen(f"{url}/api/status", timeout=2).read()
                break
            except OSError:
                if proc.poll() is not None or time.monotonic() > end:
                    raise RuntimeError(
                        f"JupyterLab did not start: {(root / 'jupyter.log').read_text()[-2000:]}"
                    ) from None
                time.sleep(0.3)
        yield url
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
        log.close()


def wait_for(driver, script: str, timeout: float = 60.0, *args):
    """The first truthy value ``script`` returns, polled; AssertionError past timeout."""
    end = time.monotonic() + timeout
    while True:
        value = driver.execute_script(script, *args)
        if value:
            return value
        if time.monotonic() > end:
            raise AssertionError(f"timed out after {timeout:g} s waiting for: {script}")
        time.sleep(0.2)


def open_notebook(driver, url: str, notebook: str) -> None:
    """Open the notebook in JupyterLab and wait for its kernel."""
    driver.get(f"{url}/lab/tree/{notebook}?reset")  # ?reset: no tabs of earlier runs
    wait_for(
        driver,
        "return window.jupyterapp && window.jupyterapp.commands.hasCommand('notebook:run-cell')",
        120,
    )
    # the notebook's panel and kernel come up after the app
    wait_for(
        driver,
        """const w = window.jupyterapp.shell.currentWidget;
        return !!(w && w.sessionContext && w.sessionContext.session &&
                  w.sessionContext.session.kernel && w.sessionContext.session.kernel.status === 'idle');""",
        120,
    )


def run_cell(driver, index: int) -> None:
    """Run cell ``index`` of the open notebook (JupyterLab's own command)."""
    driver.execute_script(
        """const nb = window.jupyterapp.shell.currentWidget.content;
        nb.activeCellIndex = arguments[0];
        window.jupyterapp.commands.execute('notebook:run-cell');""",
        index,
    )


def widget_of(driver):
    """The first softbody widget's element, once it has drawn a frame."""
    wait_for(
        driver, "return document.querySelector('.softbody-cloth .softbody-state[data-frames]')", 120
    )
    return driver.find_element("css selector", ".softbody-cloth")


def state(element) -> dict[str, str]:
    """The widget's state, as its page last wrote it (t, wall, gravity, fps, ...)."""
    s = element.find_element("css selector", ".softbody-state")
    return element.parent.execute_script("return Object.assign({}, arguments[0].dataset)", s)
