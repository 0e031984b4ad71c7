"""The one registry of reward terms: config name -> pure function of batched tensors.

A term is registered where it is defined (``@reward_term`` in ``src.mdp.rewards``). Its argument
names are the names of the per-step inputs the step math provides (``StepMath.term_inputs``), so
adding a term is one function here plus one weight in a task's weights map, ``task.reward_weights``
(``PAPER_REWARD_WEIGHTS`` in src/config/schema.py for every task, or one line of a task's config
file); a null weight turns a term off.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class RewardTerm:
    name: str
    fn: Callable[..., torch.Tensor]
    inputs: tuple[str, ...]  # argument names = step-math input names
    needs_free_base: bool = False  # skipped while the object base is fixed to the table

    def __call__(self, inputs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        missing = [a for a in self.inputs if a not in inputs]
        if missing:
            raise KeyError(
                f"reward term {self.name!r} needs inputs {missing}, which the step math does not provide "
                f"(it provides {sorted(inputs)})"
            )
        return self.fn(**{a: inputs[a] for a in self.inputs})


#: name -> RewardTerm, filled by ``@reward_term`` at import of ``src.mdp.rewards``.
REWARD_TERMS: dict[str, RewardTerm] = {}


def reward_term(fn: Callable | None = None, *, needs_free_base: bool = False):
    """Register ``fn`` under its own name (usable bare or as ``@reward_term(needs_free_base=True)``)."""

    def register(f: Callable) -> Callable:
        if f.__name__ in REWARD_TERMS:
            raise ValueError(f"reward term {f.__name__!r} is registered twice")
        REWARD_TERMS[f.__name__] = RewardTerm(f.__name__, f, tuple(inspect.signature(f).parameters), needs_free_base)
        return f

    return register(fn) if fn is not None else register
