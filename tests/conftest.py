"""Shared fixtures: a fake env that echoes the action it receives, and synthetic synergy data; waiting on
events (files, process states) for the fault tests; and how the suite splits over pytest-xdist workers
(README: ``python -m pytest -n auto --dist loadgroup``)."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import time
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace
from typing import Any

if os.environ.get("PYTEST_XDIST_WORKER"):
    # Each xdist worker is one of several processes sharing the cores: one torch/BLAS thread each (set before
    # numpy and torch load; the `sar` commands the tests start inherit it), else two workers on two cores run
    # four threads that wait on each other. Runs pinned by `sar run --jobs` set their own threads.
    os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym
import numpy as np
import pytest

SHARED_FIXTURES = {"smoke_run", "local_sweep", "ray_cluster", "quick_report"}
"""Module-scoped fixtures that cost minutes (a smoke experiment, sweeps, a report): the tests using one run on
one xdist worker (an ``xdist_group`` per module), so the fixture is built once."""


HANG_S = 600.0
"""How long :func:`wait_until` waits before calling an event lost. It only turns a hang into a failure: the
events come within seconds, however busy the machine (a training run beside the suite)."""


def wait_until(
    condition: Callable[[], object],
    what: str,
    proc: subprocess.Popen | None = None,
    log: Path | None = None,
    cap_s: float = HANG_S,
) -> None:
    """Waits for ``condition()`` (an event: a file, a process state), never for a time. Fails at once if
    ``proc`` ends first, with the tail of ``log`` (or of its stderr pipe); after ``cap_s`` it kills ``proc``
    and fails, so a hung child does not outlive its test."""
    deadline = time.monotonic() + cap_s
    while not condition():
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"exit {proc.returncode} before {what}:\n{_stderr_tail(proc, log)}")
        if time.monotonic() >= deadline:
            if proc is not None:
                proc.kill()
            raise AssertionError(f"{what} did not happen in {cap_s:g} s")
        time.sleep(0.05)


def _stderr_tail(proc: subprocess.Popen, log: Path | None) -> str:
    if log is not None:
        return log.read_text()[-3000:]
    return proc.stderr.read()[-3000:] if proc.stderr else ""


def proc_state(pid: int) -> str:
    """The state letter of ``/proc/PID/stat`` (R, S, T, Z, ...); "Z" also once the process is gone."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return "Z"


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Slow tests first, so that under xdist the long ones start at once and the short ones fill the end;
    the tests of a :data:`SHARED_FIXTURES` fixture grouped onto one worker (``--dist loadgroup``)."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)  # stable: file order otherwise
    if not config.pluginmanager.hasplugin("xdist"):
        return
    for item in items:
        if SHARED_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.xdist_group(item.module.__name__))


class EchoEnv(gym.Env):
    """Returns the action it received as its observation; records every action (no physics)."""

    def __init__(self, low: np.ndarray | float = -1.0, high: np.ndarray | float = 1.0, dim: int = 39) -> None:
        self.action_space = gym.spaces.Box(
            np.broadcast_to(np.asarray(low, np.float32), (dim,)).copy(),
            np.broadcast_to(np.asarray(high, np.float32), (dim,)).copy(),
            dtype=np.float32,
        )
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (dim,), np.float64)
        self.received: list[np.ndarray] = []

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(self.observation_space.shape), {}

    def step(self, action):
        self.received.append(np.array(action, copy=True))
        return np.asarray(action, np.float64), 0.0, False, False, {}


def _myo_sigmoid(a: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-5.0 * (a - 0.5)))


def _identity(a: np.ndarray) -> np.ndarray:
    return a


class SigmoidEchoEnv(EchoEnv):
    """An echo env whose ``_apply_action`` maps actions to ``data.ctrl`` like MyoSuite's hand envs."""

    def __init__(self, dim: int = 39, sigmoid: bool = True, fn=None) -> None:
        super().__init__(-1.0, 1.0, dim)
        self.data = SimpleNamespace(ctrl=np.zeros(dim))
        self._fn = fn or (_myo_sigmoid if sigmoid else _identity)

    def _apply_action(self, action):
        self.data.ctrl[:] = self._fn(np.asarray(action, np.float64))


@pytest.fixture
def echo_env() -> EchoEnv:
    return EchoEnv()


def mixed_sources(k: int = 6, muscles: int = 39, frames: int = 4000, seed: int = 0):
    """``k`` independent non-Gaussian sources mixed into ``muscles`` channels (noise-free).

    Returns (data, sources, mixing) with data = sources @ mixing + offset.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(frames)
    sources = np.stack(
        [
            rng.uniform(-1, 1, frames),
            np.sign(np.sin(t / 17.0)),
            rng.laplace(size=frames),
            np.sin(t / 5.3) ** 3,
            rng.exponential(size=frames) - 1.0,
            ((t % 53) / 53.0) - 0.5,
        ][:k],
        axis=1,
    )
    sources = (sources - sources.mean(0)) / sources.std(0)
    mixing = np.abs(rng.normal(size=(k, muscles))) * 0.1
    data = sources @ mixing + 0.3
    return data, sources, mixing


@pytest.fixture(scope="session")
def synthetic():
    return mixed_sources()


CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]  # fmt: skip
"""Debian's chromium as root on a machine with no network (../.library/env: without the background-networking
flags it keeps trying to reach Google's hosts)."""


def open_in_browser(page_path):
    """Load a local HTML file in headless chromium; return its console errors, images and videos.

    Skips when chromium or Playwright is absent, unless SAR_REQUIRE_BROWSER=1 (set by .ci/run), which fails.
    """
    import os
    from pathlib import Path

    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        sync_playwright = None
    if sync_playwright is None or not Path(CHROMIUM).is_file():
        message = "needs Debian's chromium (apt-get install chromium) and playwright (pip install playwright)"
        if os.environ.get("SAR_REQUIRE_BROWSER") == "1":
            pytest.fail(message)
        pytest.skip(message)
    errors: list[str] = []

    def _media_abort(request: Any) -> bool:
        """Chromium reads a video's metadata, then aborts the rest of a large file (preload="metadata"):
        not a failure; whether each video loads is checked below."""
        return request.resource_type == "media" and "ERR_ABORTED" in (request.failure or "")

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        page = browser.new_page()
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on(
            "requestfailed", lambda r: None if _media_abort(r) else errors.append(f"failed to load {r.url}")
        )
        page.goto(Path(page_path).resolve().as_uri(), wait_until="load")
        images = page.eval_on_selector_all(
            "img",
            "els => els.map(e => ({src: e.getAttribute('src'), w: e.naturalWidth, h: e.naturalHeight}))",
        )
        videos = page.eval_on_selector_all(
            "video",
            """els => Promise.all(els.map(v => new Promise(done => {
                const src = v.querySelector('source')?.getAttribute('src') || v.src;
                const report = () => done({src, ready: v.readyState, error: v.error && v.error.code,
                                           duration: v.duration});
                if (v.readyState >= 1 || v.error) return report();
                v.addEventListener('loadedmetadata', report); v.addEventListener('error', report, true);
                v.querySelector('source')?.addEventListener('error', report);
                v.load(); setTimeout(report, 10000);
            })))""",
        )
        title = page.title()
        browser.close()
    return {"errors": errors, "images": images, "videos": videos, "title": title}


CORE_MODULES = (
    "test_synergies.py",
    "test_wrappers.py",
    "test_files.py",
    "test_legs.py",
    "test_myosuite.py",
    "test_recording.py",
    "test_cli.py",
    "test_synergy_match.py",
)
"""The test modules that hold the core tier (marker ``core``) and import nothing beyond the core install."""

if importlib.util.find_spec("stable_baselines3") is None:
    # a core-only install (pip install .): the other modules import the extras at the top, so only these
    # are collected; run them with -m core (.ci/run does, on the newest Python)
    collect_ignore = [p.name for p in Path(__file__).parent.glob("test_*.py") if p.name not in CORE_MODULES]


LEGACY_RESULTS = (
    "humanoid-quick",
    "reorient-quick",
    "reorient-quick-realobjs",
    "shadowhand-reorient-quick",
    "shadowhand-transfer-quick",
)
"""The results folders committed before the evidence campaign (docs/results.md): the report and claims tests
read a copy of just these, so the campaign's folders, exported into docs/results as they finish, do not
change what those tests expect."""


LEGS_ITEM1 = Path(__file__).parent.parent / "docs" / "results" / "locomotion-quick"
"""Campaign item 1's legs folder (locomotion at quick); its seed 0 is item 1, the later seeds (item 5b)
are exported beside it."""


def copy_legs_item1(to: Path) -> Path:
    """A copy of :data:`LEGS_ITEM1` with seed 0 alone (skips when this checkout has no docs/results), so the
    later seeds exported beside it do not change what the tests of item 1's runs count."""
    import shutil

    if not LEGS_ITEM1.is_dir():
        pytest.skip("docs/results/ not in this checkout")

    def other_seeds(folder: str, names: list[str]) -> list[str]:
        top = Path(folder) == LEGS_ITEM1
        return [n for n in names if top and n.startswith("seed") and n != "seed0"]

    shutil.copytree(LEGS_ITEM1, to, ignore=other_seeds)
    return to


@pytest.fixture(scope="session")
def legacy_results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A copy of :data:`LEGACY_RESULTS` from docs/results (skips when this checkout has no docs/results)."""
    import shutil

    source = Path(__file__).parent.parent / "docs" / "results"
    if not source.is_dir():
        pytest.skip("docs/results/ not in this checkout")
    copy = tmp_path_factory.mktemp("results")
    for name in LEGACY_RESULTS:
        shutil.copytree(source / name, copy / name)
    return copy
