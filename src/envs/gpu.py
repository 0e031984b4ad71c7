"""The GPU backend's per-step and per-reset work, kept to what the task needs.

ManiSkill's generic paths cost more than necessary with thousands of sub-scenes holding one object
articulation each:

- after writing drive targets, :func:`apply_drive_targets` uploads only the joint targets, as
  ManiSkill's own ``BaseEnv._step_action`` does, instead of ``ManiSkillScene._gpu_apply_all``,
  which re-uploads every articulation's pose, joint positions, velocities and forces (and every
  rigid body's state) each control step;
- :func:`clear_sim_state` replaces ``BaseEnv._clear_sim_state``, which at every reset loops over
  ``scene.articulations`` — one entry per sub-scene's object — with three masked setters each,
  i.e. three boolean-mask gathers (each a host sync) per sub-scene; here each merged view
  (``Articulation.merge``) is cleared once for all the sub-scenes it covers.

Both also run on the CPU backend (where a "view" is the one articulation), so the CPU tests cover
the bookkeeping; the GPU tests cover the effect. :func:`gpu_memory_config` turns ``sim.gpu_memory``
into the PhysX GPU buffer sizes.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import torch
from mani_skill.utils.structs.types import GPUMemoryConfig


def gpu_memory_config(values: Mapping[str, int]) -> GPUMemoryConfig:
    """ManiSkill's ``GPUMemoryConfig`` from ``sim.gpu_memory`` (src.config.schema.GpuMemory: its
    fields, checked there). PhysX sizes these buffers once for all sub-scenes together and only warns
    (then drops contacts or pairs) when one overflows, so they are set from the config, where a run
    can raise the one PhysX names without a code change."""
    return GPUMemoryConfig(**values)


def apply_drive_targets(scene) -> None:
    """Upload the joint drive targets written since the last step (GPU only; CPU drives are set directly)."""
    if scene.gpu_sim_enabled:
        scene.px.gpu_apply_articulation_target_position()


def batched_articulations(articulations: Sequence, views: Sequence) -> list:
    """``articulations`` with every one wholly covered by a merged view left out, then the views.

    ``articulations`` are ManiSkill articulations (e.g. ``scene.articulations.values()``); a view
    covers an articulation when it holds all of its PhysX articulations (``_objs``). A view that is
    itself one of ``articulations`` (one sub-scene: nothing was merged) appears once.
    """
    covered = {id(obj) for view in views for obj in view._objs}
    view_ids = {id(view) for view in views}
    rest = [a for a in articulations if id(a) not in view_ids and not all(id(obj) in covered for obj in a._objs)]
    return rest + list(views)


def clear_sim_state(scene, views: Sequence) -> None:
    """Zero the velocities of every dynamic actor and articulation in the sub-scenes being reset.

    What ``BaseEnv._clear_sim_state`` does, with the per-sub-scene articulations merged into
    ``views`` cleared through the views (one masked write each instead of one per sub-scene).
    """
    dev = scene.device
    zeros3 = torch.zeros(3, device=dev)
    for actor in scene.actors.values():
        if actor.px_body_type == "dynamic":
            actor.set_linear_velocity(zeros3)
            actor.set_angular_velocity(zeros3)
    for art in batched_articulations(list(scene.articulations.values()), views):
        art.set_qvel(torch.zeros(art.max_dof, device=dev))
        art.set_root_linear_velocity(zeros3)
        art.set_root_angular_velocity(zeros3)
    if scene.gpu_sim_enabled:
        scene._gpu_apply_all()
        scene._gpu_fetch_all()
