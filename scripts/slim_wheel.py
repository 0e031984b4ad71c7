#!/usr/bin/env python3
"""Rewrite a wheel without bundled data we never load, and fix its RECORD.

Used by ``scripts/fetch_gpu_wheels.sh`` for mani-skill: its 3.0.1 wheel is ~100 MB, almost all of it
robot meshes, textures and HDR environment maps for ManiSkill's own robots and scenes. This project
builds its hands and objects from the URDFs under ``assets/`` and runs with ``render_backend="none"``,
so none of them is read. What stays: every Python file, every JSON/XML/YAML/text file outside the
dropped folders (some are read when a task class is used, e.g. PartNet-Mobility metadata), the font
used for video captions, and the .dist-info. The version is unchanged (``mani_skill 3.0.1``), so
``pip install --no-deps`` takes it as the real thing; ``<dist-info>/SLIM.txt`` lists what was removed.

    python3 scripts/slim_wheel.py IN.whl OUT_DIR [--drop-prefix P ...] [--drop-ext E ...]
"""

from __future__ import annotations

import argparse
import base64
import hashlib
import sys
import zipfile
from pathlib import Path

# Defaults for mani-skill 3.0.1 (paths inside the wheel).
DROP_PREFIXES = (
    "mani_skill/assets/robots/",  # ManiSkill's robots: URDF/MJCF + meshes (~160 MB)
    "mani_skill/assets/environment_maps/",  # default.hdr (33 MB), only for rendering
    "mani_skill/assets/deformable_manipulation/",
)
# Meshes, textures and environment maps anywhere in the package (scene builders, task assets).
DROP_EXTS = (
    ".glb",
    ".gltf",
    ".stl",
    ".obj",
    ".mtl",
    ".dae",
    ".ply",
    ".hdr",
    ".exr",
    ".ktx",
    ".ktx2",
    ".png",
    ".jpg",
    ".jpeg",
)


def record_hash(data: bytes) -> str:
    digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
    return f"sha256={digest}"


def dropped(name: str, prefixes: tuple[str, ...], exts: tuple[str, ...]) -> bool:
    if name.split("/", 1)[0].endswith(".dist-info"):
        return False
    return name.startswith(prefixes) or name.lower().endswith(exts)


def slim(src: Path, out_dir: Path, prefixes: tuple[str, ...], exts: tuple[str, ...]) -> Path:
    out_dir.mkdir(parents=True, exist_ok=True)
    dst = out_dir / src.name
    if dst.resolve() == src.resolve():
        raise SystemExit(f"slim_wheel: output {dst} would overwrite the input")
    with zipfile.ZipFile(src) as zin:
        infos = zin.infolist()
        records = [i.filename for i in infos if i.filename.endswith(".dist-info/RECORD")]
        if len(records) != 1:
            raise SystemExit(f"slim_wheel: {src.name}: expected one .dist-info/RECORD, found {records}")
        record_name = records[0]
        dist_info = record_name.rsplit("/", 1)[0]
        slim_name = f"{dist_info}/SLIM.txt"

        keep, drop = [], []
        for info in infos:
            if info.is_dir() or info.filename in (record_name, slim_name):
                continue
            (drop if dropped(info.filename, prefixes, exts) else keep).append(info)
        if not drop:
            raise SystemExit(f"slim_wheel: {src.name}: nothing matched the drop rules; wrong wheel?")

        dropped_bytes = sum(i.file_size for i in drop)
        note = "\n".join(
            [
                f"Slimmed by artigrasp-ms scripts/slim_wheel.py from {src.name}",
                f"({src.stat().st_size} bytes). Removed {len(drop)} files, {dropped_bytes} bytes uncompressed:",
                "  prefixes: " + " ".join(prefixes),
                "  extensions: " + " ".join(exts),
                "",
                *(i.filename for i in drop),
                "",
            ]
        ).encode()

        # The kept files are copied byte for byte, so their RECORD lines stay valid; only the dropped
        # files' lines go, and SLIM.txt gets one.
        old_record = zin.read(record_name).decode().splitlines()
        drop_names = {i.filename for i in drop}
        lines = []
        for line in old_record:
            path = line.split(",", 1)[0]
            if not line.strip() or path in drop_names or path in (record_name, slim_name):
                continue
            lines.append(line)
        lines.append(f"{slim_name},{record_hash(note)},{len(note)}")
        lines.append(f"{record_name},,")
        record = ("\n".join(lines) + "\n").encode()

        tmp = dst.with_suffix(".tmp")
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=9) as zout:
            for info in keep:
                zout.writestr(info, zin.read(info.filename), compress_type=zipfile.ZIP_DEFLATED, compresslevel=9)
            zout.writestr(slim_name, note)
            zout.writestr(record_name, record)
        tmp.replace(dst)

    check(dst)
    print(
        f"slim_wheel: {src.name}: {src.stat().st_size / 2**20:.1f} MiB -> {dst.stat().st_size / 2**20:.1f} MiB "
        f"({len(drop)} files dropped, {len(keep)} kept)"
    )
    return dst


def check(path: Path) -> None:
    """Every file is in RECORD with a matching hash, and RECORD names no missing file."""
    with zipfile.ZipFile(path) as z:
        record_name = next(n for n in z.namelist() if n.endswith(".dist-info/RECORD"))
        rows = {}
        for line in z.read(record_name).decode().splitlines():
            if line.strip():
                p, h, _size = line.rsplit(",", 2)
                rows[p] = h
        names = {n for n in z.namelist() if not n.endswith("/")}
        missing = sorted(set(rows) - names)
        unlisted = sorted(names - set(rows))
        bad = [n for n in names if n != record_name and rows.get(n) != record_hash(z.read(n))]
        if missing or unlisted or bad:
            raise SystemExit(
                f"slim_wheel: {path.name}: bad RECORD: missing {missing[:5]} unlisted {unlisted[:5]} bad hash {bad[:5]}"
            )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("wheel", type=Path)
    ap.add_argument("out_dir", type=Path)
    ap.add_argument(
        "--drop-prefix", action="append", help="path prefix inside the wheel (repeatable; replaces the defaults)"
    )
    ap.add_argument(
        "--drop-ext", action="append", help="file extension such as .glb (repeatable; replaces the defaults)"
    )
    args = ap.parse_args(argv)
    prefixes = tuple(args.drop_prefix) if args.drop_prefix else DROP_PREFIXES
    exts = tuple(e.lower() for e in args.drop_ext) if args.drop_ext else DROP_EXTS
    slim(args.wheel, args.out_dir, prefixes, exts)
    return 0


if __name__ == "__main__":
    sys.exit(main())
