"""A minimal progress bar for long loops (grid designs, campaigns), written to stderr."""
import sys
import time


class ProgressBar:
    """Text progress bar.

    Parameters
    ----------
    total : int
        Number of steps.
    label : str
        Shown before the bar.
    stream : file, optional
        Defaults to ``sys.stderr``; pass ``None`` to silence.
    """

    def __init__(self, total, label="", stream=sys.stderr, width=30):
        self.total = max(int(total), 1)
        self.label = label
        self.stream = stream
        self.width = width
        self.count = 0
        self.start = time.perf_counter()
        self._last_draw = 0.0

    def update(self, n=1):
        self.count += n
        now = time.perf_counter()
        if self.stream is not None and (now - self._last_draw > 0.1 or self.count >= self.total):
            self._last_draw = now
            frac = min(self.count / self.total, 1.0)
            filled = int(round(frac * self.width))
            elapsed = now - self.start
            eta = elapsed / frac - elapsed if frac > 0 else float("nan")
            self.stream.write(f"\r{self.label} [{'#' * filled}{'.' * (self.width - filled)}] "
                              f"{self.count}/{self.total} {elapsed:5.1f}s eta {eta:5.1f}s")
            if self.count >= self.total:
                self.stream.write("\n")
            self.stream.flush()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self.stream is not None and self.count < self.total:
            self.stream.write("\n")
        return False

    def iterate(self, iterable):
        """Yield from ``iterable``, advancing the bar after each item."""
        for item in iterable:
            yield item
            self.update()
