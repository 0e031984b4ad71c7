"""Convex decomposition (CoACD) with an on-disk cache.

PhysX only collides convex shapes against dynamic bodies, so every non-convex
link mesh is split into convex hulls.  CoACD takes seconds per mesh and the
hulls must not change between regenerations (the committed URDFs list them),
so results are cached under a key that covers everything that can change the
output: the mesh, the parameters and the CoACD version.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import trimesh

# Hull vertices are snapped to this grid (1 µm) both when freshly computed and
# when read from the cache, so a cache hit and a fresh run return the same data.
_DECIMALS = 6
# Relative tolerance for "already convex": the hull adds no volume.
_CONVEX_RTOL = 1e-4
CACHE_FORMAT = 1


def _coacd_version() -> str:
    try:
        from importlib.metadata import version

        return version("coacd")
    except Exception:  # pragma: no cover - metadata missing in odd installs
        return "unknown"


def is_convex(mesh: trimesh.Trimesh, rtol: float = _CONVEX_RTOL) -> bool:
    """True for a closed mesh whose convex hull encloses no extra volume."""
    if not mesh.is_watertight or mesh.volume <= 0:
        return False
    hull_vol = mesh.convex_hull.volume
    return abs(hull_vol - mesh.volume) <= rtol * hull_vol


def mesh_key(mesh: trimesh.Trimesh, **params) -> str:
    """Hash of geometry + decomposition parameters (+ CoACD version)."""
    h = hashlib.sha256()
    # Rounding keeps the key stable against last-bit float noise from the
    # mesh construction (rotations, booleans) on different machines.
    v = np.round(np.asarray(mesh.vertices, dtype=np.float64), 9) + 0.0
    f = np.asarray(mesh.faces, dtype=np.int64)
    h.update(v.tobytes())
    h.update(f.tobytes())
    meta = dict(params, coacd=_coacd_version(), fmt=CACHE_FORMAT)
    h.update(json.dumps(meta, sort_keys=True).encode())
    return h.hexdigest()


def _snap(vertices) -> np.ndarray:
    return np.round(np.asarray(vertices, dtype=np.float64), _DECIMALS) + 0.0


def _hulls_from_parts(parts) -> list[trimesh.Trimesh]:
    hulls = []
    for verts, faces in parts:
        # Re-hull after snapping: CoACD's faces are fine, but the snap can
        # leave a sliver face inverted; PhysX hulls the points anyway, this
        # just keeps the exported OBJ a valid closed convex mesh.
        m = trimesh.Trimesh(_snap(verts), np.asarray(faces, dtype=np.int64), process=True)
        hull = m.convex_hull
        hull.vertices = _snap(hull.vertices)
        hulls.append(hull)
    return hulls


def _cache_path(cache_dir: Path, key: str) -> Path:
    return Path(cache_dir) / f"{key[:20]}.hulls.json"


def _load_cache(path: Path, key: str) -> list[trimesh.Trimesh] | None:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    # A truncated prefix collision is astronomically unlikely, but a stale
    # file with a different full key must never be returned.
    if data.get("key") != key:
        return None
    return [
        trimesh.Trimesh(np.asarray(h["v"], dtype=np.float64), np.asarray(h["f"], dtype=np.int64), process=False)
        for h in data["hulls"]
    ]


def _save_cache(path: Path, key: str, params: dict, hulls: list[trimesh.Trimesh]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {
        "key": key,
        "params": params,
        "coacd": _coacd_version(),
        "hulls": [
            {"v": [[float(x) for x in row] for row in h.vertices], "f": h.faces.tolist()} for h in hulls
        ],
    }
    # Compact separators: the cache is committed next to the assets.
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, separators=(",", ":")) + "\n")
    tmp.replace(path)


def run_coacd(mesh: trimesh.Trimesh, *, threshold: float, max_hulls: int, seed: int) -> list[trimesh.Trimesh]:
    """Uncached CoACD call with the project's fixed settings."""
    import coacd

    coacd.set_log_level("error")
    parts = coacd.run_coacd(
        coacd.Mesh(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)),
        threshold=float(threshold),
        max_convex_hull=int(max_hulls),
        seed=int(seed),
        # Our inputs come from trimesh/manifold and are already manifold;
        # forcing "off" keeps CoACD from remeshing them (slow, and the
        # remesher's output is one more thing that could drift).
        preprocess_mode="off",
    )
    return _hulls_from_parts(parts)


def decompose(
    mesh: trimesh.Trimesh,
    *,
    threshold: float = 0.05,
    max_hulls: int = 16,
    seed: int = 0,
    cache_dir: str | Path | None = None,
) -> list[trimesh.Trimesh]:
    """Split ``mesh`` into convex hulls.

    A convex input is returned as-is (``[mesh]``): CoACD would only
    approximate it.  With ``cache_dir`` the result is read from / written to
    ``<cache_dir>/<key>.hulls.json``.
    """
    if is_convex(mesh):
        return [mesh]
    params = {"threshold": float(threshold), "max_hulls": int(max_hulls), "seed": int(seed)}
    key = mesh_key(mesh, **params)
    if cache_dir is not None:
        path = _cache_path(Path(cache_dir), key)
        cached = _load_cache(path, key)
        if cached is not None:
            return cached
    hulls = run_coacd(mesh, **params)
    if cache_dir is not None:
        _save_cache(path, key, params, hulls)
    return hulls
