"""Target angles drawn inside each object's articulation range (``objects.per_object_range``).

A mixin for the task envs that draw articulation targets (articulate, dynamic): the draw of
:class:`~src.envs.hand_object.HandObjectEnv` from the task's one range is moved, per env, onto that
range clipped into the env's object's ``articulation_range`` (meta.json; the rule and why:
:mod:`src.assets.articulation_range`). Pinned targets (evaluation's reset options) are the
protocol's business and stay as given; grasp references keep their closed part (0).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from src.assets.articulation_range import clip_range, map_draw


class ObjectRangeTargets:
    """Put before :class:`~src.envs.hand_object.HandObjectEnv` in a task env's bases."""

    def _object_range_bounds(self, angle_range: Sequence[float], device) -> tuple[torch.Tensor, torch.Tensor] | None:
        """(lo, hi) per object of the bank: ``angle_range`` clipped into each object's range; None
        when no object's range clips it (the draws stay bit for bit those without ranges)."""
        task_range = tuple(float(v) for v in angle_range)
        key = (task_range, str(device))
        cache = self.__dict__.setdefault("_object_range_cache", {})
        if key not in cache:
            bounds = [clip_range(task_range, self.assets[n].articulation_range) for n in self.bank.object_names]
            clips = any(b != task_range for b in bounds)
            cache[key] = torch.tensor(bounds, dtype=torch.float32, device=device).unbind(-1) if clips else None
        return cache[key]

    def _in_object_range(
        self, drawn: torch.Tensor, angle_range: Sequence[float], object_index: torch.Tensor
    ) -> torch.Tensor:
        """Draws ``drawn`` ~ U(``angle_range``) of envs on objects ``object_index`` (bank indices),
        moved into each object's clipped range; as they are with ``objects.per_object_range=false``."""
        bounds = self._object_range_bounds(angle_range, drawn.device) if self.cfg.objects.per_object_range else None
        if bounds is None:
            return drawn
        lo, hi = bounds
        return map_draw(drawn, angle_range, lo[object_index], hi[object_index])

    def _draw_target_angle(self, ref: torch.Tensor) -> torch.Tensor:
        drawn = super()._draw_target_angle(ref)  # type: ignore[misc]
        moved = self._in_object_range(drawn, self.cfg.task.target_angle_range, self.bank.owner[ref])
        return torch.where(self.bank.is_grasp[ref], drawn, moved)
