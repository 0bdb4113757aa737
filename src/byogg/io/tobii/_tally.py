"""Tallies of a reader (records, corrupt lines, other rows, ...), frozen into a ReadReport at the end."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from byogg.cogload.recording import ReadReport

_MAX_EXAMPLES = 5


class Counter:
    """Mutable tallies while reading; frozen into a ReadReport at the end."""

    def __init__(self) -> None:
        self.records = 0
        self.corrupt = 0
        self.examples: list[str] = []
        self.other = 0
        self.out_of_order = 0
        self.truncated = False
        self.messages: list[str] = []

    def bad(self, where: str, why: str) -> None:
        self.corrupt += 1
        if len(self.examples) < _MAX_EXAMPLES:
            self.examples.append(f"{where}: {why}")

    def report(
        self,
        n_samples: int,
        pl: NDArray[np.float64],
        pr: NDArray[np.float64],
        dl: NDArray[np.float64],
        dr: NDArray[np.float64],
        empty: NDArray[np.bool_],
    ) -> ReadReport:
        left_missing = ~np.isfinite(pl) & ~np.isfinite(dl).all(axis=1)
        right_missing = ~np.isfinite(pr) & ~np.isfinite(dr).all(axis=1)
        return ReadReport(
            n_records=self.records,
            n_samples=n_samples,
            n_corrupt=self.corrupt,
            corrupt_examples=tuple(self.examples),
            n_empty=int(empty.sum()),
            n_left_missing=int(left_missing.sum()),
            n_right_missing=int(right_missing.sum()),
            n_other=self.other,
            n_out_of_order=self.out_of_order,
            truncated=self.truncated,
            messages=tuple(self.messages),
        )
