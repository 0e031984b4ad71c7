"""The 3D viewer works in a real browser: each viewer page of the built docs site, and the page
``python -m src.viz.serve`` serves, loads its motion in headless Chromium without a console error;
stepped to two times, the pictures differ and neither is blank, and the composed sequence's label
names the stage. Needs chromium, npm (the viewer is bundled from the npm registry) and mkdocs;
skips without them."""

from __future__ import annotations

import asyncio
import base64
import importlib.util
import io
import json
import shutil
import threading
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import load_script
from tests.test_docs_browser import build_site

REPO = Path(__file__).resolve().parents[1]
#: viewer page -> two times (s) whose pictures must differ, and the stage label expected at each
PAGES = {
    "viewer/articulate/": ((0.2, ""), (2.5, "")),
    "viewer/sequence/": ((0.5, "box · grasp"), (11.0, "box · articulate")),
}
READY = (
    "Promise.all((window.artigraspViewers || []).map(v => v.ready)).then(vs => vs.length ? 'ok' : 'no viewer',"
    " e => 'failed: ' + e.message)"
)


def needs_browser():
    checker = load_script("browser_check")
    if checker.chromium_binary() is None:
        pytest.skip("no chromium on PATH (Debian: apt-get install chromium; .ci/run installs it)")
    if importlib.util.find_spec("websockets") is None:
        pytest.skip("the websockets package is not installed (pip install -e '.[docs]')")
    if shutil.which("npm") is None:
        pytest.skip("npm is not installed: the viewer is bundled from the npm registry (apt-get install npm)")
    return checker


def picture_stats(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.float64)


async def view(tools, url: str, times) -> list[dict]:
    """Open ``url``, wait for its viewer, then per time: pause there, draw, screenshot the canvas."""
    tools.events = []
    await tools.call("Page.navigate", url=url)
    await tools.wait_event("Page.loadEventFired")
    ready = await tools.call("Runtime.evaluate", expression=READY, awaitPromise=True, returnByValue=True, timeout=60)
    assert ready["result"]["value"] == "ok", f"{url}: {ready['result']['value']}"
    shots = []
    for t in times:
        probe = await tools.call(
            "Runtime.evaluate",
            awaitPromise=True,
            returnByValue=True,
            expression=f"""
            (async () => {{ const v = window.artigraspViewers[0]; v.pause(); v.seek({t}); await v.frame();
              const r = v.renderer.domElement.getBoundingClientRect();
              return JSON.stringify({{x: r.x + scrollX, y: r.y + scrollY, width: r.width, height: r.height,
                                     stage: v.stage.textContent, time: v.time, duration: v.duration}}); }})()""",
        )
        info = json.loads(probe["result"]["value"])
        clip = {k: info[k] for k in ("x", "y", "width", "height")} | {"scale": 1}
        shot = await tools.call("Page.captureScreenshot", format="png", clip=clip, captureBeyondViewport=True)
        shots.append({**info, "picture": picture_stats(base64.b64decode(shot["data"]))})
    await tools.drain(0.5)
    return shots


def check_pictures(where: str, shots: list[dict], errors: list[str]) -> None:
    assert not errors, f"{where}: {errors}"
    first, second = shots[0]["picture"], shots[1]["picture"]
    assert first.shape == second.shape and min(first.shape[:2]) > 100, where
    for shot in shots:
        assert shot["picture"].std() > 8, f"{where} at t = {shot['time']}: a blank picture"
        assert shot["duration"] > 2.0
    changed = (np.abs(first - second).max(axis=2) > 24).mean()
    assert changed > 0.01, (
        f"{where}: the pictures at t = {shots[0]['time']} and {shots[1]['time']} hardly differ ({changed:.4f})"
    )


@pytest.mark.slow
def test_each_viewer_page_and_the_local_server_play_their_motion_in_chromium(tmp_path):
    checker = needs_browser()
    site = build_site(tmp_path / "site")
    pages = [p for p in checker.site_pages(site) if p.startswith("viewer/") and p != "viewer/"]
    assert sorted(pages) == sorted(PAGES), "a viewer page without a check here (or one gone)"
    from src.viz.serve import make_server

    local, local_url = make_server(REPO / "docs" / "viewer" / "data" / "sequence_box.glb")
    threading.Thread(target=local.serve_forever, daemon=True).start()

    async def run(ws_url: str, base: str) -> dict:
        import websockets

        out = {}
        async with websockets.connect(ws_url, max_size=None) as ws:
            tools = checker.DevTools(ws)
            for domain in ("Page", "Runtime", "Log", "Network"):
                await tools.call(f"{domain}.enable")
            for page, times in PAGES.items():
                out[page] = (await view(tools, base + page, [t for t, _ in times]), checker.errors_of(tools.events))
            out["serve"] = (await view(tools, local_url, [0.5, 11.0]), checker.errors_of(tools.events))
        return out

    try:
        with checker.serve(site) as base, checker.browser(checker.chromium_binary()) as ws_url:
            results = asyncio.run(run(ws_url, base))
    finally:
        local.shutdown()
        local.server_close()
    for page, (shots, errors) in results.items():
        check_pictures(page, shots, errors)
        for (t, stage), shot in zip(PAGES.get(page, ()), shots):
            if stage:
                assert shot["stage"] == stage, (page, t, shot["stage"])
    # a single file served alone takes its stages from its own metadata
    assert [s["stage"] for s in results["serve"][0]] == ["box · grasp", "box · articulate"]
