"""Play exported motions in the browser: ``python -m src.viz.serve <file.glb | run dir>``.

    python -m src.viz.serve outputs/generate/<time>            # every .glb of a run dir, chain first
    python -m src.viz.serve outputs/generate/<time>/chain.glb   # one file
    python -m src.viz.serve <run dir> --port 8000 --no-browser

Serves, on 127.0.0.1 only, the viewer page of the docs site (orbit, play/pause, scrub, speed, the
stage label) for the ``.glb`` files that ``src.viz.export``, ``src.generate`` and ``src.evaluate
eval.save_motions=true`` write, and opens it in the default browser. A folder with several files
gets an index page. ``chain.glb`` takes its stage labels from the ``sequence.json`` beside it.

The page's JavaScript (``web/viewer/``: three.js from the npm registry, bundled with esbuild) is
built on first use, and again when its sources change: that needs Node.js and npm once
(:func:`viewer_bundle`; ``make docs`` builds the same bundle into the docs site).
"""

from __future__ import annotations

import argparse
import hashlib
import html
import http.server
import shutil
import subprocess
import sys
import threading
import urllib.parse
import webbrowser
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
VIEWER_DIR = REPO / "web" / "viewer"
BUNDLE = VIEWER_DIR / "dist" / "viewer.js"
#: the files the bundle is made from; a change to any of them rebuilds it
SOURCES = ("package.json", "package-lock.json", "src")


class ViewerBuildError(RuntimeError):
    """The viewer's JavaScript could not be bundled; the message says what to install or fix."""


def sources_digest(folder: Path = VIEWER_DIR) -> str:
    h = hashlib.sha256()
    for name in SOURCES:
        path = folder / name
        for file in sorted(path.rglob("*") if path.is_dir() else [path]):
            if file.is_file():
                h.update(file.relative_to(folder).as_posix().encode() + b"\0" + file.read_bytes() + b"\0")
    return h.hexdigest()


def _npm(args: list[str], folder: Path, timeout: float) -> None:
    npm = shutil.which("npm")
    if npm is None:
        raise ViewerBuildError(
            "the 3D viewer's JavaScript (web/viewer/) is bundled from the npm registry: install "
            "Node.js and npm (Debian: apt-get install npm), then run the command again"
        )
    try:
        done = subprocess.run([npm, *args], cwd=folder, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        raise ViewerBuildError(f"`npm {' '.join(args)}` in {folder} took over {timeout:.0f} s") from None
    if done.returncode != 0:
        tail = "\n".join((done.stdout + done.stderr).strip().splitlines()[-15:])
        raise ViewerBuildError(f"`npm {' '.join(args)}` in {folder} failed (exit {done.returncode}):\n{tail}")


def viewer_bundle(folder: Path = VIEWER_DIR) -> Path:
    """``dist/viewer.js`` of the viewer's sources, (re)built where it is missing or older than them:
    ``npm ci`` (the locked three.js and esbuild, once per lock file) then ``npm run build``."""
    bundle, stamp = folder / "dist" / "viewer.js", folder / "dist" / "viewer.js.sha256"
    digest = sources_digest(folder)
    if bundle.is_file() and stamp.is_file() and stamp.read_text().strip() == digest:
        return bundle
    lock = hashlib.sha256((folder / "package-lock.json").read_bytes()).hexdigest()
    installed = folder / "node_modules" / ".artigrasp-lock.sha256"
    if not (installed.is_file() and installed.read_text().strip() == lock):
        # --ignore-scripts: esbuild's install script only checks its binary, which its own
        # platform package (an optional dependency) already holds.
        _npm(["ci", "--ignore-scripts", "--no-audit", "--no-fund", "--loglevel=error"], folder, timeout=600)
        installed.write_text(lock + "\n")
    stamp.unlink(missing_ok=True)
    _npm(["run", "--silent", "build"], folder, timeout=300)
    if not bundle.is_file():
        raise ViewerBuildError(f"`npm run build` in {folder} wrote no {bundle}")
    stamp.write_text(digest + "\n")
    return bundle


# --- pages -----------------------------------------------------------------------------------------
def viewer_markup(model_url: str, sequence_url: str | None = None) -> str:
    """The element the viewer fills (the docs' viewer pages hold the same)."""
    sequence = f' data-sequence="{html.escape(sequence_url)}"' if sequence_url else ""
    return f'<div class="artigrasp-viewer" data-model="{html.escape(model_url)}"{sequence}></div>'


PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><meta name="viewport" content="width=device-width, initial-scale=1">
<title>{title}</title>
<style>body {{ font: 15px/1.5 sans-serif; max-width: 1100px; margin: 1.5em auto; padding: 0 1em; color: #222; }}
a {{ color: #3f51b5; }} code {{ font-size: 0.9em; }}</style></head>
<body><h1 style="font-size: 1.3em">{title}</h1>
{body}
</body></html>
"""


def glb_files(root: Path) -> list[Path]:
    """The ``.glb`` files of a run dir (``chain.glb`` first, then by name), or the one file."""
    if root.is_file():
        return [root]
    files = sorted(root.rglob("*.glb"), key=lambda p: (p.name != "chain.glb", p.relative_to(root).as_posix()))
    return files


def sequence_for(glb: Path) -> Path | None:
    """The ``sequence.json`` whose segments and stages are those of ``glb`` (a chain's)."""
    candidate = glb.with_name("sequence.json")
    return candidate if glb.stem == "chain" and candidate.is_file() else None


def served_files(root: Path) -> dict[str, Path]:
    """URL path (below ``/files/``) -> file: the ``.glb`` files and their ``sequence.json``, nothing else."""
    base = root if root.is_dir() else root.parent
    out = {}
    for glb in glb_files(root):
        for file in (glb, sequence_for(glb)):
            if file is not None:
                out[file.relative_to(base).as_posix()] = file
    return out


def viewer_page(base: Path, glb: Path, multiple: bool) -> str:
    """The page of one file (``base``: the folder URLs are relative to)."""
    rel = glb.relative_to(base).as_posix()
    sequence = sequence_for(glb)
    seq_url = "/files/" + urllib.parse.quote(sequence.relative_to(base).as_posix()) if sequence else None
    back = '<p><a href="/">all motions</a></p>\n' if multiple else ""
    body = (
        f"{back}{viewer_markup('/files/' + urllib.parse.quote(rel), seq_url)}\n"
        f"<p>Drag to orbit, scroll to zoom, right-drag to pan. File: <code>{html.escape(str(glb))}</code></p>\n"
        '<script type="module" src="/viewer.js"></script>'
    )
    return PAGE.format(title=html.escape(rel), body=body)


def index_page(base: Path, files: list[Path]) -> str:
    items = "\n".join(
        f'<li><a href="/view/{urllib.parse.quote(p.relative_to(base).as_posix())}">'
        f"{html.escape(p.relative_to(base).as_posix())}</a> ({p.stat().st_size // 1024} KB)</li>"
        for p in files
    )
    return PAGE.format(title=html.escape(str(base)), body=f"<ul>\n{items}\n</ul>")


def make_handler(root: Path, bundle: Path):
    """A request handler serving the pages, the bundle and the motion files under ``root`` (no other file)."""
    root = root.resolve()
    base = root if root.is_dir() else root.parent

    class Handler(http.server.BaseHTTPRequestHandler):
        def log_message(self, format, *args):  # quiet: the command prints its own line
            pass

        def send(self, status: int, body: bytes, kind: str) -> None:
            self.send_response(status)
            self.send_header("Content-Type", kind)
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            if self.command != "HEAD":
                self.wfile.write(body)

        def do_HEAD(self):
            self.do_GET()

        def page(self, text: str) -> None:
            self.send(200, text.encode(), "text/html; charset=utf-8")

        def do_GET(self):  # http.server's name
            path = urllib.parse.unquote(urllib.parse.urlsplit(self.path).path)
            files = served_files(root)  # afresh: a run still writing adds files
            glbs = [f for f in files.values() if f.suffix == ".glb"]
            if path == "/viewer.js":
                return self.send(200, bundle.read_bytes(), "text/javascript; charset=utf-8")
            if path == "/favicon.ico":
                return self.send(204, b"", "image/x-icon")
            if path == "/" and glbs:
                return self.page(viewer_page(base, glbs[0], False) if len(glbs) == 1 else index_page(base, glbs))
            if path.startswith("/view/") and path[6:].endswith(".glb") and path[6:] in files:
                return self.page(viewer_page(base, files[path[6:]], len(glbs) > 1))
            if path.startswith("/files/") and path[7:] in files:
                file = files[path[7:]]
                return self.send(
                    200, file.read_bytes(), "model/gltf-binary" if file.suffix == ".glb" else "application/json"
                )
            self.send(404, b"not found", "text/plain; charset=utf-8")

    return Handler


def make_server(target: str | Path, port: int = 0, host: str = "127.0.0.1"):
    """An HTTP server (not yet serving) for ``target`` -> (server, its URL)."""
    root = Path(target).expanduser()
    if not root.exists():
        raise FileNotFoundError(
            f"{target}: no such file or folder; pass a .glb (python -m src.viz.export "
            "motion=<file.npz> writes one) or a run dir holding some"
        )
    if root.is_file() and root.suffix != ".glb":
        hint = f"; export it first: python -m src.viz.export motion={target}" if root.suffix == ".npz" else ""
        raise ValueError(f"{target}: not a .glb file{hint}")
    if root.is_dir() and not glb_files(root):
        npz = next(root.rglob("*.npz"), None)
        hint = f"; export its motion files first: python -m src.viz.export motion={target}" if npz else ""
        raise FileNotFoundError(f"{target}: no .glb files in this folder{hint}")
    bundle = viewer_bundle()
    server = http.server.ThreadingHTTPServer((host, port), make_handler(root, bundle))
    return server, f"http://{host}:{server.server_address[1]}/"


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m src.viz.serve", description=__doc__.split("\n\n")[0])
    parser.add_argument("target", help="a .glb file or a folder (a run dir) with .glb files")
    parser.add_argument("--port", type=int, default=0, help="port on 127.0.0.1 (default: a free one)")
    parser.add_argument("--no-browser", action="store_true", help="print the address, open no browser")
    return parser.parse_args(argv)


def main(argv=None) -> None:
    args = parse_args(argv)
    try:
        server, url = make_server(args.target, args.port)
    except (OSError, ValueError, ViewerBuildError) as e:
        print(f"error: {e}", file=sys.stderr)
        raise SystemExit(1) from None
    print(f"[serve] {url}  ({len(glb_files(Path(args.target).expanduser()))} motion file(s); Ctrl-C stops)", flush=True)
    if not args.no_browser:
        threading.Timer(0.3, webbrowser.open, args=(url,)).start()
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()


if __name__ == "__main__":
    main()
