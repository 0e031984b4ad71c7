"""Weights → weighted sum of the registered reward terms, with a log entry per term."""

from __future__ import annotations

from collections.abc import Mapping

import torch

from src.mdp import rewards  # noqa: F401  (registers the terms)
from src.mdp.registry import REWARD_TERMS

#: The terms registered by ``src.mdp.rewards`` (a term registered later is known too).
TERM_NAMES = tuple(REWARD_TERMS)


class RewardTerms:
    """r = Σₖ wₖ · termₖ, each weighted term clipped to [−clip, clip] (the official code clips at ±10).

    ``weights`` maps term names (``src.mdp.registry.REWARD_TERMS``) to weights: the terms a task uses
    (a task's ``task.reward_weights``, its null entries left out).
    """

    def __init__(self, weights: Mapping[str, float], clip: float | None = 10.0, where: str = "task.reward_weights"):
        unknown = sorted(set(weights) - set(REWARD_TERMS))
        if unknown:
            raise ValueError(
                f"{where} has unknown terms {unknown}; known terms: {list(REWARD_TERMS)} "
                "(a term is a function registered with @reward_term in src/mdp/rewards.py)"
            )
        self.weights = {k: float(v) for k, v in weights.items()}
        self.clip = clip

    def values(self, inputs: Mapping[str, torch.Tensor], free_base: bool) -> dict[str, torch.Tensor]:
        """The unweighted value (N,) of every weighted term, from the step math's named inputs."""
        out = {}
        for name, weight in self.weights.items():
            term = REWARD_TERMS[name]
            if weight == 0.0 or (term.needs_free_base and not free_base):
                continue
            out[name] = term(inputs)
        return out

    def __call__(
        self, values: Mapping[str, torch.Tensor], mask: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """values: term name -> (N,) signed value; mask (N,) zeroes hands a reference does not use.

        Returns the total (N,) and ``{"reward/<term>": weighted (N,)}``. Terms absent from ``values``
        (e.g. the base term while the base is fixed) count as 0; terms with weight 0 are skipped.
        """
        total = None
        logs: dict[str, torch.Tensor] = {}
        for name, weight in self.weights.items():
            if weight == 0.0 or name not in values:
                continue
            term = weight * values[name]
            if self.clip is not None:
                term = term.clamp(-self.clip, self.clip)
            if mask is not None:
                term = term * mask
            logs[f"reward/{name}"] = term
            total = term if total is None else total + term
        if total is None:
            ref = next(iter(values.values()))
            total = torch.zeros_like(ref)
        return total, logs
