"""Open every page of a built docs site in headless Chromium and check it: ``python scripts/browser_check.py site``.

Serves the site with ``python -m http.server`` bound to 127.0.0.1, drives Chromium over the
DevTools protocol (the ``websockets`` package), and for each page records the console errors,
uncaught exceptions and failed loads, the images (natural and drawn size), the tables (rows and
drawn size), and a full-page screenshot (``--screenshots``). Prints one line per page and exits 1
if any page has an error, a broken image or an empty table.
"""

from __future__ import annotations

import argparse
import asyncio
import base64
import contextlib
import json
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

#: what the page reports about itself once loaded (run in the page)
PAGE_PROBE = """JSON.stringify({
  title: document.title,
  text: document.body ? document.body.innerText.length : 0,
  images: Array.from(document.querySelectorAll('article img')).map(i => ({
    src: i.getAttribute('src'), complete: i.complete, natural: [i.naturalWidth, i.naturalHeight],
    drawn: [i.getBoundingClientRect().width, i.getBoundingClientRect().height]})),
  tables: Array.from(document.querySelectorAll('article table')).map(t => ({
    rows: t.rows.length, drawn: [t.getBoundingClientRect().width, t.getBoundingClientRect().height]}))
})"""


def chromium_binary() -> str | None:
    return next((shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome") if shutil.which(n)), None)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def site_pages(site: Path) -> list[str]:
    """Site-relative URLs of every page (directory URLs), home first."""
    pages = sorted(p.parent.relative_to(site).as_posix() for p in site.rglob("index.html"))
    return ["" if p == "." else p + "/" for p in pages]


@contextlib.contextmanager
def serve(site: Path):
    port = free_port()
    server = subprocess.Popen(
        [sys.executable, "-m", "http.server", str(port), "--bind", "127.0.0.1", "--directory", str(site)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        for _ in range(100):
            with contextlib.suppress(OSError):
                urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=1).close()
                break
            time.sleep(0.1)
        yield f"http://127.0.0.1:{port}/"
    finally:
        server.terminate()
        server.wait(timeout=10)


@contextlib.contextmanager
def browser(binary: str):
    """Headless Chromium with DevTools on a free local port -> the page target's websocket URL."""
    profile = Path(tempfile.mkdtemp(prefix="chromium-profile-"))
    port = free_port()
    proc = subprocess.Popen(
        [
            binary,
            "--headless=new",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-dev-shm-usage",
            "--no-first-run",
            "--no-default-browser-check",
            "--hide-scrollbars",
            f"--remote-debugging-port={port}",
            "--remote-debugging-address=127.0.0.1",
            f"--user-data-dir={profile}",
            "--window-size=1280,900",
            "about:blank",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        targets = []
        for _ in range(200):
            with contextlib.suppress(OSError, ValueError):
                targets = json.load(urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=1))
                if any(t.get("type") == "page" for t in targets):
                    break
            time.sleep(0.1)
        page = next((t for t in targets if t.get("type") == "page"), None)
        if page is None:
            raise RuntimeError(f"{binary} started no page target on port {port}")
        yield page["webSocketDebuggerUrl"]
    finally:
        proc.terminate()
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(timeout=10)
        if proc.poll() is None:
            proc.kill()
        shutil.rmtree(profile, ignore_errors=True)


class DevTools:
    """The few DevTools calls needed: commands by id, events collected as they come."""

    def __init__(self, ws):
        self.ws, self.next_id, self.events = ws, 0, []

    async def call(self, method: str, timeout: float = 30.0, **params):
        self.next_id += 1
        mine = self.next_id
        await self.ws.send(json.dumps({"id": mine, "method": method, "params": params}))
        deadline = time.time() + timeout
        while True:
            message = json.loads(await asyncio.wait_for(self.ws.recv(), max(0.1, deadline - time.time())))
            if message.get("id") == mine:
                if "error" in message:
                    raise RuntimeError(f"{method}: {message['error']}")
                return message.get("result", {})
            if "method" in message:
                self.events.append(message)

    async def wait_event(self, name: str, timeout: float = 30.0) -> None:
        deadline = time.time() + timeout
        while not any(e["method"] == name for e in self.events):
            message = json.loads(await asyncio.wait_for(self.ws.recv(), max(0.1, deadline - time.time())))
            if "method" in message:
                self.events.append(message)

    async def drain(self, seconds: float) -> None:
        """Collect the events of the next ``seconds`` (late loads, deferred scripts)."""
        with contextlib.suppress(asyncio.TimeoutError):
            end = time.time() + seconds
            while time.time() < end:
                message = json.loads(await asyncio.wait_for(self.ws.recv(), end - time.time()))
                if "method" in message:
                    self.events.append(message)


def errors_of(events: list[dict]) -> list[str]:
    """Console errors, uncaught exceptions and failed loads among DevTools events."""
    out = []
    for e in events:
        p = e.get("params", {})
        if e["method"] == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
            out.append("console: " + " ".join(str(a.get("value", a.get("description", ""))) for a in p.get("args", [])))
        elif e["method"] == "Runtime.exceptionThrown":
            out.append("exception: " + p.get("exceptionDetails", {}).get("text", ""))
        elif e["method"] == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
            out.append(f"log: {p['entry'].get('text', '')} {p['entry'].get('url', '')}".strip())
        elif e["method"] == "Network.loadingFailed" and not p.get("canceled"):
            out.append(f"load failed: {p.get('errorText')}")
    return out


def problems_of(report: dict) -> list[str]:
    """What is wrong with one page's report (empty: nothing)."""
    found = list(report["errors"])
    for image in report["images"]:
        if not image["complete"] or min(image["natural"]) <= 0 or min(image["drawn"]) <= 0:
            found.append(f"image {image['src']} did not render (natural {image['natural']}, drawn {image['drawn']})")
    for i, table in enumerate(report["tables"]):
        if table["rows"] < 2 or min(table["drawn"]) <= 0:
            found.append(f"table {i} is empty or not drawn ({table})")
    if report["text"] <= 0:
        found.append("the page shows no text")
    return found


async def check_pages(ws_url: str, base: str, pages: list[str], shots: Path | None) -> list[dict]:
    import websockets

    reports = []
    async with websockets.connect(ws_url, max_size=None) as ws:
        tools = DevTools(ws)
        for domain in ("Page", "Runtime", "Log", "Network"):
            await tools.call(f"{domain}.enable")
        for page in pages:
            tools.events = []
            await tools.call("Page.navigate", url=base + page)
            await tools.wait_event("Page.loadEventFired")
            await tools.drain(0.7)
            probe = json.loads(
                (await tools.call("Runtime.evaluate", expression=PAGE_PROBE, returnByValue=True))["result"]["value"]
            )
            report = {"page": page or "(home)", "url": base + page, **probe, "errors": errors_of(tools.events)}
            if shots is not None:
                shot = await tools.call("Page.captureScreenshot", format="png", captureBeyondViewport=True)
                path = shots / ((page.strip("/").replace("/", "__") or "index") + ".png")
                path.write_bytes(base64.b64decode(shot["data"]))
                report["screenshot"] = str(path)
            report["problems"] = problems_of(report)
            reports.append(report)
    return reports


def check_site(site: str | Path, shots: str | Path | None = None, binary: str | None = None) -> list[dict]:
    site = Path(site)
    binary = binary or chromium_binary()
    if binary is None:
        raise FileNotFoundError("no chromium binary on PATH (Debian: apt-get install chromium)")
    if shots is not None:
        Path(shots).mkdir(parents=True, exist_ok=True)
    pages = site_pages(site)
    with serve(site) as base, browser(binary) as ws_url:
        return asyncio.run(check_pages(ws_url, base, pages, Path(shots) if shots else None))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python scripts/browser_check.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("site", help="a built site (mkdocs build)")
    parser.add_argument("--screenshots", default=None, help="folder for one PNG per page")
    args = parser.parse_args(argv)
    reports = check_site(args.site, args.screenshots)
    for r in reports:
        print(
            f"{r['page']:40s} images {len(r['images'])}  tables {len(r['tables'])}  "
            + ("OK" if not r["problems"] else "PROBLEMS: " + "; ".join(r["problems"]))
        )
    bad = [r for r in reports if r["problems"]]
    print(
        f"[browser] {len(reports)} pages, {len(bad)} with problems"
        + (f"; screenshots in {args.screenshots}" if args.screenshots else "")
    )
    raise SystemExit(1 if bad else 0)


if __name__ == "__main__":
    main()
