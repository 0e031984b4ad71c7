"""The CPU env workers' forkserver, preloaded with what every worker imports, started early.

Each worker of :class:`src.envs.parallel.ParallelHandObjectEnv` is forked from one server process
(multiprocessing's ``forkserver``), never from the parent itself: SAPIEN/PhysX state must not be
inherited. The server imports torch, SAPIEN, ManiSkill, this project's envs and, where the step
math is compiled, inductor's compiler front end: about 6 s on this project's 2-core machine, paid
once, so that a worker starts by forking instead of importing them again (about 5 s each, and a
further 2 s at its first compile). No scene exists in the server, so none is inherited.

An entry point calls :func:`start` as soon as its config says it will use workers (``src.cli``
does so before the job runs), so that the server imports on the second core while the parent
imports its own modules; ``ParallelHandObjectEnv`` calls it too, and the first call wins. This
module imports only the standard library, so calling it costs nothing before those imports.
"""

from __future__ import annotations

import multiprocessing as mp
from multiprocessing import forkserver

#: ManiSkill's names for the CPU PhysX backend, which holds one sub-scene per env object.
CPU_BACKENDS = ("physx_cpu", "cpu")
#: Modules the server imports before it forks any worker (``import src.envs`` registers the env ids).
PRELOAD = ("torch", "src.envs")
#: Imported as well where the step math is compiled (``sim.compile``): the compiler's modules and
#: its probe of the CPU (:mod:`src.worker_warmup`), which a worker otherwise pays for at its first
#: compile (about 2 s).
PRELOAD_COMPILE = ("torch._inductor.compile_fx", "src.worker_warmup")


def available() -> bool:
    """Whether this platform has a forkserver (Linux and macOS do; Windows has only spawn)."""
    return "forkserver" in mp.get_all_start_methods()


def start(compile: bool = True) -> None:
    """Start the server (if it is not running yet) with :data:`PRELOAD`, and :data:`PRELOAD_COMPILE`
    when ``compile``; it imports them in the background. A module that fails to import there is
    skipped (multiprocessing's rule): the workers then import it themselves."""
    if not available():
        return
    modules = list(PRELOAD) + (list(PRELOAD_COMPILE) if compile else [])
    # Takes effect when the server starts; a server already running keeps its own list.
    mp.get_context("forkserver").set_forkserver_preload(modules)
    forkserver.ensure_running()


def wanted(cfg) -> bool:
    """Whether the run config ``cfg`` steps its envs in CPU worker processes from the forkserver
    (``sim.num_envs`` > 1 on the CPU backend with ``sim.start_method=forkserver``)."""
    sim = getattr(cfg, "sim", None)
    try:
        return (
            int(sim.num_envs) > 1
            and str(sim.backend) in CPU_BACKENDS
            and str(sim.start_method) == "forkserver"
            and available()
        )
    except (AttributeError, TypeError, ValueError):  # a config without a sim section (tables, prepare)
        return False
