"""Progress on the terminal: one line per converged load step, with a live bar (rich).

Shown only when standard error is a terminal and ``--quiet`` is not given; a run whose output
goes to a file or a pipe prints nothing extra.
"""

from __future__ import annotations

import sys

import numpy as np


def state_fractions(rule, step) -> tuple[float, float, float] | None:
    """Area fractions taut, wrinkled, slack of a step (None for a model without states)."""
    field = step.response.fields.get("state")
    if field is None:
        return None
    w = np.asarray(rule.weights)
    state = np.asarray(field.values)
    total = w.sum()
    return tuple(float(np.sum(w * (state == k)) / total) for k in range(3))


def step_line(index: int, n_steps: int, step, rule) -> str:
    """``step 2/5  λ = 0.4  12 solves (2 increments, 1 cut-back)  residual 3.1e-12 ...``."""
    parts = [f"step {index + 1}/{n_steps}", f"load factor {step.load_factor:.4g}",
             f"{step.iterations} solves"]
    extra = []
    if len(step.increments) > 1:
        extra.append(f"{len(step.increments)} increments")
    if step.cutbacks:
        extra.append(f"{step.cutbacks} cut-back{'s' if step.cutbacks > 1 else ''}")
    if getattr(step, "residual_stiffness", 0.0):
        extra.append(f"residual stiffness {step.residual_stiffness:g}")
    if extra:
        parts[-1] += f" ({', '.join(extra)})"
    parts.append(f"residual {step.residual_history[-1]:.1e}")
    if step.energy_history:
        parts.append(f"energy {step.energy_history[-1]:.1e}")
    fractions = state_fractions(rule, step)
    if fractions is not None:
        parts.append("taut/wrinkled/slack " + "/".join(f"{f:.2f}" for f in fractions))
    return "  ".join(parts)


class StepProgress:
    """A callable for :func:`tensionfield.solution.solver.solve` that reports each step (a context
    manager: the live bar is shown between ``__enter__`` and ``__exit__``)."""

    def __init__(self, rule, enabled: bool | None = None, stream=None):
        self.rule = rule
        self.stream = sys.stderr if stream is None else stream
        self.enabled = (self.stream.isatty() if enabled is None else enabled)
        self._progress = None
        self._task = None

    def __enter__(self):
        if self.enabled:
            from rich.console import Console
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

            console = Console(file=self.stream)
            self._progress = Progress(TextColumn("load steps"), BarColumn(),
                                      TextColumn("{task.completed}/{task.total}"),
                                      TimeElapsedColumn(), console=console, transient=True)
            self._progress.__enter__()
        return self

    def __call__(self, index: int, n_steps: int, step) -> None:
        if not self.enabled:
            return
        if self._task is None:
            self._task = self._progress.add_task("steps", total=n_steps)
        self._progress.console.print(step_line(index, n_steps, step, self.rule),
                                     highlight=False)
        self._progress.update(self._task, completed=index + 1)

    def restart(self, note: str) -> None:
        """The solver starts the run again (regularised): say why, and the bar from zero."""
        if not self.enabled:
            return
        self._progress.console.print(f"note: {note}", highlight=False)
        if self._task is not None:
            self._progress.update(self._task, completed=0)

    def __exit__(self, *exc):
        if self._progress is not None:
            self._progress.__exit__(*exc)
        return False
