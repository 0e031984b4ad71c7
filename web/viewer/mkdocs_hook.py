"""mkdocs hook (mkdocs.yml ``hooks:``): the 3D viewer's JavaScript in the built site.

Bundles ``web/viewer/`` (three.js from the npm registry, esbuild; ``src.viz.serve.viewer_bundle``,
rebuilt only when its sources change) before the build and writes it to ``<site>/viewer/viewer.js``,
the script the viewer pages (``docs/viewer/``) load. The site loads nothing from other hosts.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

from mkdocs.exceptions import PluginError

REPO = Path(__file__).resolve().parents[2]
SITE_PATH = Path("viewer") / "viewer.js"
_bundle: Path | None = None


def on_pre_build(config, **kwargs) -> None:
    global _bundle
    if str(REPO) not in sys.path:
        sys.path.insert(0, str(REPO))
    from src.viz.serve import ViewerBuildError, viewer_bundle

    try:
        _bundle = viewer_bundle()
    except ViewerBuildError as e:
        raise PluginError(f"the docs' 3D viewer pages need their script: {e}") from None


def on_post_build(config, **kwargs) -> None:
    target = Path(config["site_dir"]) / SITE_PATH
    target.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(_bundle, target)
