"""The schemas in Hydra's ConfigStore.

Importing this module registers every schema of ``src.config.schema`` (the entry points, the
tests and the sweeps compose after it): ``schema/<group>`` for a group (``conf/hand/open.yaml``
starts with ``- /schema/hand@_here_``), ``schema/task/<task>`` per task, ``schema/<section>`` for
a section of an entry point's own file (``conf/config.yaml``: ``- /schema/train@train``). The same
composition without Hydra (one option file on its schema, a saved run config) is
:mod:`src.config.compose`.
"""

from __future__ import annotations

from src.config.schema import GROUPS, SECTIONS, TASKS


def register() -> None:
    from hydra.core.config_store import ConfigStore

    store = ConfigStore.instance()
    for name, schema in {**GROUPS, **SECTIONS}.items():
        store.store(group="schema", name=name, node=schema)
    for name, schema in TASKS.items():
        store.store(group="schema/task", name=name, node=schema)


register()
