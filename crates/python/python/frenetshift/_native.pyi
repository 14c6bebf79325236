"""Frenét+ domain normalization and the road-layout shift benchmark, in Rust.

Every array argument accepts any float array (C or F order, float32 or
float64, or a nested list); array calls release the GIL. Bad input raises
``ValueError`` with the message of the Rust library; no call returns NaN.
"""

from os import PathLike
from typing import Any, Callable, Dict, Iterator, List, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

_Path = Union[str, "PathLike[str]"]
_Floats = npt.ArrayLike

class ReferencePath:
    """A polyline (``float64 [N, 2]``, metres, driving order) with city <-> Frenét
    transforms. ``s`` is the arc length from the first vertex, ``d`` the signed
    lateral offset, positive left of the driving direction."""

    def __init__(self, points: _Floats) -> None:
        """Raises ``ValueError`` on a shape other than ``[N, 2]``, a non-finite
        value, or fewer than 2 distinct points."""
    @property
    def length(self) -> float:
        """Length of the path, metres."""
    @property
    def vertices(self) -> npt.NDArray[np.float64]:
        """The vertices, ``float64 [N, 2]``."""
    def to_frenet(
        self, xy: _Floats
    ) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.int8]]:
        """City ``[M, 2]`` -> ``(s [M], d [M], status [M])``. Status: 0 interior,
        1 before the start, 2 after the end, 3 ambiguous (finite, but need not
        invert). Points in trajectory order are fastest."""
    def to_cartesian(self, s: _Floats, d: _Floats) -> npt.NDArray[np.float64]:
        """``(s [M], d [M])`` -> city ``float64 [M, 2]``; the exact inverse of
        ``to_frenet`` for interior points."""
    def heading_to_frenet(self, s: _Floats, heading: _Floats) -> npt.NDArray[np.float64]:
        """City headings (radians) at arc lengths ``s`` -> Frenét headings ``[M]``."""
    def heading_to_city(self, s: _Floats, heading: _Floats) -> npt.NDArray[np.float64]:
        """Frenét headings (radians) at arc lengths ``s`` -> city headings ``[M]``."""
    def velocity_to_frenet(self, s: _Floats, v: _Floats) -> npt.NDArray[np.float64]:
        """City velocities ``[M, 2]`` (m/s) at ``s`` -> ``(ds/dt, dd/dt)`` ``[M, 2]``."""
    def velocity_to_city(self, s: _Floats, v: _Floats) -> npt.NDArray[np.float64]:
        """Frenét velocities ``[M, 2]`` at ``s`` -> city velocities ``[M, 2]``."""

class Scenario:
    """A scenario read from a dataset file. Positions are never NaN: missing
    observations are 0 and ``mask`` is False there."""

    @property
    def id(self) -> str: ...
    @property
    def city(self) -> str: ...
    @property
    def format(self) -> str:
        """``av1``, ``av2``, ``commonroad``, ``interaction``, ``womd`` or ``scenarionet``."""
    @property
    def source_file(self) -> str: ...
    @property
    def obs_steps(self) -> int:
        """Observed (history) steps."""
    @property
    def pred_steps(self) -> int:
        """Steps to predict after the observed ones."""
    @property
    def step_hz(self) -> float: ...
    @property
    def focal(self) -> int:
        """Index of the focal track."""
    @property
    def track_ids(self) -> List[str]: ...
    @property
    def object_types(self) -> List[str]: ...
    @property
    def timestamps(self) -> npt.NDArray[np.float64]:
        """Time of each step, seconds, ``[T]``."""
    @property
    def positions(self) -> npt.NDArray[np.float64]:
        """City frame, metres, ``[tracks, T, 2]``."""
    @property
    def mask(self) -> npt.NDArray[np.bool_]:
        """Where each track was observed, ``[tracks, T]``."""
    @property
    def headings(self) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
        """Headings (radians from +x) ``[tracks, T]`` and where known ``[tracks, T]``."""
    @property
    def velocities(self) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
        """Velocities (m/s) ``[tracks, T, 2]`` and where known ``[tracks, T]``."""
    @property
    def has_map(self) -> bool: ...
    def lanes(self, radius_m: Optional[float] = None) -> List[npt.NDArray[np.float64]]:
        """Lane centerlines ``[P, 2]``: all of the map's, or those within
        ``radius_m`` of the focal agent's last observed position."""

class ScenarioIterator(Iterator[Scenario]):
    """Scenarios of a folder, read ``chunk`` files at a time in parallel."""

    @property
    def files(self) -> int:
        """Number of data files in the folder."""
    def __next__(self) -> Scenario: ...

class Sample:
    """A normalized scenario: float32 coordinates in the sample frame, metres."""

    @property
    def scenario_id(self) -> str: ...
    @property
    def frame(self) -> str:
        """``cartesian``, ``frenet`` or ``argo-nt``."""
    @property
    def focal_history(self) -> npt.NDArray[np.float32]:
        """``[obs, 2]``."""
    @property
    def focal_heading(self) -> Optional[npt.NDArray[np.float32]]:
        """``[obs]`` radians relative to the frame, or None where unknown."""
    @property
    def focal_future(self) -> Optional[npt.NDArray[np.float32]]:
        """``[pred, 2]``, or None for a test-format scenario."""
    @property
    def neighbour_ids(self) -> List[str]: ...
    @property
    def neighbour_history(self) -> npt.NDArray[np.float32]:
        """``[N, obs, 2]``, 0 where masked."""
    @property
    def neighbour_history_mask(self) -> npt.NDArray[np.bool_]:
        """``[N, obs]``."""
    @property
    def neighbour_future(self) -> npt.NDArray[np.float32]:
        """``[N, pred, 2]``, 0 where masked."""
    @property
    def neighbour_future_mask(self) -> npt.NDArray[np.bool_]:
        """``[N, pred]``."""
    @property
    def lane_vectors(self) -> npt.NDArray[np.float32]:
        """Lane segments ``(x0, y0, x1, y1)``, ``[V, 4]``."""
    @property
    def lane_of_vector(self) -> npt.NDArray[np.uint32]:
        """Lane index of each vector, ``[V]``."""
    @property
    def paths(self) -> List[npt.NDArray[np.float64]]:
        """Top-k reference paths, city frame, best first (empty when Cartesian)."""
    def denormalize(self, modes: _Floats) -> npt.NDArray[np.float64]:
        """Sample-frame ``[K, T, 2]`` (or ``[T, 2]``) -> city frame, same shape."""
    def route_views(self) -> List["Sample"]:
        """A ``frenet-routes`` sample along each route (lane candidates, then the
        Cartesian one), each holding its route alone."""
    def oracle_route(self) -> Optional[int]:
        """The route the whole track follows (reads the future: a training label)."""
    def route_features(self) -> npt.NDArray[np.float64]:
        """``[routes, 13]`` route features from the observed history only."""

def read_scenario(
    path: _Path,
    format: Optional[str] = None,
    maps: Optional[_Path] = None,
    targets: str = "all",
) -> Scenario:
    """Reads one scenario file; ``format`` defaults from the file name
    (``vehicle_tracks_*.csv`` interaction, ``.csv`` av1, ``.parquet`` av2,
    ``.xml`` commonroad, ``*.tfrecord*`` womd, ``.pkl`` scenarionet). ``maps``:
    the Argoverse 1 map folder (default: found beside the data). A file of
    several scenarios gives the first. ``targets``: Waymo Open Motion and
    ScenarioNet, ``"all"`` (one scenario per track to predict, id
    ``<scenario id>_<track id>``) or ``"first"`` (id: the scenario id)."""

def read_dir(
    dir: _Path,
    format: str,
    maps: Optional[_Path] = None,
    chunk: int = 64,
    targets: str = "all",
) -> ScenarioIterator:
    """Iterates over every scenario of a dataset folder; a bad file raises
    ``ValueError`` naming it. ``targets`` as in ``read_scenario``."""

def list_files(dir: _Path, format: str) -> List[str]:
    """The scenario files of a dataset folder, sorted, as ``read_dir`` and
    ``frenetshift preprocess`` take them: blocks for Ray, Spark or a job array
    (``frenetshift preprocess --files-from``)."""

def normalize(scenario: Scenario, frame: str = "frenet", **config: Any) -> Sample:
    """Frenét+ (``frenet``), agent-centric (``cartesian``) or the original
    Argoverse "+map" heuristic (``argo-nt``). ``config``: NormalizerConfig
    fields (``top_k``, ``max_neighbours``, ``neighbour_radius_m``,
    ``lane_radius_m``, ``max_lanes``, ``candidates``)."""

def metrics(
    modes: _Floats,
    probabilities: Optional[_Floats],
    ground_truth: _Floats,
    k: int = 6,
) -> Dict[str, Any]:
    """Argoverse metrics of one forecast: ``min_ade``, ``min_fde``, ``miss``,
    ``brier_min_fde`` and ``best_mode``."""

def load_benchmark(dir: _Path) -> Dict[str, Any]:
    """A shift benchmark: ``manifest``, ``splits`` (name -> ids), ``files``
    (id -> scenario file), ``domains`` (id -> domain), ``fingerprint``."""

def evaluate(bench: _Path, split: str, predictions: Union[_Path, Dict[str, Any]]) -> Dict[str, Any]:
    """Scores ``predictions`` (a ``predictions.json`` path or the same dict:
    ``{"k": 6, "scenarios": [{"id", "modes", "probabilities"?}]}``, city frame)
    on ``split`` exactly as ``frenetshift evaluate``; returns ``metrics.json``."""

class SampleStore:
    """One benchmark split's samples in one frame, read from the sample cache
    (``open_store``). Pickles by its cache folder and ids, so DataLoader
    workers and ranks reopen it without rebuilding."""
    @property
    def ids(self) -> List[str]: ...
    @property
    def domains(self) -> List[int]: ...
    @property
    def cache_dir(self) -> str: ...
    @property
    def bench(self) -> str: ...
    @property
    def split(self) -> str: ...
    @property
    def frame(self) -> str: ...
    @property
    def written(self) -> int:
        """Samples this process wrote while opening the store."""
    def __len__(self) -> int: ...
    def sample(self, index: int) -> Sample: ...
    def batch(self, indices: List[int], parallel: bool = False) -> Dict[str, Any]:
        """The samples at ``indices`` padded into one batch: numpy arrays (the
        table in ``frenetshift.torch``) plus ``domain`` and ``index``;
        ``parallel`` reads them on every core."""
    def batch_packed(self, indices: List[int], alloc: Optional[Callable[[int], Any]] = None) -> Tuple[Any, List[Tuple[str, str, Tuple[int, ...], int, int]], Dict[str, Any]]:
        """``batch`` as one uint8 buffer, its layout ``(name, dtype, shape,
        offset, nbytes)`` and the lists (``scenario_id``, ``city``). With
        ``alloc`` (given the byte count, it returns a writable contiguous
        uint8 array at least that long) the batch is written into that array."""

def open_store(
    bench: _Path,
    split: str,
    frame: str = "frenet",
    build: bool = True,
    progress: bool = False,
    **config: Any,
) -> SampleStore:
    """Split ``train``, ``val``, ``val_report``, ``test``, ``test_a`` or
    ``test_b`` of a shift benchmark in ``frame``; ``config``: NormalizerConfig
    fields. Builds ``bench/cache`` where samples are missing (one process at a
    time: the others wait, then read); ``build=False`` raises ``ValueError``
    when the cache is incomplete, naming the frames that are built."""

def collate(samples: List[Sample]) -> Dict[str, Any]:
    """Pads samples into one batch of numpy arrays (``SampleStore.batch``'s dict)."""

def denormalize_batch(
    frame_kind: Any,
    origin: Any,
    heading_rad: Any,
    path_xy: Any,
    path_len: Any,
    path_s_offset: Any,
    projection: Any,
    modes: _Floats,
) -> Any:
    """Sample-frame modes ``[B, K, T, 2]`` -> city frame, float64, by each
    sample's transform (a batch's numpy arrays of those names); bit for bit
    ``Sample.denormalize``."""
