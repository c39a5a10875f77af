"""Type stubs of the fesknee extension module (src/python/mod.rs)."""

from os import PathLike
from pathlib import Path as _Path
from typing import Any, Optional, Sequence, Tuple, TypedDict, Union

import numpy as np
import numpy.typing as npt

ArrayLike = Union[npt.ArrayLike, Sequence[float]]
Path = Union[str, "PathLike[str]"]
#: A programme CSV's path, or ``(time_s, pulsewidth_us)`` arrays held between samples.
Programme = Union[Path, Tuple[ArrayLike, ArrayLike]]

class Simulation(TypedDict):
    time: npt.NDArray[np.float64]
    angle: npt.NDArray[np.float64]
    pulsewidth: npt.NDArray[np.float64]

class Trial:
    """A measured trial: times (s), knee angles (deg) and, stimulated, pulsewidths (µs)."""

    def __init__(
        self, time: ArrayLike, angle: ArrayLike, pulsewidth: Optional[ArrayLike] = None
    ) -> None: ...
    @property
    def time(self) -> npt.NDArray[np.float64]: ...
    @property
    def angle(self) -> npt.NDArray[np.float64]: ...
    @property
    def pulsewidth(self) -> Optional[npt.NDArray[np.float64]]: ...
    @property
    def source(self) -> Optional[_Path]: ...
    def __len__(self) -> int: ...
    def to_csv(self) -> str: ...

def read_trial(
    path: Path,
    *,
    angle: Optional[str] = None,
    analog: Optional[str] = None,
    time: Optional[str] = None,
    pulsewidth: Optional[str] = None,
    angle_from: str = "vertical",
    flexion_positive: bool = False,
    radians: bool = False,
) -> Trial: ...
def read_programme(
    path: Path,
    *,
    time: str,
    pulsewidth: str,
    current: Optional[str] = None,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
def fit_passive(
    trial: Trial,
    *,
    subject: Optional[Path] = None,
    urdf: Optional[Path] = None,
    seed: int = 1,
    optimizer: str = "cmaes-lm",
    population: Optional[int] = None,
    generations: Optional[int] = None,
    lm_iterations: Optional[int] = None,
    dynamics: str = "rapier",
    dt: float = 0.001,
    substeps: int = 1,
    search_dt: Optional[float] = None,
    ridge: Optional[float] = None,
    friction: Optional[bool] = None,
    mf: str = "tri",
    checkpoint: Optional[Path] = None,
    progress: bool = True,
) -> Model: ...
def fit_active(
    trial: Trial,
    model: Model,
    *,
    stimulation: Optional[Programme] = None,
    pendulum: Optional[Trial] = None,
    passive: Optional[str] = None,
    activation: str = "dynamic",
    optimizer: str = "lm",
    seed: int = 1,
    subject: Optional[Path] = None,
    urdf: Optional[Path] = None,
    generations: Optional[int] = None,
    population: Optional[int] = None,
    render_iterations: Optional[int] = None,
    ridge: Optional[float] = None,
    rules: Optional[str] = None,
    checkpoint: Optional[Path] = None,
    progress: bool = True,
) -> Model: ...
def fit_session(
    path: Path,
    *,
    fatigue: bool = True,
    offsets: bool = True,
    friction: bool = True,
    passive: str = "refined",
    seed: int = 1,
    restarts: int = 1,
    subject: Optional[Path] = None,
    urdf: Optional[Path] = None,
    checkpoint: Optional[Path] = None,
    progress: bool = True,
) -> Model: ...

class Model:
    """An identified knee model: the JSON model file of ``fesknee fit``."""

    @staticmethod
    def load(path: Path) -> Model: ...
    def save(self, path: Path) -> None: ...
    def to_json(self) -> str: ...
    def to_dict(self) -> dict[str, Any]: ...
    @property
    def stage1_mse(self) -> Optional[float]: ...
    @property
    def stage2_mse(self) -> Optional[float]: ...
    def simulate(
        self,
        programme: Optional[Programme] = None,
        *,
        release_deg: Optional[float] = None,
        duration: Optional[float] = None,
        rate: float = 100.0,
        urdf: Optional[Path] = None,
    ) -> Simulation: ...
    def validate(
        self,
        trial: Trial,
        *,
        stimulation: Optional[Programme] = None,
        calibrate: Optional[float] = None,
        subject: Optional[Path] = None,
        urdf: Optional[Path] = None,
    ) -> dict[str, Any]: ...
    def score_session(
        self,
        path: Path,
        *,
        offsets: bool = True,
        calibrate: Optional[float] = None,
        subject: Optional[Path] = None,
        urdf: Optional[Path] = None,
    ) -> list[dict[str, Any]]: ...
    def step(self, angle: float, velocity: float, pulsewidth: float, dt: float) -> float: ...
    def reset(self) -> None: ...
