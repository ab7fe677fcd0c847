"""A recorded rig run replayed offline through the live model: the bag's drive inputs in, one mesh
signal out, for any model (a file, a reference name, or model data changed in memory).

:class:`RigReplay` is plain data (the drive samples, the gear_model settings, the mesh and the
signal), so it pickles to a Dask worker; :meth:`RigReplay.run` builds a
:class:`~gear_dynamics.hil.live_model.LiveModel` from it and integrates the blocks one after the
other exactly as the ``gear_model`` node did live. ``validate-bag`` and ``identify`` both run the
model this way.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from gear_dynamics.errors import ConfigError

if TYPE_CHECKING:
    from gear_dynamics.hil.drive_input import DriveInput
    from gear_dynamics.hil.live_model import LiveModelConfig
    from gear_dynamics.model import ModelSpec

# signal name (command line) -> MeshSamples attribute, and its unit
SIGNALS = {"dte": "dte", "dte_rate": "dte_rate", "mesh_force": "force", "pinion_speed": "pinion_speed",
           "gear_speed": "gear_speed"}
UNITS = {"dte": "m", "dte_rate": "m/s", "mesh_force": "N", "pinion_speed": "rad/s", "gear_speed": "rad/s"}

# gear_model settings a replay takes (LiveModelConfig fields and DriveInput limits)
CONFIG_KEYS = ("drive_mode", "motor_drive", "brake_dof", "sample_period", "block_duration",
               "steps_per_mesh_period", "max_step", "actuation_delay")
INPUT_KEYS = ("max_speed", "max_torque", "input_delay", "input_timeout", "safe_ramp")

DriveRow = tuple[float, float, float, float]      # stamp s, motor speed rad/s, motor torque N m, brake torque N m
Setting = str | float                             # a gear_model parameter's value (an int is a float here)


@dataclass(frozen=True)
class RigReplay:
    """What a replay needs besides the model: drive samples ``(stamp s, motor speed rad/s, motor torque
    N m, brake torque N m)`` with stamps relative to the first measured sample, the stream time to
    cover (s), the mesh and signal compared, and the gear_model settings (``settings``: keys of
    CONFIG_KEYS and INPUT_KEYS; missing ones take the node's defaults)."""
    drive: tuple[DriveRow, ...]
    t_end: float
    mesh: str
    signal: str = "dte"
    settings: dict[str, Setting] = field(default_factory=dict)
    interpolate: bool = False       # the drive between two samples linear in time (DriveInput.interpolate)
    # drive_input's checked samples, made on its first call (a list: this dataclass is frozen)
    _checked: list[DriveInput] = field(default_factory=list, init=False, repr=False, compare=False)

    def on_measured_grid(self, sample_period: float, block_samples: int, max_step: float | None = None) -> RigReplay:
        """This replay on the measured stream's own time grid, as the rig simulator computed it: its
        sample period and block length (blocks start where the measured ones do), the drive speed at
        each block's end interpolated between the drive samples (the rig's motor speed there, where the
        live node holds the older sample), no actuation delay (no damping commands), and the RK4 step
        the sample period over ceil(sample period / the step the block needs), the block's step being
        gear_model's rule (``steps_per_mesh_period`` at the block's speed) and at most ``max_step``
        (None: this replay's setting). With the rig simulator's step as ``max_step`` (its sample period
        over its ``measured_decimation``) the replay at the rig's parameters reproduces its noiseless
        measured stream to rounding (docs/identification.md)."""
        settings: dict[str, Setting] = {**self.settings, "sample_period": float(sample_period),
                    "block_duration": float(sample_period) * int(block_samples), "actuation_delay": 0.0}
        if max_step is not None:
            settings["max_step"] = float(max_step)
        return dataclasses.replace(self, settings=settings, interpolate=True)

    def refined(self) -> RigReplay:
        """This replay at about half its RK4 step: twice the steps a mesh period, and the step cap half
        the step it makes on the sample grid (the sample period over twice ceil(sample period /
        max_step)), so that a block at the cap takes exactly twice the steps. What a replay at
        this one's step misses of it is its numerical error (identify's intervals hold its effect)."""
        T, cap = self.number("sample_period"), self.number("max_step")
        settings: dict[str, Setting] = {**self.settings,
                                        "steps_per_mesh_period": 2 * self.count("steps_per_mesh_period"),
                                        "max_step": T / (2 * max(1, math.ceil(T / cap - 1e-9)))}
        return dataclasses.replace(self, settings=settings)

    def setting(self, name: str) -> Setting:
        """The bag's setting ``name``, else the gear_model node's default (NODE_DEFAULTS)."""
        from gear_dynamics.hil.live_model import NODE_DEFAULTS
        v = self.settings.get(name)
        return v if v is not None else NODE_DEFAULTS[name]

    def number(self, name: str) -> float:
        """``setting(name)``, a number (a ConfigError names the setting otherwise)."""
        v = self.setting(name)
        if isinstance(v, str):
            raise ConfigError("replay", name, v, "a number")
        return v

    def text(self, name: str) -> str:
        """``setting(name)``, a string (a ConfigError names the setting otherwise)."""
        v = self.setting(name)
        if not isinstance(v, str):
            raise ConfigError("replay", name, v, "a name")
        return v

    def count(self, name: str) -> int:
        """``setting(name)``, a whole number (a ConfigError names the setting otherwise)."""
        v = self.number(name)
        if v != int(v):
            raise ConfigError("replay", name, v, "a whole number")
        return int(v)

    def config(self, model_name: str) -> LiveModelConfig:
        from gear_dynamics.hil.live_model import LiveModelConfig
        n, t = self.number, self.text
        return LiveModelConfig(model=model_name, drive_mode=t("drive_mode"),
                               motor_drive=t("motor_drive"), brake_dof=t("brake_dof"),
                               damping_mesh="", sample_period=n("sample_period"),
                               block_duration=n("block_duration"),
                               steps_per_mesh_period=self.count("steps_per_mesh_period"), max_step=n("max_step"),
                               actuation_delay=n("actuation_delay"), source="replay")

    def drive_input(self) -> DriveInput:
        """The drive samples offered to a new DriveInput as the node's settings condition them (checked
        once a replay: later calls get a copy of the first one's, unqueried)."""
        if not self._checked:
            self._checked.append(self._offered())
        return self._checked[0].copy()

    def _offered(self) -> DriveInput:
        from gear_dynamics.hil.drive_input import DriveInput, DriveSample
        samples = [DriveSample(t, w, tm, tb if math.isfinite(tb) else 0.0) for t, w, tm, tb in self.drive]
        if not samples:
            raise ConfigError("replay", "drive", "no samples", "drive samples to drive the model")
        before = [x for x in samples if x.stamp <= 0.0]
        s = self.number
        # a bag's stamps are whole nanoseconds: a sample stamped at a block's end (less the delay) is
        # that block's, whichever way the float rounding of the stream times falls (without the half
        # nanosecond, a run with drive samples on the block grid lost one sample in some blocks and
        # not in others: a 5 ms speed lag now and then, which biased identify's damping by +0.8 %);
        # interpolated, the drive is continuous in time and needs no such margin
        di = DriveInput(max_speed=s("max_speed"), max_torque=s("max_torque"),
                        input_delay=s("input_delay") - (0.0 if self.interpolate else 0.5e-9),
                        input_timeout=s("input_timeout"),
                        safe_ramp=s("safe_ramp"), initial=before[-1] if before else samples[0],
                        interpolate=self.interpolate)
        for x in samples:
            di.offer(x)
        return di

    def run(self, model: str | Path, spec: ModelSpec | None = None) -> ReplayOutput:
        """Replay over [0, t_end]: ``model`` a reference name or YAML path, or (with ``spec``, a parsed
        ModelSpec) just its name."""
        from gear_dynamics.hil.live_model import LiveModel
        cfg = self.config(str(model))
        # each block is read into the output arrays before the next: one set of sample arrays for all
        lm = LiveModel(cfg, self.drive_input(), t0=0.0, spec=spec, reuse_samples=True)
        meshes = [m.name for m in lm.spec.meshes]
        if self.mesh not in meshes:
            raise ConfigError(f"model {model}", "mesh", self.mesh, "a mesh of the model: " + ", ".join(meshes)
                              + " (choose the measured mesh with --mesh)")
        attr = SIGNALS[self.signal]
        n_blocks = int(math.ceil(self.t_end / cfg.block_duration)) + 1
        n = cfg.samples_per_block
        t, x, phase = np.empty(n_blocks * n), np.empty(n_blocks * n), np.empty(n_blocks * n)
        offsets = np.arange(n) * cfg.sample_period      # a sample's time in its block
        diverged = 0
        for b in range(n_blocks):
            res = lm.step()
            diverged += bool(res.diverged)
            ms = res.block.mesh(self.mesh)
            np.add(lm.stream_time(res.first_sample_index), offsets, out=t[b * n:(b + 1) * n])
            x[b * n:(b + 1) * n] = getattr(ms, attr)
            phase[b * n:(b + 1) * n] = ms.mesh_phase
        return ReplayOutput(t, x, phase, cfg, diverged)

    def run_data(self, data: dict[str, Any], source: str) -> ReplayOutput:
        """Replay the model given as YAML data (validated by parse_model, as a file would be)."""
        from gear_dynamics.model import parse_model
        spec = parse_model(data, source)
        return self.run(source, spec=spec)


@dataclass
class ReplayOutput:
    t: np.ndarray               # stream time, s (0 = the first measured sample)
    x: np.ndarray               # the signal
    mesh_phase: np.ndarray      # the mesh's phase, rad, unwrapped
    config: LiveModelConfig     # the configuration run
    diverged: int               # blocks that diverged (and were reset)
