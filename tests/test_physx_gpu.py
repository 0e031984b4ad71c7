"""SAPIEN's PhysX GPU library (src.envs.physx_gpu, ``python -m src.prepare physx_gpu...``) and the GPU
memory config, on the CPU: a fake home folder, CUDA and the network faked where a test says so."""

from __future__ import annotations

import ctypes
import inspect
import os
import subprocess
import sys
import time
import urllib.error
import zipfile
from pathlib import Path

import gymnasium as gym
import pytest
import sapien.physx
import torch

import src.envs  # noqa: F401
from src.envs import physx_gpu
from src.envs.factory import make_batched_env
from tests.conftest import compose_cfg

REPO = Path(__file__).resolve().parents[1]
#: A file that passes for the library: the ELF header, then anything.
FAKE_SO = b"\x7fELF" + b"\0" * 60


@pytest.fixture
def home(tmp_path, monkeypatch):
    """An empty home folder (SAPIEN looks in ~/.sapien)."""
    folder = tmp_path / "home"
    folder.mkdir()
    monkeypatch.setenv("HOME", str(folder))
    return folder


@pytest.fixture
def gpu_machine(monkeypatch):
    """torch reports a CUDA device; the real GPU enable is recorded instead of run."""
    enabled = []
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(physx_gpu, "enable_gpu", lambda lib=None: enabled.append(lib))
    return enabled


def test_the_library_is_where_sapien_looks_and_downloads_from(home):
    """Checked against SAPIEN's own enable_gpu, so a SAPIEN upgrade that moves it fails here."""
    lib = physx_gpu.library()
    version = sapien.physx.version()
    assert lib.folder == home / ".sapien" / "physx" / version and lib.path == lib.folder / "libPhysXGpu_64.so"
    assert lib.url == f"https://github.com/sapien-sim/physx-precompiled/releases/download/{version}/linux-so.zip"
    source = inspect.getsource(sapien.physx.enable_gpu)
    assert 'Path.home() / ".sapien" / "physx" / physx_version' in source
    assert physx_gpu.URL.format(version="{physx_version}", archive="linux-so.zip") in source
    assert 'parent / "libPhysXGpu_64.so"' in source and not lib.present


@pytest.mark.parametrize(
    "backend, envs, gpu",
    [
        ("physx_cuda", 1, True),
        ("physx_cuda:1", 4, True),
        ("gpu", 1, True),
        ("cuda", 1, True),
        ("auto", 4, True),
        ("auto", 1, False),
        ("physx_cpu", 4, False),
        ("cpu", 1, False),
        (None, 1, False),
    ],
)
def test_which_backends_need_the_library(backend, envs, gpu):
    assert physx_gpu.is_gpu_backend(backend, envs) is gpu


def check_message(message: str, lib) -> None:
    assert "\n" not in message
    for part in (
        str(lib.path),
        str(lib.folder),
        lib.url,
        "python -m src.prepare physx_gpu=true",
        "python -m src.prepare physx_gpu_lib=",
    ):
        assert part in message, part


def test_gpu_env_without_library_or_network_fails_at_once_with_one_line(home, gpu_machine, monkeypatch):
    monkeypatch.setattr(physx_gpu, "network_reachable", lambda url, timeout=physx_gpu.PROBE_TIMEOUT_S: False)
    t0 = time.perf_counter()
    with pytest.raises(physx_gpu.PhysxGpuLibraryMissing) as err:
        gym.make("ArtiGrasp-Articulate-v1", num_envs=4, sim_backend="physx_cuda")
    elapsed = time.perf_counter() - t0
    assert elapsed < 1.0, f"{elapsed:.2f} s"
    check_message(str(err.value), physx_gpu.library())
    assert not gpu_machine and not sapien.physx.is_gpu_enabled()
    assert not any(home.iterdir())  # nothing written on the way


def test_training_and_benchmark_envs_stop_at_the_same_line(home, gpu_machine, monkeypatch):
    """sim=gpu through the factory that src.train, src.bench and src.evaluate use."""
    monkeypatch.setattr(physx_gpu, "network_reachable", lambda url, timeout=physx_gpu.PROBE_TIMEOUT_S: False)
    cfg = compose_cfg(["experiment=smoke", "sim=gpu", "sim.num_envs=8"])
    t0 = time.perf_counter()
    with pytest.raises(physx_gpu.PhysxGpuLibraryMissing, match="physx_gpu=true"):
        make_batched_env(cfg, ["right"], fix_base=True)
    assert time.perf_counter() - t0 < 1.0


def test_the_network_probe_gives_up_within_its_timeout():
    t0 = time.perf_counter()
    reachable = physx_gpu.network_reachable("https://10.255.255.1/none.zip", timeout=0.3)  # unroutable
    assert time.perf_counter() - t0 < 0.6 and reachable is False


def zip_with(path: Path, members: dict[str, bytes]) -> Path:
    with zipfile.ZipFile(path, "w") as z:
        for name, data in members.items():
            z.writestr(name, data)
    return path


class FakeResponse:
    def __init__(self, data: bytes):
        self.data, self.sent = data, False

    def read(self, n=-1):
        if self.sent:
            return b""
        self.sent = True
        return self.data

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def test_with_a_network_the_library_is_downloaded_with_a_timeout_then_enabled(home, gpu_machine, tmp_path, monkeypatch):
    archive = zip_with(tmp_path / "linux-so.zip", {"libPhysXGpu_64.so": FAKE_SO}).read_bytes()
    asked = []
    monkeypatch.setattr(physx_gpu, "network_reachable", lambda url, timeout=physx_gpu.PROBE_TIMEOUT_S: True)
    monkeypatch.setattr(
        physx_gpu.urllib.request,
        "urlopen",
        lambda url, timeout=None: asked.append((url, timeout)) or FakeResponse(archive),
    )
    physx_gpu.prepare_gpu_backend("physx_cuda", 4)
    lib = physx_gpu.library()
    assert asked == [(lib.url, physx_gpu.FETCH_TIMEOUT_S)]
    assert lib.path.read_bytes() == FAKE_SO and sorted(p.name for p in lib.folder.iterdir()) == [lib.path.name]
    assert gpu_machine == [lib]


def test_a_failed_download_is_the_same_one_line(home, monkeypatch):
    def refuse(url, timeout=None):
        raise urllib.error.URLError("connection refused")

    monkeypatch.setattr(physx_gpu.urllib.request, "urlopen", refuse)
    with pytest.raises(physx_gpu.PhysxGpuLibraryMissing, match="downloading it failed") as err:
        physx_gpu.fetch(log=lambda msg: None)
    check_message(str(err.value), physx_gpu.library())
    assert not list(physx_gpu.library().folder.iterdir())  # no partial download left behind


def test_a_download_that_is_not_the_library_is_refused(home, monkeypatch):
    monkeypatch.setattr(
        physx_gpu.urllib.request, "urlopen", lambda url, timeout=None: FakeResponse(b"<html>proxy</html>")
    )
    with pytest.raises(physx_gpu.PhysxGpuLibraryMissing, match="what was downloaded is not it"):
        physx_gpu.fetch(log=lambda msg: None)
    assert not physx_gpu.library().present and not list(physx_gpu.library().folder.iterdir())


def test_a_cpu_backend_and_an_enabled_gpu_need_nothing(home, monkeypatch):
    monkeypatch.setattr(physx_gpu, "network_reachable", lambda *a, **k: pytest.fail("probed the network"))
    physx_gpu.prepare_gpu_backend("physx_cpu", 1)
    physx_gpu.prepare_gpu_backend("auto", 1)
    monkeypatch.setattr(sapien.physx, "is_gpu_enabled", lambda: True)
    physx_gpu.prepare_gpu_backend("physx_cuda", 4)


def test_without_cuda_a_gpu_env_says_so(home, monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    with pytest.raises(OSError, match="needs a CUDA GPU.*use sim=cpu"):
        physx_gpu.prepare_gpu_backend("physx_cuda", 4)


@pytest.mark.parametrize("kind", ["so", "zip"])
def test_install_puts_a_brought_file_where_sapien_loads_it(home, tmp_path, kind):
    if kind == "so":
        source = tmp_path / "libPhysXGpu_64.so"
        source.write_bytes(FAKE_SO)
    else:
        source = zip_with(tmp_path / "linux-so.zip", {"libPhysXGpu_64.so": FAKE_SO})
    path = physx_gpu.install(source)
    assert path == physx_gpu.library().path and path.read_bytes() == FAKE_SO


def test_install_refuses_what_is_not_the_library(home, tmp_path):
    page = tmp_path / "libPhysXGpu_64.so"
    page.write_text("<html>Not Found</html>")
    with pytest.raises(ValueError, match="physx_gpu_lib=.*not a shared library"):
        physx_gpu.install(page)
    with pytest.raises(ValueError, match="physx_gpu_lib=.*holds no libPhysXGpu_64.so"):
        physx_gpu.install(zip_with(tmp_path / "other.zip", {"README": b"x"}))
    with pytest.raises(ValueError, match="physx_gpu_lib=.*does not exist"):
        physx_gpu.install(tmp_path / "missing.zip")
    assert not physx_gpu.library().present


def test_enable_loads_the_driver_as_libcuda_so_1_where_libcuda_so_is_missing(home, monkeypatch):
    loaded, enabled = [], []

    def cdll(name, mode=0):
        if name == "libcuda.so":
            raise OSError("libcuda.so: cannot open shared object file")
        loaded.append((name, mode))

    monkeypatch.setattr(physx_gpu.ctypes, "CDLL", cdll)
    monkeypatch.setattr(sapien.physx, "_enable_gpu", lambda: enabled.append(True))
    physx_gpu.enable_gpu()
    lib = physx_gpu.library()
    assert loaded == [("libcuda.so.1", ctypes.RTLD_GLOBAL), (str(lib.path), ctypes.RTLD_LOCAL)] and enabled


def test_enable_without_any_driver_library_names_the_fix(home, monkeypatch):
    def cdll(name, mode=0):
        raise OSError(f"{name}: cannot open shared object file")

    monkeypatch.setattr(physx_gpu.ctypes, "CDLL", cdll)
    with pytest.raises(OSError, match="libcuda.so.*LD_LIBRARY_PATH"):
        physx_gpu.enable_gpu()


def prepare_cli(home: Path, *overrides: str) -> subprocess.CompletedProcess:
    # A closed local proxy: a download attempt fails at once, never reaching the real server.
    env = {**os.environ, "HOME": str(home), "https_proxy": "http://127.0.0.1:9", "HTTPS_PROXY": "http://127.0.0.1:9"}
    return subprocess.run(
        [sys.executable, "-m", "src.prepare", *overrides],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_prepare_installs_a_brought_zip_and_builds_nothing_else(home, tmp_path):
    archive = zip_with(tmp_path / "linux-so.zip", {"libPhysXGpu_64.so": FAKE_SO})
    proc = prepare_cli(home, f"physx_gpu_lib={archive}")
    assert proc.returncode == 0, proc.stderr
    lib = physx_gpu.library()
    assert lib.path.read_bytes() == FAKE_SO and f"-> {lib.path}" in proc.stdout
    assert "[shipped]" not in proc.stdout and "[arctic]" not in proc.stdout  # only the library
    again = prepare_cli(home, "physx_gpu=true")  # already there: no download
    assert again.returncode == 0 and "already there; nothing to download" in again.stdout


def test_prepare_download_without_network_fails_with_the_one_line(home, monkeypatch):
    """`python -m src.prepare physx_gpu=true` where the download fails: the entry point's one error line."""
    from src.cli import error_line
    from src.prepare import run

    def refuse(url, timeout=None):
        raise urllib.error.URLError("no route to host")

    monkeypatch.setattr(physx_gpu.urllib.request, "urlopen", refuse)
    with pytest.raises(physx_gpu.PhysxGpuLibraryMissing) as err:
        run(compose_cfg(["physx_gpu=true"], config_name="prepare"))
    line = error_line(err.value)
    assert "downloading it failed (<urlopen error no route to host>)" in line
    check_message(line, physx_gpu.library())
    with pytest.raises(ValueError, match="physx_gpu='yes' must be true or false"):
        run(compose_cfg(["physx_gpu=yes"], config_name="prepare"))


def test_gpu_memory_config_reaches_the_sim_config():
    env = gym.make(
        "ArtiGrasp-Articulate-v1", num_envs=1, sim_backend="physx_cpu", gpu_memory={"max_rigid_contact_count": 2**23}
    ).unwrapped
    try:
        config = env.sim_config.gpu_memory_config
        assert (
            config.max_rigid_contact_count == 2**23 and config.max_rigid_patch_count == 2**20
        )  # the rest: the config's
    finally:
        env.close()
    shipped = gym.make("ArtiGrasp-Articulate-v1", num_envs=1, sim_backend="physx_cpu").unwrapped
    try:  # gym.make's defaults are the schema's (sim.gpu_memory)
        assert shipped.sim_config.gpu_memory_config.max_rigid_contact_count == 2**22
        assert shipped.sim_config.gpu_memory_config.max_rigid_patch_count == 2**20
    finally:
        shipped.close()


def test_gpu_memory_override_from_the_command_line_and_bad_fields():
    from src.config.env import env_config

    cfg = compose_cfg(["sim=gpu", "sim.gpu_memory.collision_stack_size=8388608"])
    assert env_config("articulate", cfg).sim.gpu_memory.collision_stack_size == 2**23
    with pytest.raises(ValueError, match=r"sim.gpu_memory.max_contacts is not an option of sim.gpu_memory"):
        gym.make("ArtiGrasp-Articulate-v1", num_envs=1, sim_backend="physx_cpu", gpu_memory={"max_contacts": 1})
    with pytest.raises(ValueError, match=r"sim.gpu_memory.heap_capacity=0 must be an integer >= 1"):
        gym.make("ArtiGrasp-Articulate-v1", num_envs=1, sim_backend="physx_cpu", gpu_memory={"heap_capacity": 0})
