"""Pacing a run to the wall clock (``flexflight run --realtime``), so a ground station shows a live flight."""

from __future__ import annotations

import time


class RealtimePacer:
    """Observer that holds every structural step until the wall clock reaches its simulated time.

    ``links``: observers with ``wait(timeout)`` (a MAVLink link) that keep answering their ground
    station while the run waits. A run slower than real time is not held (it cannot catch up);
    ``close`` reports how far behind it fell at most.
    """

    name = "realtime"

    def __init__(self, links=()):
        self.links = list(links)
        self.lag = 0.0

    def start(self, sim, scenario) -> None:
        self.wall0 = time.monotonic()

    def step(self, rec: dict, sim) -> None:
        deadline = self.wall0 + rec["t"]
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                self.lag = max(self.lag, -left)
                return
            if self.links:
                for link in self.links:
                    link.wait(left / len(self.links))
            else:
                time.sleep(left)

    def close(self, summary) -> dict:
        return {"max_lag_s": self.lag}
