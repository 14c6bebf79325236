"""`frenetshift.torch`: Datasets over a benchmark's sample cache, collation,
the batched inverse, DDP sharding (torchrun, gloo) and the training example.

Skipped with a message where torch is not installed (`.ci/run` installs it).
"""

import json
import os
import pathlib
import pickle
import subprocess
import sys

import numpy as np
import pytest

import frenetshift as fs

torch = pytest.importorskip("torch", reason="torch is not installed (pip install torch)")
from torch.utils.data import DataLoader  # noqa: E402

from frenetshift.torch import (  # noqa: E402
    FrenetShiftDataset,
    FrenetShiftIterableDataset,
    collate,
    denormalize,
    shard_indices,
    to_predictions,
)

REPO = pathlib.Path(__file__).resolve().parents[3]
BIN = os.environ.get("FRENETSHIFT_BIN")
needs_cli = pytest.mark.skipif(not BIN, reason="FRENETSHIFT_BIN is not set (the CLI binary)")


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    """A tiny shift benchmark (absolute paths, so any working folder reads it)."""
    if not BIN:
        pytest.skip("FRENETSHIFT_BIN is not set (the CLI binary)")
    root = tmp_path_factory.mktemp("torchbench")
    run = lambda *a: subprocess.run([BIN, *a], check=True, capture_output=True, text=True)
    run("synth", "--out", str(root / "syn"), "--scenarios", "240", "--seed", "11")
    run("split", "--data", str(root / "syn"), "--out", str(root / "bench"))
    return root / "bench"


def test_shards_are_disjoint_and_cover_the_split_for_every_epoch():
    n = 103
    for epoch in range(3):
        parts = [shard_indices(n, r, 2, w, 3, seed=7, epoch=epoch) for r in range(2) for w in range(3)]
        flat = [i for p in parts for i in p]
        assert sorted(flat) == list(range(n)), "disjoint, and together every index once"
        assert parts == [shard_indices(n, r, 2, w, 3, seed=7, epoch=epoch) for r in range(2) for w in range(3)]
    assert shard_indices(n, 0, 2, 0, 1, seed=7, epoch=0) != shard_indices(n, 0, 2, 0, 1, seed=7, epoch=1)
    assert shard_indices(10, 1, 2, 0, 1, shuffle=False) == [1, 3, 5, 7, 9]
    for bad in [(0, 0, 0, 1), (2, 2, 0, 1), (0, 1, 1, 1)]:
        with pytest.raises(ValueError):
            shard_indices(10, *bad)


@needs_cli
def test_dataset_batches_have_the_documented_shapes_and_invert_exactly(bench):
    ds = FrenetShiftDataset(bench, "train")
    assert len(ds) == len(fs.load_benchmark(str(bench))["splits"]["train"])
    loader = DataLoader(ds, batch_size=8, shuffle=False, collate_fn=collate)
    batch = next(iter(loader))
    b, a, t_obs, _ = batch["agent_history"].shape
    assert b == 8 and batch["agent_history"].dtype == torch.float32
    assert batch["agent_history_mask"].shape == (b, a, t_obs)
    assert batch["agent_mask"][:, 0].all(), "the focal agent is agent 0"
    t_pred = batch["agent_future"].shape[2]
    assert batch["lane_vectors"].shape[0] == b and batch["lane_vectors"].shape[2] == 4
    l = batch["lane_mask"].shape[1]
    for name in ("lane_successors", "lane_predecessors", "lane_left", "lane_right"):
        edges, offsets = batch[name], batch[f"{name}_offsets"]
        assert edges.shape[1] == 2 and offsets.shape == (b + 1,) and int(offsets[-1]) == edges.shape[0]
        for s in range(b):
            rows = edges[int(offsets[s]) : int(offsets[s + 1])]
            assert ((rows >= s * l) & (rows < (s + 1) * l)).all(), "each sample's edges stay in its lanes"
    assert batch["scenario_id"] == ds.ids[:8]
    # From a worker process (one packed buffer across) the batch is the same, dtypes included.
    from_worker = next(iter(DataLoader(ds, batch_size=8, shuffle=False, num_workers=1, collate_fn=collate)))
    _equal_batches(from_worker, batch)
    # The per-sample path (a list of Samples through collate) equals the batched one.
    own = collate([ds[i] for i in range(8)])
    for key, value in own.items():
        if isinstance(value, torch.Tensor):
            assert torch.equal(value, batch[key]), key
    # denormalize: bit for bit each sample's own inverse; the ground truth comes back.
    modes = torch.stack([batch["agent_future"][:, 0], batch["agent_future"][:, 0] + 0.5], dim=1)
    city = denormalize(batch, modes)
    assert city.shape == (b, 2, t_pred, 2) and city.dtype == torch.float64
    for s in range(b):
        want = ds[s].denormalize(modes[s].numpy().astype(np.float64))
        assert np.array_equal(city[s].numpy(), want)
    # Pickling a Sample or the Dataset (spawned workers) keeps it exactly.
    again = pickle.loads(pickle.dumps(ds[3]))
    assert np.array_equal(again.lane_vectors, ds[3].lane_vectors) and again.scenario_id == ds[3].scenario_id
    ds2 = pickle.loads(pickle.dumps(ds))
    assert ds2.ids == ds.ids and np.array_equal(ds2[5].focal_history, ds[5].focal_history)
    doc = to_predictions(batch, modes, torch.tensor([[0.7, 0.3]] * b))
    assert doc["k"] == 2 and [s["id"] for s in doc["scenarios"]] == batch["scenario_id"]


def _equal_batches(got, want):
    assert set(got) == set(want)
    for key, value in want.items():
        if isinstance(value, torch.Tensor):
            assert got[key].dtype == value.dtype and torch.equal(got[key], value), key
        else:
            assert got[key] == value, key


def _worker_epochs(ds, collate_fn, epochs, keep):
    """Batches of a persistent 2-worker loader over `epochs`, in order; with
    `keep` every batch stays referenced until the end (its slot must not be
    refilled while it is), else each is copied and dropped (slots reused)."""
    loader = DataLoader(ds, batch_size=8, shuffle=False, num_workers=2, collate_fn=collate_fn,
                        persistent_workers=True)
    out = []
    for _ in range(epochs):
        for batch in loader:
            out.append(batch if keep else {k: v.clone() if isinstance(v, torch.Tensor) else v
                                           for k, v in batch.items()})
    return out


@pytest.mark.parametrize("keep", [True, False])
@pytest.mark.parametrize("shm", ["1", "0"])
def test_worker_batches_stay_intact_whether_kept_or_dropped(bench, monkeypatch, keep, shm):
    # Worker batches cross through shared-memory slots that each worker
    # refills; a batch the loop keeps must never be overwritten, a dropped
    # one frees its slot. FRENETSHIFT_TORCH_SHM=0 is the plain fallback.
    monkeypatch.setenv("FRENETSHIFT_TORCH_SHM", shm)
    ds = FrenetShiftDataset(bench, "train")
    want = [collate(ds.store.batch(list(range(s, min(s + 8, len(ds)))), True)) for s in range(0, len(ds), 8)]
    got = _worker_epochs(ds, collate, 3, keep)
    assert len(got) == 3 * len(want)
    for i, batch in enumerate(got):
        _equal_batches(batch, want[i % len(want)])
    # A list of Samples collated in a worker (a Dataset without
    # `__getitems__`) crosses the same way.
    class PerSample(torch.utils.data.Dataset):
        def __len__(self):
            return len(ds)

        def __getitem__(self, i):
            return ds[i]

    for i, batch in enumerate(_worker_epochs(PerSample(), collate, 1, keep)):
        # (Samples do not know their split position: no `domain`, `index`.)
        _equal_batches(batch, {k: v for k, v in want[i].items() if k not in ("domain", "index")})


@needs_cli
def test_workers_read_disjoint_shards_whose_union_is_the_split(bench):
    ds = FrenetShiftIterableDataset(bench, "train", batch_size=16, seed=3)
    seen = []
    for batch in DataLoader(ds, batch_size=None, num_workers=2):
        seen.extend(batch["scenario_id"])
    assert sorted(seen) == sorted(ds.ids), "every sample once"
    ds.set_epoch(1)
    again = [i for batch in DataLoader(ds, batch_size=None, num_workers=2) for i in batch["scenario_id"]]
    assert sorted(again) == sorted(seen) and again != seen, "a new order per epoch, the same samples"


@needs_cli
def test_bad_input_raises_value_error_naming_what(bench, tmp_path):
    with pytest.raises(ValueError, match="not a shift benchmark folder"):
        FrenetShiftDataset(tmp_path, "train")
    with pytest.raises(ValueError, match="unknown split 'trian'"):
        FrenetShiftDataset(bench, "trian")
    with pytest.raises(ValueError, match="unknown frame"):
        FrenetShiftDataset(bench, "train", frame="polar")
    with pytest.raises(ValueError, match="no_such_option"):
        FrenetShiftDataset(bench, "train", no_such_option=3)
    with pytest.raises(ValueError, match="not built for frame 'argo-nt'"):
        FrenetShiftDataset(bench, "val", frame="argo-nt", build=False)
    with pytest.raises(ValueError, match="batch_size"):
        FrenetShiftIterableDataset(bench, "train", batch_size=0)


def _example(bench, out, *launcher, steps=12):
    cmd = [*launcher, str(REPO / "examples" / "torch_train.py"), "--bench", str(bench), "--out", str(out),
           "--steps", str(steps), "--batch-size", "16"]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    k6 = metrics["k6"]["all"]
    test_ids = fs.load_benchmark(str(bench))["splits"]["test"]
    assert k6["count"] == len(test_ids) and np.isfinite(k6["min_ade"]) and np.isfinite(k6["min_fde"])
    return done.stdout


@needs_cli
def test_the_training_example_runs_and_scores(bench, tmp_path):
    out = _example(bench, tmp_path / "one", sys.executable)
    assert "test minADE" in out


@needs_cli
def test_the_example_under_torchrun_ddp_splits_the_train_set_between_ranks(bench, tmp_path):
    out = tmp_path / "ddp"
    launcher = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2"]
    _example(bench, out, *launcher)
    ranks = [json.loads((out / f"seen_rank{r}.json").read_text()) for r in range(2)]
    assert all(r["first_epoch_complete"] for r in ranks), ranks
    a, b = set(ranks[0]["ids"]), set(ranks[1]["ids"])
    assert a and b and not a & b, "the ranks saw disjoint scenarios"
    train = fs.load_benchmark(str(bench))["splits"]["train"]
    assert sorted(a | b) == sorted(train), "whose union is the train split"


@needs_cli
def test_a_builder_killed_mid_build_leaves_a_cache_the_next_one_completes(tmp_path):
    import signal
    import time

    run = lambda *a: subprocess.run([BIN, *a], check=True, capture_output=True, text=True)
    run("synth", "--out", str(tmp_path / "syn"), "--scenarios", "1500", "--seed", "3")
    run("split", "--data", str(tmp_path / "syn"), "--out", str(tmp_path / "bench"))
    bench = tmp_path / "bench"
    code = f"import frenetshift as fs; fs.open_store({str(bench)!r}, 'train')"
    child = subprocess.Popen([sys.executable, "-c", code], env=dict(os.environ, RAYON_NUM_THREADS="1"))
    samples = lambda: [p for p in (bench / "cache").glob("*/samples/*.sample") if not p.name.startswith(".")]
    deadline = time.time() + 120
    while len(samples()) < 20 and child.poll() is None and time.time() < deadline:
        time.sleep(0.01)
    child.send_signal(signal.SIGKILL)
    child.wait()
    partial = len(samples())
    # The next builder takes the lock (the kernel released it), finishes, and every sample reads back.
    ds = FrenetShiftDataset(bench, "train")
    if partial >= len(ds):
        assert ds.store.written == 0
    else:
        # It resumed: what the killed one finished is kept (its last file may be redone).
        assert 0 < ds.store.written <= len(ds) - partial + 1, (ds.store.written, partial, len(ds))
    batch = ds.store.batch(list(range(len(ds))))
    assert batch["scenario_id"] == ds.ids
