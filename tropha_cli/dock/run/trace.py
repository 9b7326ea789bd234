"""The procedure's trace for people: one line per command, with what was seen and why.

A ``Recorder`` (``tropha_cli.dock.run.runner``) that formats; it writes nothing itself: ``emit``
gets each line (the CLI prints it, a test collects it).
"""

from __future__ import annotations

import math
from collections.abc import Callable

from tropha_cli.dock.procedure import machine as proc
from tropha_cli.dock.procedure.nav2 import FeedbackTracker
from tropha_cli.vision.frames import Frame


class TraceRecorder:
    """Formats commands and observations as lines ``  12.3 s  align      ...``."""

    def __init__(self, emit: Callable[[str], None], truth: Callable[[], str] | None = None) -> None:
        self.emit = emit
        self.truth = truth  # the simulator's ground truth, appended to observations
        self._t0: int | None = None
        self._estimate: proc.Estimate | None = None
        self.estimates: list[proc.Estimate] = []  # one per identify view, in order
        self._feedback = FeedbackTracker()
        self._nav2_state = ""  # Nav2 DockRobot's feedback state, printed when it changes

    def _t(self, t_ns: int) -> str:
        if self._t0 is None:
            self._t0 = t_ns
        return f"{(t_ns - self._t0) / 1e9:7.1f} s"

    def command(self, t_ns: int, cmd: proc.Command, state: proc.State) -> None:
        t = self._t(t_ns)
        est = state.estimate
        if est is not None and est is not self._estimate:
            self._estimate = est
            self.estimates.append(est)
            word = "accepted" if est.accepted else "not accepted"
            spread = (
                "" if math.isnan(est.view_spread_deg) else f", spread {est.view_spread_deg:.0f} deg"
            )
            self.emit(
                f"{t}  {proc.IDENTIFY:<9}  estimate {est.robot} at {est.view_deg:.0f} deg "
                f"(bank view {est.view_index}{spread}), degree of belief {est.degree_of_belief:.2f}, "
                f"{est.inliers} inliers: {word}"
            )
        feedback = self._feedback.state(cmd, state)
        if feedback and feedback != self._nav2_state:
            self._nav2_state = feedback
            self.emit(f"{t}  {cmd.phase:<9}  Nav2 feedback {feedback}")
        if isinstance(cmd, proc.Finish):
            word = cmd.code.upper() if cmd.docked else f"FAILED {cmd.code}"
            self.emit(f"{t}  {cmd.phase:<9}  {word}: {cmd.message}")
        elif isinstance(cmd, proc.Move):
            self.emit(f"{t}  {cmd.phase:<9}  move  {cmd.plan.text(columns=True)}  ({cmd.reason})")
        elif isinstance(cmd, proc.Charge):
            word = "charger on" if cmd.enable else "charger off"
            self.emit(f"{t}  {cmd.phase:<9}  {word}  ({cmd.reason})")

    def frame(self, frame: Frame, target: str) -> None:
        """Frames are not traced (the log keeps them)."""

    def observation(self, obs: proc.Observation, state: proc.State) -> None:
        t = self._t(obs.t_ns)
        truth = f"   [true: {self.truth()}]" if self.truth is not None else ""
        if isinstance(obs, proc.Sighting):
            s = obs.receiver
            self.emit(
                f"{t}  {state.phase:<9}  look  {s.n_features} features, best match "
                f"{s.best_inliers} inliers{truth}"
            )
        elif isinstance(obs, proc.MarkerSeen):
            m = obs.marker
            seen = (
                f"marker at {float(m.translation_m[2]) * 1000:.0f} mm, {m.reprojection_px:.2f} px"
                if m.found
                else "no marker" + (" (detection ran out of time)" if m.timed_out else "")
            )
            self.emit(f"{t}  {state.phase:<9}  look  {seen}{truth}")
        elif isinstance(obs, proc.ChargerRead):
            self.emit(f"{t}  {state.phase:<9}  current {obs.current_a:.3f} A{truth}")
