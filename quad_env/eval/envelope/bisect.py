"""Bisection of one limit over seeded points: the largest (or smallest) value of a quantity that still holds.

A point holds when at least ``need`` of its ``seeds`` rollouts hold. Its seeds run in two waves: the first ``need``
(all hold: the point holds; more than ``len(seeds) − need`` fail: it fails), then the rest only when still undecided
(with 5 seeds and 4 needed: the 5th only after exactly one failure). A :class:`Bisection` is a state machine with no
I/O: :meth:`wanted` names the specs its current point needs, :meth:`tell` takes their results, and the sweep runs
every bisection's wanted specs together, so the rollouts of all limits share the workers.

The range is (``safe``, ``hard``): ``safe`` is expected to hold (a push of 0, a floor μ of 1), ``hard`` to fail.
The safe end is tried first; if it fails the limit is ``"below range"``. Then ``steps`` midpoints: a holding
midpoint moves the safe end, a failing one the hard end. If every midpoint held, the hard end itself is tried:
holding, the limit is the hard end (reported with ``at_range_end``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

BELOW_RANGE = "below range"


class Bisection:
    """See the module docstring. ``spec_at(value, seed)`` makes the rollout spec of a point's seed, and
    ``holds(spec, result)`` judges a rollout."""

    def __init__(self, name: str, safe: float, hard: float, steps: int, seeds: tuple[int, ...], need: int,
                 spec_at: Callable[[float, int], Any], holds: Callable[[Any, dict], bool]) -> None:
        if not 1 <= need <= len(seeds):
            raise ValueError(f"need must be in [1, {len(seeds)}] (the seeds), got {need}")
        if steps < 0:
            raise ValueError(f"bisection steps must be >= 0, got {steps}")
        if safe == hard:
            raise ValueError(f"{name}: the bisection range is empty ({safe} … {hard})")
        self.name = name
        self.safe, self.hard = float(safe), float(hard)
        self.steps = steps
        self.seeds = tuple(seeds)
        self.need = need
        self.spec_at = spec_at
        self.judge = holds
        self.done = False
        self.result: float | str | None = None
        self.at_range_end = False
        self.points: list[dict[str, Any]] = []  # every decided point: value, held, seeds run
        self._stage = "safe"  # safe → midpoints → hard
        self._step = 0
        self._value = self.safe
        self._wave = 0
        self._results: dict[int, bool] = {}

    def _seeds_of_wave(self) -> tuple[int, ...]:
        return self.seeds[:self.need] if self._wave == 0 else self.seeds[self.need:]

    def wanted(self) -> list[Any]:
        """The specs the current point needs next (empty when done)."""
        if self.done:
            return []
        return [self.spec_at(self._value, seed) for seed in self._seeds_of_wave()]

    def tell(self, results: dict[str, dict]) -> None:
        """Take the results (by spec key) of :meth:`wanted`'s specs and move on."""
        for seed, spec in zip(self._seeds_of_wave(), self.wanted(), strict=True):
            self._results[seed] = self.judge(spec, results[spec.key])
        held = sum(self._results.values())
        failed = len(self._results) - held
        if held >= self.need:
            decision = True
        elif failed > len(self.seeds) - self.need:
            decision = False
        else:
            self._wave = 1
            return
        self.points.append({"value": self._value, "held": decision, "seeds_run": len(self._results)})
        self._results = {}
        self._wave = 0
        self._advance(decision)

    def _advance(self, held: bool) -> None:
        if self._stage == "safe":
            if not held:
                self.result, self.done = BELOW_RANGE, True
                return
            self._stage = "midpoints"
        elif self._stage == "midpoints":
            if held:
                self.safe = self._value
            else:
                self.hard = self._value
            self._step += 1
        else:  # the hard end
            if held:
                self.safe, self.at_range_end = self._value, True
            self.result, self.done = self.safe, True
            return
        if self._step < self.steps:
            self._value = 0.5 * (self.safe + self.hard)
            return
        if all(p["held"] for p in self.points):  # never failed: is the hard end itself held?
            self._stage, self._value = "hard", self.hard
            return
        self.result, self.done = self.safe, True
