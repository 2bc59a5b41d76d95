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
    """The ``progress=True`` reporter: one tqdm bar per stage (``tqdm.auto``).

    Arguments:
        enabled: Whether to draw bars. Default: when stderr is a terminal or running in a
            notebook.

    Raises:
        TypeError: If ``enabled`` is neither a bool nor None.
    """

    def __init__(self, enabled: bool | None = None) -> None:
        if enabled is not None and not isinstance(enabled, bool):
            raise TypeError(f"enabled: expected a bool or None, got {type(enabled).__name__}")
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
        """Prints a one-off line above the bars (to stderr without them).

        Arguments:
            text: The line.

        Raises:
            OSError: If stderr cannot be written.
        """
        if self.enabled:
            from tqdm.auto import tqdm

            tqdm.write(text, file=sys.stderr)
        else:
            print(text, file=sys.stderr)
