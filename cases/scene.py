"""What a scene is: typed parameters with documented defaults, a builder, metrics.

A scene module in ``cases/scenes/`` defines one or more :class:`Scene` subclasses and lists
them in ``SCENES``. The runner (``cases/runner.py``) knows nothing of physics: it resolves the
parameters, calls :meth:`Scene.build` for a :class:`Model`, advances it to ``t_end``, samples
it every ``sample_dt``, writes ParaView frames every ``output_dt`` and restart files every
``restart_dt``, and finally calls :meth:`Scene.metrics`.

A model is any object with the attributes and methods of :class:`Model` (fluid-only,
structure-only and coupled scenes all fit).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np


class ConfigError(ValueError):
    """A parameter was given a name or value the scene does not allow."""


@dataclass(frozen=True)
class Param:
    """One scene parameter: name, default, one-line doc (with unit), allowed range.

    ``lo``/``hi`` bound numbers (inclusive); ``choices`` lists allowed values of a string.
    The type is the default's type (float, int, bool or str).
    """

    name: str
    default: Any
    doc: str
    lo: float | None = None
    hi: float | None = None
    choices: tuple | None = None

    @property
    def type(self) -> type:
        return type(self.default)

    def allowed(self) -> str:
        if self.choices is not None:
            return "one of " + ", ".join(map(str, self.choices))
        if self.type is bool:
            return "true or false"
        lo = "(-inf" if self.lo is None else f"[{self.lo!r}"   # an open end: values are finite
        hi = "inf)" if self.hi is None else f"{self.hi!r}]"
        name = "an integer" if self.type is int else "a number"
        return f"{name} in {lo}, {hi}"

    def parse(self, text: str) -> Any:
        """Parse a command-line string into a checked value."""
        t = self.type
        try:
            if t is bool:
                low = str(text).strip().lower()
                if low not in ("1", "0", "true", "false", "yes", "no", "on", "off"):
                    raise ValueError
                value = low in ("1", "true", "yes", "on")
            elif t is int:
                value = int(text)
            elif t is float:
                value = float(text)
            else:
                value = str(text)
        except ValueError:
            raise ConfigError(
                f"parameter '{self.name}': value {text!r} is not {self.allowed()}") from None
        return self.check(value)

    def check(self, value: Any) -> Any:
        t = self.type
        if t is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, t) or (t is int and isinstance(value, bool)):
            raise ConfigError(f"parameter '{self.name}': value {value!r} is not {self.allowed()}")
        if t in (int, float):
            if t is float and not math.isfinite(value):
                raise ConfigError(f"parameter '{self.name}': value {value!r} is not finite; "
                                  f"allowed: {self.allowed()}")
            if (self.lo is not None and value < self.lo) or (self.hi is not None and value > self.hi):
                raise ConfigError(f"parameter '{self.name}': value {value!r} is out of range; "
                                  f"allowed: {self.allowed()}")
        if self.choices is not None and value not in self.choices:
            raise ConfigError(f"parameter '{self.name}': value {value!r} is not {self.allowed()}")
        return value


def check_whole_cells(dx: float, lengths: dict[str, float], min_cells: int = 1) -> None:
    """ConfigError unless the spacing ``dx`` divides every length (name -> metres) into whole
    cells, at least ``min_cells`` of them: the lattice rounds a length to whole cells while
    the walls stay where they were put, so a spacing that does not divide the tank makes
    another tank (hydrostatic at dx = 0.03: water 0.51 m deep in a 0.5 m tank, a gap at a wall)."""
    for name, length in lengths.items():
        n = length / dx
        if n < min_cells * (1.0 - 1e-9):
            raise ConfigError(f"parameter 'dx': value {dx!r} is too coarse for {name} = {length!r} m "
                              f"({n:.6g} cells); allowed: dx <= {name}/{min_cells} = {length / min_cells!r}")
        # a hundredth of a cell (the gap it leaves at a wall is within the lattice's own noise):
        # dx typed to 5 digits, as a/14 = 0.0040821 over 8 a = 112.001 cells, is not a wrong tank
        if abs(n - round(n)) > 1e-2:
            raise ConfigError(f"parameter 'dx': value {dx!r} does not divide {name} = {length!r} m into "
                              f"whole cells ({n:.6g}); allowed: {name}/dx a whole number")


#: Parameters every scene has; the runner reads them.
RUN_PARAMS = (
    Param("t_end", 1.0, "simulated end time [s]", lo=0.0),
    Param("output_dt", 0.05, "interval of ParaView frames [s]; 0 writes only first and last", lo=0.0),
    Param("sample_dt", 0.005, "interval of gauge samples (gauges.csv) [s]", lo=0.0),
    Param("restart_dt", 0.0, "interval of restart files [s]; 0: none", lo=0.0),
    Param("progress_s", 2.0, "seconds between progress lines on stderr; 0: quiet", lo=0.0),
    Param("max_steps", 0, "stop after this many steps; 0: no limit", lo=0),
)

#: Run parameters that change what is written, not what is computed (`cases report` reuses a
#: finished run that differs from the requested one only in these).
OUTPUT_ONLY = ("output_dt", "restart_dt", "progress_s")


class Model(Protocol):
    """What the runner needs from a built scene."""

    t: float
    steps: int
    dt: float  # the step the next call of step() will take (for progress and ETA)
    n_particles: int
    n_elements: int
    ranks: int

    def step(self) -> None:
        """Advance one time step (the model chooses dt)."""

    def sample(self) -> dict[str, dict[str, float]]:
        """Current values of every recorded series: {csv file name: {column: value}}.

        ``gauges.csv`` is the gauge series; a scene may add more files (``front.csv``).
        The runner adds the column ``t`` first.
        """

    def frames(self) -> list["Frame"]:
        """ParaView frames to write now (one per series, e.g. particles, structure)."""

    def state(self) -> dict[str, np.ndarray]:
        """The full state as arrays (restart); load_state(state()) must restore it exactly."""

    def load_state(self, state: dict[str, np.ndarray]) -> None:
        ...


@dataclass
class Frame:
    """One ParaView frame: points (n, 3), point data, and cells (meshio style).

    ``cells=None`` writes one vertex cell per point (particles).
    """

    series: str
    points: np.ndarray
    point_data: dict[str, np.ndarray] = field(default_factory=dict)
    cells: list | None = None
    cell_data: dict[str, list] | None = None


class Scene:
    """Base class of scenes. Subclasses set the class attributes and implement build/metrics."""

    name: str = ""
    summary: str = ""
    #: scene parameters (RUN_PARAMS are added by the runner); overriding a RUN_PARAM's
    #: default is done by listing a Param of the same name here.
    params: tuple[Param, ...] = ()
    #: the parameter that `cases report` varies, and its default values
    report_param: str = "dx"
    report_values: tuple = ()
    #: parameters `cases report` sets for every run (e.g. a shorter t_end)
    report_overrides: dict = {}
    #: parameters the scene once had and no longer has (they changed nothing it computes): a
    #: restart file of an earlier version that records them continues without them
    retired_params: tuple = ()
    #: metrics that are NaN whatever the run's length, with the reason the summary gives (its
    #: note on the other NaN metrics says a run lacked their data: it said so of these too)
    nan_by_design: dict = {}

    def all_params(self) -> dict[str, Param]:
        out = {p.name: p for p in RUN_PARAMS}
        for p in self.params:
            out[p.name] = p
        return out

    def resolve(self, values: dict[str, Any] | None = None) -> dict[str, Any]:
        """Defaults overlaid with ``values`` (already typed or strings), every value checked."""
        allp = self.all_params()
        cfg = {name: p.default for name, p in allp.items()}
        for key, val in (values or {}).items():
            if key not in allp:
                raise ConfigError(
                    f"scene '{self.name}' has no parameter '{key}'; known: {', '.join(sorted(allp))}")
            p = allp[key]
            cfg[key] = p.parse(val) if isinstance(val, str) else p.check(val)
        self.check(cfg)
        return cfg

    def check(self, cfg: dict[str, Any]) -> None:
        """Cross-parameter checks; raise ConfigError naming the fields."""

    def build(self, cfg: dict[str, Any]) -> Model:
        raise NotImplementedError

    def metrics_from(self, cfg: dict[str, Any]) -> float:
        """The shortest t_end whose run gives the metrics data to work on (a scene whose metrics
        need a window of time says how long); a shorter run is warned and its summary says so,
        and `cases report` refuses it."""
        return 0.0

    def ran_long_enough(self, model: Model, cfg: dict[str, Any]) -> bool:
        """The run reached metrics_from: decided by the run's end, not its last sample, which
        may fall up to sample_dt before it."""
        return model.t >= self.metrics_from(cfg) * (1.0 - 1e-9)

    def metrics(self, model: Model, series: dict[str, dict[str, np.ndarray]],
                cfg: dict[str, Any]) -> dict[str, float]:
        """Scene metrics from the final model and the recorded series (name -> column arrays)."""
        return {}
