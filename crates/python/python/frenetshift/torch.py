"""Frenét+ inside a PyTorch training loop.

``FrenetShiftDataset`` (map-style) and ``FrenetShiftIterableDataset`` (sharded
by ``torch.distributed`` rank × DataLoader worker) read a shift benchmark's
split from its sample cache, built on first use by one process while the
others wait. ``collate`` pads samples into the dict below; ``denormalize``
brings ``[B, K, T, 2]`` sample-frame modes back to the city frame, batched;
``to_predictions`` makes the document ``frenetshift evaluate`` scores.

    loader = DataLoader(FrenetShiftDataset("bench", "train"), batch_size=64,
                        shuffle=True, num_workers=2, collate_fn=collate)

A batch (``B`` samples; ``A`` agents, focal first; ``T_obs``/``T_pred`` steps;
``V`` lane vectors, ``L`` lanes, ``P`` candidate paths of ``M`` points, each
padded to the batch's largest; padding is 0, or −1 for indices):

==========================  ===================  =======  ================================
key                         shape                dtype    meaning (units, frame)
==========================  ===================  =======  ================================
scenario_id, city           list of B            str      ids and city/map names
domain, index               [B]                  int64    road-geometry domain; position in the split
agent_history               [B, A, T_obs, 2]     float32  positions, m, sample frame
agent_history_mask          [B, A, T_obs]        bool     observed entries
agent_future                [B, A, T_pred, 2]    float32  future positions, m, sample frame
agent_future_mask           [B, A, T_pred]       bool     known entries (none without a future)
agent_mask                  [B, A]               bool     agents that exist (focal always)
has_future                  [B]                  bool     the sample has a ground truth
focal_heading               [B, T_obs]           float32  rad, relative to the frame (0: unknown)
focal_heading_mask          [B]                  bool     the dataset gave headings
lane_vectors                [B, V, 4]            float32  centerline segments (x0, y0, x1, y1), m
lane_vector_mask            [B, V]               bool     real vectors
lane_of_vector              [B, V]               int64    lane l < L of each vector (−1 padded)
lane_mask                   [B, L]               bool     real lanes
lane_id                     [B, L]               int64    the dataset's lane ids
lane_is_intersection        [B, L]               bool     inside an intersection
lane_turn                   [B, L]               int8     −1 left, 0 none, 1 right
lane_has_traffic_control    [B, L]               bool     governed by a traffic control
lane_successors             [E, 2]               int64    edges (from, to) over flattened lanes b·L + l
lane_successors_offsets     [B + 1]              int64    sample b's edges: rows offsets[b]:offsets[b+1]
lane_predecessors(_offsets) as above                      entered from
lane_left(_offsets)         as above                      same-direction neighbour on the left
lane_right(_offsets)        as above                      same-direction neighbour on the right
frame_kind                  [B]                  uint8    0 Cartesian (agent-centric), 1 Frenét
origin, heading_rad         [B, 2], [B]          float64  Cartesian frame: city origin (m), x axis (rad)
path_xy                     [B, P, M, 2]         float64  candidate reference paths, city frame, m, best first
path_len                    [B, P]               int64    points of each path (0: padded)
path_s_offset               [B, P]               float64  arc length subtracted from s, m
path_score                  [B, P]               float64  S1 + S2 score (lower is better)
projection                  [B]                  uint8    0 Frenét+ (exact), 1 orthogonal (argo-nt)
fallback                    [B]                  bool     no usable lane: straight path along the heading
==========================  ===================  =======  ================================

A Frenét sample is expressed along ``path_xy[b, 0]``: x is ``s − path_s_offset``
and y is ``d`` (left positive). Only this module imports torch.
"""

from __future__ import annotations

import collections
import math
import mmap
import os
import secrets
import weakref
from typing import Any, Dict, Iterator, List, Optional, Sequence, Union

import numpy as np
import torch
from torch.utils.data import Dataset, IterableDataset, get_worker_info

from . import _native

__all__ = [
    "FrenetShiftDataset",
    "FrenetShiftIterableDataset",
    "collate",
    "denormalize",
    "to_predictions",
    "shard_indices",
]

Batch = Dict[str, Any]


def _views(buf: torch.Tensor, layout: list, rest: dict) -> Batch:
    """The batch's tensors as views of one byte buffer (``_Packed``'s inverse)."""
    storage = buf.untyped_storage()
    base = buf.storage_offset()
    out: Batch = {}
    for key, dtype, shape, offset, nbytes in layout:
        size = dtype.itemsize
        out[key] = torch.empty(0, dtype=dtype).set_(storage, (base + offset) // size, shape)
    out.update(rest)
    return out


class _Packed(dict):
    """A batch made in a DataLoader worker whose arrays lie in one byte
    buffer, so that it crosses to the main process as one shared-memory
    tensor (torch sends every tensor through its own file descriptor, which
    for ~40 small tensors per batch costs more than reading the samples), and
    becomes a plain dict of views there. The fallback of ``_Slotted``."""

    def __reduce__(self):  # noqa: D105
        return (_views, (self._buf, self._layout, self._rest))


# Batches from DataLoader workers cross to the main process through slots:
# shared memory (a Linux memfd) that a worker keeps and refills batch after
# batch, so neither side pays for new shared memory, page faults and a file
# descriptor passed over a socket per batch (what torch does for a tensor:
# half of a worker's time and most of the main process's). The main process
# maps a slot through /proc/<worker>/fd/<fd>; byte 0 of the slot's header
# says whether it is lent (1) or free (0): the worker lends it when it writes
# a batch, the main process frees it when the batch's last tensor is gone. A
# worker whose slots are all lent (batches kept by the training loop) makes
# another one. FRENETSHIFT_TORCH_SHM=0, or a system without memfd and
# /proc, sends batches as ``_Packed`` instead.
_HEADER = 64  # byte 0: lent; bytes 8..16: the slot's token (int64)


_SLOTS_POSSIBLE: Dict[int, bool] = {}


def _slots_possible() -> bool:
    """Whether this process can send batches through slots (asked once per process)."""
    pid = os.getpid()
    if pid not in _SLOTS_POSSIBLE:
        _SLOTS_POSSIBLE[pid] = _probe_slots()
    return _SLOTS_POSSIBLE[pid]


def _probe_slots() -> bool:
    if os.environ.get("FRENETSHIFT_TORCH_SHM", "1") == "0":
        return False
    if not hasattr(os, "memfd_create") or not os.path.isdir(f"/proc/{os.getpid()}/fd"):
        return False
    try:  # Yama's scopes 2 and 3 forbid opening another process's fds.
        with open("/proc/sys/kernel/yama/ptrace_scope") as f:
            return int(f.read().strip() or "0") <= 1
    except (OSError, ValueError):
        return True


class _Slot:
    """One worker-side block of shared memory: header, then ``capacity`` bytes."""

    def __init__(self, capacity: int) -> None:
        self.capacity = capacity
        self.fd = os.memfd_create("frenetshift-batch", os.MFD_CLOEXEC)
        os.ftruncate(self.fd, _HEADER + capacity)
        self.map = mmap.mmap(self.fd, _HEADER + capacity)
        self.array = np.frombuffer(self.map, dtype=np.uint8)
        self.token = secrets.randbits(62)
        self.array[8:16].view(np.int64)[0] = self.token

    def lend(self, nbytes: int) -> np.ndarray:
        self.array[0] = 1
        return self.array[_HEADER:_HEADER + nbytes]


class _Slots:
    """This process's slots (one pool per worker process)."""

    _pool: Optional["_Slots"] = None

    def __init__(self) -> None:
        self.pid = os.getpid()
        self.slots: List[_Slot] = []

    @classmethod
    def here(cls) -> "_Slots":
        if cls._pool is None or cls._pool.pid != os.getpid():
            cls._pool = cls()
        return cls._pool

    def take(self, nbytes: int) -> _Slot:
        """A free slot of at least ``nbytes`` (a new one, with room to spare, if none is)."""
        for slot in self.slots:
            if slot.array[0] == 0 and slot.capacity >= nbytes:
                return slot
        slot = _Slot(max(-(-(nbytes * 5 // 4) // 4096) * 4096, 4096))
        self.slots.append(slot)
        return slot


class _Slotted(dict):
    """A batch written into a worker's slot: a dict of tensors over it there,
    and (pickled) the slot's address, rebuilt as views in the main process."""

    def __reduce__(self):  # noqa: D105
        self._sent = True
        return (_attach, (self._pid, self._slot.fd, self._slot.token, self._layout, self._rest))

    def __del__(self) -> None:
        if not getattr(self, "_sent", True):
            self._slot.array[0] = 0  # never sent: nobody else will free it


def _slotted(slot: _Slot, nbytes: int, layout: list, rest: dict) -> Batch:
    storage = torch.from_numpy(slot.array[_HEADER:_HEADER + nbytes])
    out = _Slotted(_views(storage, layout, rest))
    out._slot, out._pid, out._layout, out._rest, out._sent = slot, os.getpid(), layout, rest, False
    return out


class _Mapping:
    """The main process's map of one worker slot."""

    def __init__(self, pid: int, fd: int) -> None:
        path = f"/proc/{pid}/fd/{fd}"
        try:
            with open(path, "r+b") as f:
                flags = mmap.MAP_SHARED | getattr(mmap, "MAP_POPULATE", 0)
                self.map = mmap.mmap(f.fileno(), 0, flags=flags)
        except OSError as e:
            raise RuntimeError(
                f"cannot map DataLoader worker {pid}'s batch through {path}: {e}; set "
                "FRENETSHIFT_TORCH_SHM=0 to send batches through torch's shared memory instead"
            ) from e
        self.array = np.frombuffer(self.map, dtype=np.uint8)

    def token(self) -> int:
        return int(self.array[8:16].view(np.int64)[0])


class _Lease:
    """A slot's batch bytes as an array (``np.asarray(lease)``) that frees
    the slot for its worker when the batch's last tensor is gone."""

    def __init__(self, mapping: _Mapping, nbytes: int) -> None:
        self.mapping = mapping
        self.__array_interface__ = {"shape": (nbytes,), "typestr": "|u1", "version": 3,
                                    "data": (mapping.array.ctypes.data + _HEADER, False)}

    def __del__(self) -> None:
        self.mapping.array[0] = 0


# Maps of worker slots by (pid, fd): a map lives while a batch of its slot
# does, and the last _KEEP used stay mapped (a worker refills the same few
# slots, so they are mapped once; those of exited workers age out).
_MAPPINGS: "weakref.WeakValueDictionary[tuple, _Mapping]" = weakref.WeakValueDictionary()
_RECENT: "collections.OrderedDict[tuple, _Mapping]" = collections.OrderedDict()
_KEEP = 16


def _attach(pid: int, fd: int, token: int, layout: list, rest: dict) -> Batch:
    """``_Slotted``'s inverse in the main process: the batch as views of the slot."""
    nbytes = max((offset + n for _, _, _, offset, n in layout), default=0)
    mapping = _MAPPINGS.get((pid, fd))
    if mapping is None or mapping.token() != token:
        mapping = _Mapping(pid, fd)
        if mapping.token() != token or mapping.array.size < _HEADER + nbytes:
            raise RuntimeError(f"DataLoader worker {pid}'s slot {fd} does not hold the batch sent")
        _MAPPINGS[(pid, fd)] = mapping
    _RECENT[(pid, fd)] = mapping
    _RECENT.move_to_end((pid, fd))
    if len(_RECENT) > _KEEP:
        _RECENT.popitem(last=False)
    return _views(torch.from_numpy(np.asarray(_Lease(mapping, nbytes))), layout, rest)


def _layout_of(arrays: list) -> "tuple[list, int]":
    layout, total = [], 0
    for k, v in arrays:
        total = (total + 7) // 8 * 8
        layout.append((k, torch.from_numpy(v[:0].reshape(-1)).dtype, tuple(v.shape), total, v.nbytes))
        total += v.nbytes
    return layout, total


def _pack(batch: Batch) -> Batch:
    """A batch of numpy arrays, in a worker, as one buffer that crosses cheaply."""
    arrays = [(k, v) for k, v in batch.items() if isinstance(v, np.ndarray)]
    rest = {k: v for k, v in batch.items() if not isinstance(v, np.ndarray)}
    layout, total = _layout_of(arrays)
    slot = _Slots.here().take(total) if _slots_possible() else None
    buf = slot.lend(total) if slot is not None else np.empty(total, dtype=np.uint8)
    for (k, v), (_, _, _, offset, nbytes) in zip(arrays, layout):
        buf[offset:offset + nbytes] = np.ascontiguousarray(v).reshape(-1).view(np.uint8)
    if slot is not None:
        return _slotted(slot, total, layout, rest)
    return _packed(torch.from_numpy(buf), layout, rest)


_DTYPES = {"float32": torch.float32, "float64": torch.float64, "int64": torch.int64,
           "int8": torch.int8, "uint8": torch.uint8, "bool": torch.bool}


def _from_packed(packed: tuple) -> Batch:
    """``SampleStore.batch_packed``'s buffer, layout and lists as a ``_Packed`` batch."""
    buf, layout, rest = packed
    layout = [(k, _DTYPES[d], tuple(shape), offset, nbytes) for k, d, shape, offset, nbytes in layout]
    return _packed(torch.from_numpy(buf), layout, rest)


def _packed(storage: torch.Tensor, layout: list, rest: dict) -> Batch:
    out = _Packed(_views(storage, layout, rest))
    out._buf, out._layout, out._rest = storage, layout, rest
    return out


def _worker_batch(store: Any, indices: List[int]) -> Batch:
    """The samples at ``indices`` read and padded in a DataLoader worker,
    written into one of its slots (or one buffer, see ``_Packed``)."""
    if not _slots_possible():
        return _from_packed(store.batch_packed(indices))
    pool = _Slots.here()
    lent: Dict[str, Any] = {}

    def alloc(nbytes: int) -> np.ndarray:
        lent["slot"], lent["nbytes"] = pool.take(nbytes), nbytes
        return lent["slot"].lend(nbytes)

    try:
        _, layout, rest = store.batch_packed(indices, alloc)
    except BaseException:
        if "slot" in lent:
            lent["slot"].array[0] = 0
        raise
    layout = [(k, _DTYPES[d], tuple(shape), offset, n) for k, d, shape, offset, n in layout]
    return _slotted(lent["slot"], lent["nbytes"], layout, rest)


def _to_torch(batch: Batch) -> Batch:
    if isinstance(batch, (_Packed, _Slotted)):
        return batch
    if get_worker_info() is not None:
        return _pack(batch)
    return {k: torch.from_numpy(v) if isinstance(v, np.ndarray) else v for k, v in batch.items()}


def collate(items: Union[Sequence[_native.Sample], Batch]) -> Batch:
    """Pads a list of ``Sample`` (or takes a batch a dataset's ``__getitems__``
    already padded) into the dict of tensors in the module's table. Use as a
    DataLoader's ``collate_fn``."""
    if isinstance(items, dict):
        batch = items
    else:
        items = list(items)
        if not items:
            raise ValueError("cannot collate an empty batch")
        batch = _native.collate(items)
    return _to_torch(batch)


def _numpy(x: Any, dtype: Any) -> np.ndarray:
    if isinstance(x, torch.Tensor):
        x = x.detach().cpu().numpy()
    return np.ascontiguousarray(np.asarray(x), dtype=dtype)


_TRANSFORM = ("frame_kind", "origin", "heading_rad", "path_xy", "path_len", "path_s_offset", "projection")


def denormalize(batch: Batch, modes: torch.Tensor) -> torch.Tensor:
    """Sample-frame modes ``[B, K, T, 2]`` (any float dtype, any device) → city
    frame, float64 on the modes' device: each sample through its own frame,
    equal bit for bit to ``Sample.denormalize`` (no autograd)."""
    missing = [k for k in _TRANSFORM if k not in batch]
    if missing:
        raise ValueError(f"the batch lacks its transform: {', '.join(missing)} (collate it with frenetshift.torch.collate)")
    if not isinstance(modes, torch.Tensor):
        modes = torch.as_tensor(modes)
    if modes.dim() != 4 or modes.shape[-1] != 2:
        raise ValueError(f"modes must have shape [B, K, T, 2], got {list(modes.shape)}")
    dtypes = (np.uint8, np.float64, np.float64, np.float64, np.int64, np.float64, np.uint8)
    args = [_numpy(batch[k], d) for k, d in zip(_TRANSFORM, dtypes)]
    city = _native.denormalize_batch(*args, _numpy(modes, np.float64))
    return torch.from_numpy(city).to(modes.device)


def to_predictions(
    batch: Batch,
    modes: torch.Tensor,
    probabilities: Optional[torch.Tensor] = None,
) -> Dict[str, Any]:
    """The predictions document ``frenetshift evaluate`` (and
    ``frenetshift.evaluate``) scores, for one batch: ``modes`` ``[B, K, T, 2]``
    in the sample frame, ``probabilities`` ``[B, K]`` (optional; normalised by
    the scorer, which says so). Join batches with ``scenarios``:
    ``{"k": K, "scenarios": a["scenarios"] + b["scenarios"]}``."""
    city = denormalize(batch, modes).cpu().numpy()
    ids = batch["scenario_id"]
    if len(ids) != city.shape[0]:
        raise ValueError(f"modes hold {city.shape[0]} samples, the batch {len(ids)}")
    probs = None
    if probabilities is not None:
        probs = _numpy(probabilities, np.float64)
        if probs.shape != city.shape[:2]:
            raise ValueError(f"probabilities must have shape {list(city.shape[:2])}, got {list(probs.shape)}")
    scenarios = []
    for b, sid in enumerate(ids):
        entry: Dict[str, Any] = {"id": sid, "modes": city[b].tolist()}
        if probs is not None:
            entry["probabilities"] = probs[b].tolist()
        scenarios.append(entry)
    return {"k": int(city.shape[1]), "scenarios": scenarios}


class FrenetShiftDataset(Dataset):
    """A map-style Dataset over split ``split`` (``train``, ``val``,
    ``val_report``, ``test``, ``test_a``, ``test_b``) of the shift benchmark
    folder ``bench``, in ``frame`` (``frenet``, ``cartesian``, ``argo-nt``,
    ``frenet-shared``, ``frenet-routes``); ``normalizer``: NormalizerConfig fields (an unknown one
    raises ``ValueError``). The split's samples are normalized into
    ``bench/cache`` on first use; ``build=False`` only reads, and raises
    ``ValueError`` if that cache was not built. Items are ``Sample`` objects;
    with ``collate_fn=collate`` a DataLoader reads and pads each batch in one
    native call (``__getitems__``)."""

    def __init__(self, bench: Any, split: str, frame: str = "frenet", *, build: bool = True,
                 progress: bool = False, **normalizer: Any) -> None:
        self.store = _native.open_store(str(bench), split, frame, build, progress, **normalizer)
        self.frame = frame

    @property
    def ids(self) -> List[str]:
        """Scenario ids, in manifest order (the dataset's index order)."""
        return self.store.ids

    def __len__(self) -> int:
        return len(self.store)

    def _index(self, i: int) -> int:
        n = len(self.store)
        i = int(i)
        if i < 0:
            i += n
        if not 0 <= i < n:
            raise IndexError(f"index {i} out of range for {n} samples")
        return i

    def __getitem__(self, i: int) -> _native.Sample:
        return self.store.sample(self._index(i))

    def __getitems__(self, indices: Sequence[int]) -> Batch:
        # In the main process (num_workers=0) the native call reads on every
        # core; a worker reads on its own thread into one buffer, which
        # crosses to the main process as a single shared-memory tensor.
        indices = [self._index(i) for i in indices]
        if get_worker_info() is None:
            return self.store.batch(indices, True)
        return _worker_batch(self.store, indices)


def shard_indices(n: int, rank: int, world: int, worker: int, workers: int,
                  seed: int = 0, epoch: int = 0, shuffle: bool = True) -> List[int]:
    """The indices of ``0..n`` that (rank, worker) reads in ``epoch``: a
    permutation seeded by (seed, epoch) when ``shuffle``, dealt to ranks
    (every ``world``-th from ``rank``), then to a rank's workers the same way.
    For one (seed, epoch) the shards of every (rank, worker) are disjoint and
    together hold every index once; ranks differ by at most one sample
    (``torch.distributed.algorithms.Join`` handles the uneven last step)."""
    for name, value, bound in (("rank", rank, world), ("worker", worker, workers)):
        if bound < 1 or not 0 <= value < bound:
            raise ValueError(f"{name} {value} of {bound}: need 0 <= {name} < {bound}")
    order = np.random.default_rng([seed, epoch]).permutation(n) if shuffle else np.arange(n)
    return order[rank::world][worker::workers].tolist()


def _rank_world() -> "tuple[int, int]":
    if torch.distributed.is_available() and torch.distributed.is_initialized():
        return torch.distributed.get_rank(), torch.distributed.get_world_size()
    return 0, 1


class FrenetShiftIterableDataset(IterableDataset):
    """The iterable variant: each (rank, DataLoader worker) reads its own
    shard (``shard_indices``), deterministic for (``seed``, epoch); call
    ``set_epoch`` before each epoch as with ``DistributedSampler`` (with
    ``persistent_workers`` the workers keep the epoch they started with).
    With ``batch_size`` it yields padded batches (use the DataLoader with
    ``batch_size=None``), else ``Sample`` objects. Arguments otherwise as
    ``FrenetShiftDataset``."""

    def __init__(self, bench: Any, split: str, frame: str = "frenet", *, batch_size: Optional[int] = None,
                 shuffle: bool = True, seed: int = 0, drop_last: bool = False, build: bool = True,
                 progress: bool = False, **normalizer: Any) -> None:
        if batch_size is not None and batch_size < 1:
            raise ValueError(f"batch_size must be at least 1, got {batch_size}")
        self.store = _native.open_store(str(bench), split, frame, build, progress, **normalizer)
        self.frame = frame
        self.batch_size = batch_size
        self.shuffle = shuffle
        self.seed = seed
        self.drop_last = drop_last
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        """Sets the epoch that (with ``seed``) orders the next iteration."""
        self.epoch = int(epoch)

    @property
    def ids(self) -> List[str]:
        """Scenario ids of the whole split, manifest order."""
        return self.store.ids

    def indices(self) -> List[int]:
        """The indices this rank and worker read in the current epoch."""
        rank, world = _rank_world()
        info = get_worker_info()
        worker, workers = (info.id, info.num_workers) if info is not None else (0, 1)
        return shard_indices(len(self.store), rank, world, worker, workers, self.seed, self.epoch, self.shuffle)

    def __len__(self) -> int:
        rank, world = _rank_world()
        n = len(range(rank, len(self.store), world))
        if self.batch_size is None:
            return n
        return n // self.batch_size if self.drop_last else math.ceil(n / self.batch_size)

    def __iter__(self) -> Iterator[Any]:
        mine = self.indices()
        if self.batch_size is None:
            for i in mine:
                yield self.store.sample(i)
            return
        for start in range(0, len(mine), self.batch_size):
            chunk = mine[start:start + self.batch_size]
            if self.drop_last and len(chunk) < self.batch_size:
                return
            if get_worker_info() is None:
                yield _to_torch(self.store.batch(chunk, True))
            else:
                yield _worker_batch(self.store, chunk)
