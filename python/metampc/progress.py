"""Progress bars for the long-running functions (``run_paper``, ``meta_inits``, ``meta_train``,
``run_cartpole``, ``run_quadrotor``, the data collections).

Pass ``progress=True`` for a tqdm bar per stage (a widget in Jupyter, text on a terminal,
nothing when neither), ``False`` for nothing, or your own callable
``progress(stage: str, done: int, total: int, metrics: dict[str, float])``; if it has a
``message(text)`` method, one-off lines (cache hits, phase times) go there, else to
``sys.stderr``. Reports come from worker threads, each holding the GIL for the call; an
exception raised by the callable stops the reports and is raised when the function returns.
"""

from __future__ import annotations

import sys
import threading
from typing import Any


def _interactive() -> bool:
    """A terminal, or a notebook (whose stderr is no terminal but shows a tqdm widget)."""
    isatty = getattr(sys.stderr, "isatty", None)
    return bool(isatty and isatty()) or "ipykernel" in sys.modules


class TqdmProgress:
    """One tqdm bar per stage (``tqdm.auto``); off when neither a terminal nor a notebook."""

    def __init__(self, enabled: bool | None = None) -> None:
        self.enabled = _interactive() if enabled is None else enabled
        self._bars: dict[str, Any] = {}
        self._lock = threading.Lock()

    def __call__(self, stage: str, done: int, total: int, metrics: dict[str, float]) -> None:
        if not self.enabled:
            return
        from tqdm.auto import tqdm

        with self._lock:
            bar = self._bars.get(stage)
            if bar is None:
                bar = self._bars[stage] = tqdm(total=total, desc=stage, leave=True, dynamic_ncols=True)
            if done > bar.n:
                bar.update(done - bar.n)
            if metrics:
                bar.set_postfix({k: f"{v:.3e}" for k, v in metrics.items()}, refresh=False)
            if done >= total:
                bar.close()

    def message(self, text: str) -> None:
        if self.enabled:
            from tqdm.auto import tqdm

            tqdm.write(text, file=sys.stderr)
        else:
            print(text, file=sys.stderr)
