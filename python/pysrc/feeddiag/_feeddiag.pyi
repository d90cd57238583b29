"""Type stubs of the compiled module feeddiag._feeddiag (re-exported by feeddiag)."""

from os import PathLike
from typing import Any, Callable, Dict, List, Literal, Optional, Tuple, Union, overload

import numpy as np
import numpy.typing as npt

__version__: str

_Path = Union[str, "PathLike[str]"]
_Samples = Union["Record", npt.ArrayLike]
_Quantity = Literal["displacement", "velocity", "acceleration"]
_Doc = Dict[str, Any]

class Error(ValueError):
    """A request feeddiag refuses (bad argument, unreadable or unfit file); the message is the engine's."""

class InternalError(Error):
    """A failure of the engine itself (a caught panic), not of the input."""

class Record:
    """Samples of one channel with their metadata."""

    def __init__(
        self,
        samples: npt.ArrayLike,
        sample_rate_hz: float,
        *,
        units: str = "1",
        channel: str = "x",
        speed_rad_s: Optional[float] = None,
        rpm: Optional[float] = None,
        excitation_hz: Optional[float] = None,
        force_n: Optional[float] = None,
        source: str = "array",
        start_time_s: float = 0.0,
        attributes: Optional[Dict[str, str]] = None,
    ) -> None: ...
    @property
    def samples(self) -> npt.NDArray[np.float64]: ...
    @property
    def sample_rate_hz(self) -> float: ...
    @property
    def units(self) -> str: ...
    @property
    def channel(self) -> str: ...
    @property
    def source(self) -> str: ...
    @property
    def shaft_speed_hz(self) -> Optional[float]: ...
    @property
    def duration_s(self) -> float: ...
    @property
    def metadata(self) -> _Doc: ...
    def write(self, path: _Path) -> None: ...
    def __len__(self) -> int: ...

class Machine:
    """A machine and its derived quantities at a motor speed (the keys of `feeddiag machine --json`)."""

    motor_speed_rad_s: float
    bpfo_hz: float
    bpfi_hz: float
    bsf_hz: float
    ftf_hz: float
    cage_speed_rad_s: float
    feed_speed_m_s: float
    k_bearing: float
    k_nut: float
    x_b0_m: float
    x_n0_m: float
    natural_frequencies_hz: List[float]
    damping_ratios: List[float]
    modal: _Doc
    derived: _Doc
    machine: _Doc

    def __init__(
        self, *, speed_rad_s: float = 16.0, worktable: bool = False, nut_position_m: Optional[float] = None
    ) -> None: ...
    @staticmethod
    def load(
        path: _Path, *, speed_rad_s: float = 16.0, worktable: bool = False, nut_position_m: Optional[float] = None
    ) -> "Machine": ...
    @property
    def name(self) -> str: ...
    def to_dict(self) -> _Doc: ...
    def to_toml(self) -> str: ...

def read_record(
    path: _Path,
    channel: Optional[str] = None,
    topic: Optional[str] = None,
    *,
    field: Optional[str] = None,
    sample_rate_hz: Optional[float] = None,
) -> Record: ...
def simulate(
    machine: Optional[Machine] = None,
    *,
    shape: Literal["none", "rectangle", "half-sine", "triangle"] = "none",
    depth_mm: Optional[float] = None,
    length_mm: Optional[float] = None,
    width_mm: Optional[float] = None,
    race: Literal["outer", "inner"] = "outer",
    row: Literal["left", "right"] = "left",
    speed_rad_s: float = 16.0,
    freq_hz: float = 120.0,
    force_n: float = 50.0,
    duration_s: float = 1.0,
    settle_s: float = 0.5,
    fs_hz: float = 10000.0,
    quantity: _Quantity = "displacement",
    noise_snr_db: Optional[float] = None,
    seed: Optional[int] = None,
    method: Literal["dopri5", "etd4"] = "dopri5",
    rtol: Optional[float] = None,
) -> Record: ...
def features(
    record: _Samples,
    sample_rate_hz: Optional[float] = None,
    bearing: Optional[str] = None,
    rpm: Optional[float] = None,
    *,
    speed_rad_s: Optional[float] = None,
    band: str = "kurtogram",
    prewhiten: bool = False,
    harmonics: Optional[int] = None,
    spectra: bool = False,
    window_s: Optional[float] = None,
    hop_s: Optional[float] = None,
) -> _Doc: ...
def diagnose_bearing(
    record: _Samples,
    bearing: str,
    rpm: Optional[float] = None,
    *,
    speed_rad_s: Optional[float] = None,
    sample_rate_hz: Optional[float] = None,
    window_s: float = 1.0,
    hop_s: Optional[float] = None,
) -> _Doc: ...

class LibraryStream:
    """A streaming library diagnosis (`SignatureLibrary.streaming`)."""

    def push(self, samples: npt.ArrayLike) -> List[_Doc]: ...
    @overload
    def finish(self) -> _Doc: ...
    @overload
    def finish(self, *, windows: Literal[True]) -> Tuple[List[_Doc], _Doc]: ...
    def summary(self) -> _Doc: ...
    @property
    def samples_pushed(self) -> int: ...
    @property
    def window_samples(self) -> int: ...
    @property
    def hop_samples(self) -> int: ...
    @property
    def operating_point(self) -> _Doc: ...
    @property
    def warnings(self) -> List[str]: ...

class SignatureLibrary:
    """A signature library read from its file."""

    @staticmethod
    def load(path: _Path) -> "SignatureLibrary": ...
    def info(self) -> _Doc: ...
    @property
    def path(self) -> str: ...
    @property
    def feature_names(self) -> List[str]: ...
    def entries(self) -> List[_Doc]: ...
    def features_array(self) -> npt.NDArray[np.float64]: ...
    def __len__(self) -> int: ...
    def diagnose(
        self,
        record: _Samples,
        sample_rate_hz: Optional[float] = None,
        speed_rad_s: Optional[float] = None,
        freq_hz: Optional[float] = None,
        force_n: Optional[float] = None,
        quantity: Optional[_Quantity] = None,
        *,
        rpm: Optional[float] = None,
        window_s: Optional[float] = None,
        hop_s: Optional[float] = None,
    ) -> _Doc: ...
    def streaming(
        self,
        sample_rate_hz: float,
        speed_rad_s: Optional[float] = None,
        freq_hz: Optional[float] = None,
        force_n: Optional[float] = None,
        quantity: Optional[_Quantity] = None,
        window_s: Optional[float] = None,
        hop_s: Optional[float] = None,
        *,
        rpm: Optional[float] = None,
        start_time_s: float = 0.0,
    ) -> LibraryStream: ...

def build_library(
    grid_path: _Path,
    out_path: _Path,
    threads: Optional[int] = None,
    shard: Union[str, Tuple[int, int], None] = None,
    resume: bool = False,
    progress: Optional[Callable[[int, int], Any]] = None,
) -> _Doc: ...
