"""SAPIEN's PhysX GPU library: where it must be, fetching or installing it ahead, and the check before a GPU env.

No SAPIEN wheel contains the GPU half of PhysX. ``sapien.physx.enable_gpu()`` (SAPIEN 3.0.3,
``sapien/physx/__init__.py``) looks for ``~/.sapien/physx/<PhysX version>/libPhysXGpu_64.so`` and,
when it is missing, downloads
``https://github.com/sapien-sim/physx-precompiled/releases/download/<PhysX version>/linux-so.zip``
with no timeout and unzips it there; ManiSkill calls it when the first GPU env is made. A GPU node
without network (most clusters' compute nodes) then hangs or fails deep inside SAPIEN. Here:

- :func:`prepare_gpu_backend` runs before a GPU env builds anything (``HandObjectEnv.__init__``):
  with the library present it enables the GPU; without it and without a network it raises one line
  that names the file, the folder, the URL and the two commands below, in well under a second;
  with a network it fetches the library first, with a timeout.
- ``python -m src.prepare physx_gpu=true`` fetches it ahead (:func:`fetch`; on a login node, say);
  ``python -m src.prepare physx_gpu_lib=<libPhysXGpu_64.so or linux-so.zip>`` installs a file the
  user brought (:func:`install`).
- :func:`enable_gpu` is SAPIEN's, except that it also loads the driver as ``libcuda.so.1``: SAPIEN
  opens ``libcuda.so``, which containers with only the driver's ``libcuda.so.1`` lack.
"""

from __future__ import annotations

import ctypes
import os
import platform
import shutil
import tempfile
import threading
import time
import urllib.error
import urllib.request
import zipfile
from dataclasses import dataclass
from pathlib import Path

URL = "https://github.com/sapien-sim/physx-precompiled/releases/download/{version}/{archive}"
#: Seconds the network probe may take: the no-network message must come at once.
PROBE_TIMEOUT_S = 0.8
#: Seconds without a byte from the server before a fetch gives up (SAPIEN's own has no limit).
FETCH_TIMEOUT_S = 60.0
FETCH_COMMAND = "python -m src.prepare physx_gpu=true"
INSTALL_COMMAND = "python -m src.prepare physx_gpu_lib=<path to libPhysXGpu_64.so or linux-so.zip>"
GPU_BACKENDS = ("physx_cuda", "gpu", "cuda")
ELF_MAGIC = b"\x7fELF"


class PhysxGpuLibraryMissing(FileNotFoundError):
    """The PhysX GPU library is absent and cannot be fetched here."""


@dataclass(frozen=True)
class PhysxGpuLibrary:
    """Where SAPIEN loads its PhysX GPU library from, and where it would download it."""

    version: str  # SAPIEN's PhysX build, e.g. 105.1-physx-5.3.1.patch0
    folder: Path  # ~/.sapien/physx/<version>
    path: Path  # <folder>/libPhysXGpu_64.so
    url: str  # the release archive SAPIEN downloads

    @property
    def present(self) -> bool:
        return self.path.is_file()


def library(version: str | None = None) -> PhysxGpuLibrary:
    """The library of the installed SAPIEN (or of PhysX build ``version``), by SAPIEN's own rules."""
    if version is None:
        import sapien.physx

        version = sapien.physx.version()
    folder = Path.home() / ".sapien" / "physx" / version
    system, machine = platform.system(), platform.machine()
    if system == "Windows":
        name, archive = "PhysXGpu_64.dll", "windows-dll.zip"
    elif system == "Linux" and machine in ("x86_64", "AMD64"):
        name, archive = "libPhysXGpu_64.so", "linux-so.zip"
    elif system == "Linux" and machine in ("aarch64", "arm64"):
        name, archive = "libPhysXGpu_64.so", "linux-aarch64-so.zip"
    else:
        raise OSError(f"SAPIEN has no PhysX GPU library for {system} {machine}; use sim=cpu")
    return PhysxGpuLibrary(version, folder, folder / name, URL.format(version=version, archive=archive))


def is_gpu_backend(sim_backend: str | None, num_envs: int = 1) -> bool:
    """Whether ManiSkill runs ``sim_backend`` on GPU PhysX ("auto": with more than one env)."""
    name = str(sim_backend or "auto").split(":")[0]
    return name in GPU_BACKENDS or (name == "auto" and int(num_envs) > 1)


def missing_message(lib: PhysxGpuLibrary, why: str = "and there is no network here to download it") -> str:
    """The one line that says what is missing, where it goes, where it comes from and how to get it."""
    return (
        f"GPU PhysX (sim=gpu) needs SAPIEN's PhysX GPU library {lib.path}, which is missing, {why}. "
        f"On a machine with network run `{FETCH_COMMAND}` (it downloads {lib.url} into {lib.folder}), "
        f"or bring the .so or .zip and run `{INSTALL_COMMAND}`; or use sim=cpu"
    )


def network_reachable(url: str, timeout: float = PROBE_TIMEOUT_S) -> bool:
    """Whether ``url``'s server answers an HTTP request (any status) within ``timeout`` seconds.

    An answer, not an open TCP connection: some sandboxes and firewalls accept every connection and
    route none. The request goes through the environment's proxy, like the download. The name
    lookup has no timeout of its own, so the probe runs in a thread that is waited for ``timeout``
    seconds at most. A slow network reads as none: the message then names the explicit command.
    """

    class NoRedirect(urllib.request.HTTPRedirectHandler):
        def redirect_request(self, *args, **kwargs):
            return None  # the redirect itself is the answer

    opener = urllib.request.build_opener(NoRedirect)
    result = []

    def probe():
        try:
            with opener.open(urllib.request.Request(url, method="HEAD"), timeout=timeout):
                result.append(True)
        except urllib.error.HTTPError:
            result.append(True)
        except (OSError, ValueError):
            result.append(False)

    thread = threading.Thread(target=probe, daemon=True)
    thread.start()
    thread.join(timeout)
    return bool(result and result[0])


def _check_library_file(path: Path, what: str) -> None:
    with path.open("rb") as f:
        head = f.read(4)
    if head != ELF_MAGIC and platform.system() != "Windows":
        raise ValueError(
            f"{what} is not a shared library (it does not start with the ELF header; "
            f"an HTML error page saved as a download looks like this)"
        )


def install(source: str | Path, lib: PhysxGpuLibrary | None = None) -> Path:
    """Put a library file the user brought (the ``.so`` itself or SAPIEN's release ``.zip``) where SAPIEN loads it."""
    lib = lib or library()
    source = Path(source).expanduser()
    if not source.is_file():
        raise ValueError(
            f"physx_gpu_lib={source} does not exist; pass the path of {lib.path.name} or of the "
            f"release archive {lib.url.rsplit('/', 1)[1]} ({lib.url})"
        )
    lib.folder.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=lib.folder, prefix=".install-"))
    try:
        if zipfile.is_zipfile(source):
            with zipfile.ZipFile(source) as z:
                members = [m for m in z.infolist() if not m.is_dir()]
                found = [m for m in members if Path(m.filename).name == lib.path.name]
                if not found:
                    raise ValueError(
                        f"physx_gpu_lib={source} holds no {lib.path.name} "
                        f"(it holds {[m.filename for m in members][:5]})"
                    )
                # SAPIEN unzips the whole archive into the folder; its members are flat.
                for m in members:
                    name = Path(m.filename).name
                    with z.open(m) as src, (staging / name).open("wb") as dst:
                        shutil.copyfileobj(src, dst)
        else:
            if source.name != lib.path.name and source.suffix != ".so":
                raise ValueError(f"physx_gpu_lib={source} is neither {lib.path.name} nor a .zip holding it")
            shutil.copyfile(source, staging / lib.path.name)
        _check_library_file(staging / lib.path.name, f"physx_gpu_lib={source}")
        for item in staging.iterdir():
            os.replace(item, lib.folder / item.name)  # atomic: SAPIEN never sees half a file
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return lib.path


def fetch(lib: PhysxGpuLibrary | None = None, timeout: float = FETCH_TIMEOUT_S, log=print) -> Path:
    """Download SAPIEN's release archive of the library and install it (the network's ``physx_gpu=true``)."""
    lib = lib or library()
    lib.folder.mkdir(parents=True, exist_ok=True)
    archive = lib.folder / f".download-{os.getpid()}.zip"
    log(f"[physx_gpu] downloading {lib.url} -> {lib.folder}")
    t0 = time.time()
    try:
        try:
            with urllib.request.urlopen(lib.url, timeout=timeout) as response, archive.open("wb") as out:
                shutil.copyfileobj(response, out, length=1 << 20)
        except OSError as e:  # URLError, timeouts and refused connections are all OSErrors
            raise PhysxGpuLibraryMissing(missing_message(lib, f"and downloading it failed ({e})")) from None
        size = archive.stat().st_size
        try:
            path = install(archive, lib)
        except ValueError as e:  # e.g. a proxy's error page instead of the archive
            raise PhysxGpuLibraryMissing(missing_message(lib, f"and what was downloaded is not it ({e})")) from None
    finally:
        archive.unlink(missing_ok=True)
    log(f"[physx_gpu] {size / 2**20:.1f} MiB in {time.time() - t0:.0f} s -> {path}")
    return path


def _load_driver() -> None:
    """Load the CUDA driver library globally, as SAPIEN does, also where only ``libcuda.so.1`` exists."""
    errors = []
    for name in ("libcuda.so", "libcuda.so.1"):
        try:
            ctypes.CDLL(name, ctypes.RTLD_GLOBAL)
            return
        except OSError as e:
            errors.append(str(e))
    raise OSError(
        "GPU PhysX needs the NVIDIA driver's libcuda.so (or libcuda.so.1), which the loader does not "
        f"find ({'; '.join(errors)}); add its folder to LD_LIBRARY_PATH"
    )


def enable_gpu(lib: PhysxGpuLibrary | None = None) -> None:
    """``sapien.physx.enable_gpu()`` for a library already in place, with the ``libcuda.so.1`` fallback."""
    import sapien.physx as physx

    if physx.is_gpu_enabled():
        return
    lib = lib or library()
    if platform.system() != "Linux" or not hasattr(physx, "_enable_gpu"):
        physx.enable_gpu()  # SAPIEN's own steps (the library is in place, so it downloads nothing)
        return
    _load_driver()
    ctypes.CDLL(str(lib.path), ctypes.RTLD_LOCAL)
    physx._enable_gpu()


def prepare_gpu_backend(sim_backend: str | None, num_envs: int = 1) -> None:
    """Before a GPU env is built: a CUDA device, the PhysX GPU library (fetched if there is a network), GPU enabled.

    Does nothing for a CPU backend or when GPU PhysX is already enabled in this process.
    """
    if not is_gpu_backend(sim_backend, num_envs):
        return
    import sapien.physx
    import torch

    if sapien.physx.is_gpu_enabled():
        return
    if not torch.cuda.is_available():
        raise OSError(
            f"sim_backend={sim_backend} (sim=gpu) needs a CUDA GPU, and torch finds none on this machine; use sim=cpu"
        )
    lib = library()
    if not lib.present:
        if not network_reachable(lib.url):
            raise PhysxGpuLibraryMissing(missing_message(lib))
        fetch(lib)
    enable_gpu(lib)
