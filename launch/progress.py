"""Progress of a long run on standard error: a bar on a terminal, lines in a log."""

import sys
import time
from typing import TextIO


class Progress:
    """Shows how far a run is, in simulated seconds out of a maximum.

    On a terminal it is a tqdm bar; elsewhere (CI logs, pipes) a line every tenth of the
    way, so logs stay readable.
    """

    def __init__(self, total_s: float, description: str, stream: TextIO | None = None):
        self.total_s = total_s
        self.stream = stream or sys.stderr
        self._bar = None
        self._next_line_s = 0.0
        self._started = time.perf_counter()
        if self.stream.isatty():
            from tqdm import tqdm

            self._bar = tqdm(
                total=round(total_s, 1),
                desc=description,
                unit="sim s",
                file=self.stream,
                leave=False,
                bar_format="{desc}: {bar} {n:.1f}/{total:.0f} sim s {postfix}",
            )
        else:
            print(f"{description}: up to {total_s:g} simulated s", file=self.stream)

    def update(self, time_s: float, figures: dict[str, float]) -> None:
        """Report the run's simulated time and a few current figures."""
        text = "  ".join(
            f"{key} {value}" if isinstance(value, int) else f"{key} {value:.3f}"
            for key, value in figures.items()
        )
        if self._bar is not None:
            self._bar.n = round(time_s, 1)
            self._bar.set_postfix_str(text, refresh=False)
            self._bar.refresh()
        elif time_s >= self._next_line_s:
            print(f"  t = {time_s:7.1f} s  {text}", file=self.stream, flush=True)
            self._next_line_s += self.total_s / 10.0

    def close(self) -> None:
        """Remove the bar (the summary follows)."""
        if self._bar is not None:
            self._bar.close()
