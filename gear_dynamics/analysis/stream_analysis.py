"""Consecutive windows of one mesh's stream: the analysis a live analyzer (and its bench) runs per window.

Per window: how long the speed has been steady (operating_point.SteadyTracker), the section
samples of the windows since the speed settled (section_history.SectionHistory: emptied while the
speed is not settled, so only a stationary response accumulates), and ``analyze_window`` whose
indicators and convergence check (convergence.py) use every Poincare sample taken at this
operating point, not only the window's few hundred. nodes/mesh_analyzer.py keeps one per mesh.

Cost: the indicators of a full history (4096 samples, and of its newest half) take ~0.1 s of CPU
here, half the analyzer's 0.2 s hop; they change slowly once the history is long, so they are
computed again only when the history has grown by RECOMPUTE_FRACTION since they were (every window
while it is short, every ~4th at the demo's 4366 rpm once it is full); in between a window reports the
last ones, whose ``section_sample_count`` says from how many samples they came.
"""
from __future__ import annotations

from gear_dynamics.analysis.convergence import check_convergence
from gear_dynamics.analysis.operating_point import SteadyTracker
from gear_dynamics.analysis.sample_window import WindowSamples
from gear_dynamics.analysis.section_history import CAPACITY, SectionHistory
from gear_dynamics.analysis.window_analysis import SETTLE_S, ZERO_ONE_C_COUNT, WindowAnalysis, analyze_window

RECOMPUTE_FRACTION = 0.25      # new section samples, as a fraction of the history, before recomputing


class StreamAnalysis:
    def __init__(self, capacity: int = CAPACITY):
        self.steady = SteadyTracker()
        self.history = SectionHistory(capacity)
        self._cached = None            # (history.added when computed, chaos option, Convergence)

    def reset(self) -> None:
        """The stream broke (gap, restart, new sample period): the speed may have changed meanwhile."""
        self.steady.reset()
        self.history.reset()
        self._cached = None

    def analyse(self, w: WindowSamples, **options) -> WindowAnalysis:
        """analyze_window of the window ``w`` (SampleWindow.take) with the settled time and the history;
        ``options``: analyze_window's keyword options (poincare_phase, pinion_teeth, ...)."""
        a = w.arrays
        settled_s = self.steady.update(w.stamp_ns * 1e-9, a["mesh_phase"], w.sample_period)
        if settled_s < SETTLE_S:
            self.history.reset()
            self._cached = None
        c_count = options.get("zero_one_c_count", ZERO_ONE_C_COUNT)

        def indicators(sec, scale, cycle_period, chaos):
            obs = self.history.extend(w.first_index, len(w), sec.index, sec.dte)
            added = self.history.added
            cached = self._cached
            if (cached is None or cached[1] != chaos or added < cached[0]
                    or added - cached[0] >= RECOMPUTE_FRACTION * len(obs)):
                self._cached = (added, chaos, check_convergence(obs, scale, cycle_period, chaos, c_count))
            return self._cached[2]

        return analyze_window(a["dte"], a["dte_rate"], a["mesh_force"], a["pinion_speed"], a["mesh_phase"],
                              a["contact_state"], w.sample_period, settled_s=settled_s, indicators=indicators,
                              **options)
