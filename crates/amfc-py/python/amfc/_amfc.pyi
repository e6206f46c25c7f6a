"""Type stubs of the native module amfc._amfc (re-exported by amfc)."""

import os
from typing import (
    Any,
    Callable,
    ClassVar,
    Dict,
    List,
    Mapping,
    Optional,
    Protocol,
    Sequence,
    Tuple,
    Union,
    final,
)

import numpy as np
import numpy.typing as npt

__all__ = [
    "AmfcController",
    "DesignWarning",
    "PidController",
    "Run",
    "Scenario",
    "ScenarioError",
    "ScenarioWarning",
    "SimulationError",
    "Sweep",
    "SweepInterrupted",
    "__version__",
    "_check_jobs",
    "_frequency_response",
    "_reference_model",
    "design",
    "linearize",
    "lyap",
    "simulate",
    "tune",
]
__version__: str

_FloatArray = npt.NDArray[np.float64]
_OverrideValue = Union[
    None, bool, int, float, str, List[Any], Tuple[Any, ...], Dict[str, Any], np.generic, npt.NDArray[Any]
]

class ScenarioError(ValueError):
    """A scenario, an override or an argument is invalid; the message is the command line's."""

class SimulationError(RuntimeError):
    """A run failed while running (divergence, non-finite state)."""

class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped a sweep; ``result`` holds what the call returns for the finished cases."""

    result: Any
    finished: int
    case_count: int

class DesignWarning(UserWarning):
    """A warning of the AMFC design, issued by simulate() once per scenario run with amfc or hgmfc."""

class ScenarioWarning(UserWarning):
    """A plausibility warning about a valid scenario, issued once when it is built."""

@final
class Scenario:
    """A validated scenario, read from a TOML scenario file."""

    @staticmethod
    def from_toml(path: Union[str, os.PathLike[str]]) -> Scenario: ...
    @staticmethod
    def from_toml_str(
        text: str, base_dir: Optional[Union[str, os.PathLike[str]]] = None
    ) -> Scenario: ...
    @staticmethod
    def paper(name: str) -> Scenario: ...
    @staticmethod
    def from_dict(
        d: Mapping[str, Any], base_dir: Optional[Union[str, os.PathLike[str]]] = None
    ) -> Scenario: ...
    @staticmethod
    def _restore(
        text: str,
        base_dir: Optional[Union[str, os.PathLike[str]]],
        origin: str,
        tables: Optional[Sequence[Tuple[str, str, Sequence[float], Sequence[float]]]] = None,
    ) -> Scenario: ...
    def with_overrides(self, overrides: Mapping[str, _OverrideValue]) -> Scenario: ...
    def to_toml(self) -> str: ...
    def to_dict(self) -> Dict[str, Any]: ...
    def __eq__(self, value: object, /) -> bool: ...
    def __hash__(self) -> int: ...
    @property
    def name(self) -> str: ...
    @property
    def description(self) -> Optional[str]: ...
    @property
    def controllers(self) -> List[str]: ...
    @property
    def origin(self) -> str: ...
    @property
    def warnings(self) -> List[Dict[str, Any]]: ...
    def __reduce__(self) -> Tuple[Any, Tuple[str, Optional[str], str]]: ...

@final
class Run:
    """One controller's run: numpy arrays named like the CSV columns, and the metrics."""

    COLUMNS: ClassVar[Tuple[str, ...]]
    @property
    def scenario(self) -> str: ...
    @property
    def controller(self) -> str: ...
    @property
    def metrics(self) -> Dict[str, Optional[float]]: ...
    @property
    def t_s(self) -> _FloatArray: ...
    @property
    def r_m_per_s(self) -> _FloatArray: ...
    @property
    def v_model_m_per_s(self) -> _FloatArray: ...
    @property
    def v_m_per_s(self) -> _FloatArray: ...
    @property
    def a_m_per_s2(self) -> _FloatArray: ...
    @property
    def p_l_pa(self) -> _FloatArray: ...
    @property
    def i_ma(self) -> _FloatArray: ...
    @property
    def f_load_n(self) -> _FloatArray: ...
    @property
    def a_model_m_per_s2(self) -> _FloatArray: ...
    @property
    def v_meas_m_per_s(self) -> _FloatArray: ...
    @property
    def a_meas_m_per_s2(self) -> _FloatArray: ...
    @property
    def i_spool_ma(self) -> _FloatArray: ...
    @property
    def columns(self) -> Tuple[str, ...]: ...
    @property
    def current_limit_ma(self) -> float: ...
    def to_pandas(self) -> Any: ...
    def plot(self) -> Any: ...
    def _repr_html_(self) -> str: ...
    def __len__(self) -> int: ...
    def __eq__(self, value: object, /) -> bool: ...
    def __hash__(self) -> int: ...
    def __reduce__(
        self,
    ) -> Tuple[Any, Tuple[str, str, Dict[str, Optional[float]], List[_FloatArray], bool, float]]: ...
    @staticmethod
    def _restore(
        scenario: str,
        controller: str,
        metrics: Mapping[str, Optional[float]],
        columns: Sequence[npt.ArrayLike],
        real_loop: bool,
        current_limit_ma: float,
    ) -> Run: ...

@final
class Sweep:
    """A validated sweep: a base scenario, a grid and/or Monte Carlo draws, controllers, metrics."""

    @staticmethod
    def from_toml(
        path: Union[str, os.PathLike[str]], overrides: Optional[Mapping[str, _OverrideValue]] = None
    ) -> Sweep: ...
    @staticmethod
    def from_toml_str(
        text: str,
        base_dir: Union[str, os.PathLike[str]] = ".",
        overrides: Optional[Mapping[str, _OverrideValue]] = None,
    ) -> Sweep: ...
    @staticmethod
    def _from_texts(
        text: str,
        base_text: str,
        base_name: str,
        origin: str,
        base_dir: Optional[Union[str, os.PathLike[str]]] = None,
        tables: Optional[Sequence[Tuple[str, str, Sequence[float], Sequence[float]]]] = None,
    ) -> Sweep: ...
    @property
    def swept_keys(self) -> List[str]: ...
    @property
    def controllers(self) -> List[str]: ...
    @property
    def metrics(self) -> List[str]: ...
    @property
    def case_count(self) -> int: ...
    @property
    def columns(self) -> Tuple[str, ...]: ...
    @property
    def base(self) -> Scenario: ...
    @property
    def origin(self) -> str: ...
    def cases(self) -> List[Dict[str, Any]]: ...
    def run_cases(self, indices: Sequence[int], jobs: int = 0) -> Dict[str, npt.NDArray[Any]]: ...
    def marginal(
        self,
        x: Optional[str] = None,
        y: Optional[str] = None,
        metric: str = "ss_error_pct",
        controller: Optional[str] = None,
        jobs: int = 0,
    ) -> Dict[str, Any]: ...
    def __reduce__(self) -> Tuple[Any, Tuple[str, str, str, str, Optional[str]]]: ...

class _UpdatingController(Protocol):
    def update(self, t_s: float, r_m_per_s: float, v_m_per_s: float, a_m_per_s2: float) -> float: ...

_ControllerArg = Union[
    str, _UpdatingController, Callable[[float, float, float, float], float], None
]

@final
class AmfcController:
    """The discrete AMFC (or HGMFC relay) of a scenario, for a user's own loop."""

    @staticmethod
    def from_scenario(scenario: Scenario, law: str = "linear") -> AmfcController: ...
    def update(self, t_s: float, r_m_per_s: float, v_m_per_s: float, a_m_per_s2: float) -> float: ...
    def output(self, t_s: float, r_m_per_s: float, v_m_per_s: float, a_m_per_s2: float) -> float: ...
    def advance(
        self, t_s: float, r_m_per_s: float, v_m_per_s: float, a_m_per_s2: float, u_ma: float
    ) -> None: ...
    def reset(self) -> None: ...
    @property
    def model_state(self) -> Tuple[float, float]: ...
    @property
    def period_s(self) -> float: ...
    @property
    def law(self) -> str: ...

@final
class PidController:
    """The discrete PID of a scenario (trapezoidal integral), for a user's own loop."""

    @staticmethod
    def from_scenario(scenario: Scenario) -> PidController: ...
    def update(self, t_s: float, r_m_per_s: float, v_m_per_s: float, a_m_per_s2: float) -> float: ...
    def output(self, t_s: float, r_m_per_s: float, v_m_per_s: float, a_m_per_s2: float) -> float: ...
    def advance(
        self, t_s: float, r_m_per_s: float, v_m_per_s: float, a_m_per_s2: float, u_ma: float
    ) -> None: ...
    def reset(self) -> None: ...
    @property
    def integral_m(self) -> float: ...

def simulate(scenario: Scenario, controller: _ControllerArg = None) -> Run: ...
def design(scenario: Scenario) -> Dict[str, Any]: ...
def linearize(scenario: Scenario, velocity_m_per_s: float) -> Dict[str, Any]: ...
def lyap(A: npt.ArrayLike, Q: npt.ArrayLike) -> _FloatArray: ...
def tune(
    scenario: Scenario,
    method: str = "rosenbrock",
    bounds: Optional[Mapping[str, Tuple[float, float]]] = None,
    seeds: int = 1,
) -> Dict[str, Any]: ...
def _frequency_response(
    scenario: Scenario,
    velocity_m_per_s: Optional[float] = None,
    f_min_hz: float = 0.1,
    f_max_hz: float = 1000.0,
    points: int = 200,
) -> Dict[str, Any]: ...
def _reference_model(scenario: Scenario) -> Dict[str, Any]: ...
def _check_jobs(jobs: int) -> int: ...
