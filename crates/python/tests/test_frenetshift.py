"""Tests of the `frenetshift` Python package (run by `.ci/run` with pytest).

The CLI binary is taken from $FRENETSHIFT_BIN (set by `.ci/run`); the shared
sample data from $FRENETSHIFT_SHARED or `../shared/data` beside the repository.
"""

import csv
import json
import math
import os
import pathlib
import subprocess
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import frenetshift as fs

REPO = pathlib.Path(__file__).resolve().parents[3]
SHARED = pathlib.Path(os.environ.get("FRENETSHIFT_SHARED", REPO.parent / "shared" / "data"))
BIN = os.environ.get("FRENETSHIFT_BIN")

needs_shared = pytest.mark.skipif(
    not SHARED.is_dir(), reason=f"shared sample data not found at {SHARED}"
)
needs_cli = pytest.mark.skipif(not BIN, reason="FRENETSHIFT_BIN is not set (the CLI binary)")


def arc(radius=30.0, n=60, degrees=180.0):
    a = np.radians(np.linspace(0.0, degrees, n))
    return np.stack([radius * np.cos(a), radius * np.sin(a)], axis=1)


def test_round_trip_on_100k_points():
    path = fs.ReferencePath(arc())
    rng = np.random.default_rng(7)
    s_true = np.sort(rng.uniform(1.0, path.length - 1.0, 100_000))
    d_true = rng.uniform(-5.0, 5.0, 100_000)
    xy = path.to_cartesian(s_true, d_true)
    s, d, status = path.to_frenet(xy)
    assert s.dtype == np.float64 and status.dtype == np.int8
    assert np.all(status == 0), "every point is interior"
    back = path.to_cartesian(s, d)
    err = np.hypot(*(back - xy).T)
    assert err.mean() < 1e-9, err.mean()
    assert np.isfinite(s).all() and np.isfinite(d).all()


def test_a_long_input_equals_its_pieces():
    # Long inputs run one sweep per thread; each point's result must not depend
    # on where a sweep started.
    path = fs.ReferencePath(arc(radius=40.0, n=150, degrees=270.0))
    rng = np.random.default_rng(11)
    xy = rng.uniform(-50.0, 50.0, (200_000, 2))
    whole = path.to_frenet(xy)
    pieces = [path.to_frenet(xy[i : i + 1000]) for i in range(0, len(xy), 1000)]
    for k in range(3):
        assert np.array_equal(whole[k], np.concatenate([p[k] for p in pieces]))
    bad = xy.copy()
    bad[150_000, 1] = np.nan
    with pytest.raises(ValueError, match="150000"):
        path.to_frenet(bad)


def test_any_float_array_order_and_dtype():
    path = fs.ReferencePath(arc())
    xy = np.asfortranarray(arc(radius=31.0, n=200))
    a = path.to_frenet(xy)
    b = path.to_frenet(np.ascontiguousarray(xy))
    c = path.to_frenet(xy.astype(np.float32).astype(np.float64))
    d = path.to_frenet(xy.tolist())
    for x, y in zip(a, b):
        assert np.array_equal(x, y)
    for x, y in zip(a, d):
        assert np.array_equal(x, y)
    assert np.allclose(a[0], c[0], atol=1e-4)
    # A strided view is read correctly.
    big = np.zeros((200, 4))
    big[:, ::2] = xy
    assert np.array_equal(path.to_frenet(big[:, ::2])[0], a[0])


def test_headings_and_velocities_invert():
    path = fs.ReferencePath(arc())
    s = np.linspace(1.0, path.length - 1.0, 50)
    h = np.linspace(-3.0, 3.0, 50)
    back = path.heading_to_city(s, path.heading_to_frenet(s, h))
    assert np.allclose(np.cos(back), np.cos(h)) and np.allclose(np.sin(back), np.sin(h))
    v = np.stack([np.linspace(-5, 5, 50), np.linspace(3, -3, 50)], axis=1)
    assert np.allclose(path.velocity_to_city(s, path.velocity_to_frenet(s, v)), v)


@pytest.mark.parametrize(
    "points, why",
    [
        (np.zeros((5, 3)), "shape"),
        (np.zeros(10), "shape"),
        (np.array([[0.0, 0.0], [np.nan, 1.0]]), "nan"),
        (np.array([[1.0, 1.0], [1.0, 1.0], [1.0, 1.0]]), "distinct"),
        (np.array([[0.0, 0.0]]), "one point"),
    ],
)
def test_bad_paths_raise_value_error(points, why):
    with pytest.raises(ValueError):
        fs.ReferencePath(points)


def test_bad_points_raise_value_error():
    path = fs.ReferencePath(arc())
    with pytest.raises(ValueError, match="shape"):
        path.to_frenet(np.zeros((4, 3)))
    with pytest.raises(ValueError):
        path.to_frenet(np.array([[0.0, 1.0], [np.inf, 0.0]]))
    with pytest.raises(ValueError):
        path.to_cartesian(np.zeros(3), np.zeros(4))
    with pytest.raises(ValueError):
        path.to_cartesian(np.array([np.nan]), np.array([0.0]))


@needs_cli
def test_equals_the_cli_on_the_same_files(tmp_path):
    vertices = arc(radius=25.0, n=40, degrees=120.0)
    rng = np.random.default_rng(3)
    points = arc(radius=26.0, n=300, degrees=130.0) + rng.normal(0, 0.3, (300, 2))
    np.savetxt(tmp_path / "path.csv", vertices, delimiter=",", header="x,y", comments="", fmt="%.17g")
    np.savetxt(tmp_path / "points.csv", points, delimiter=",", header="x,y", comments="", fmt="%.17g")
    subprocess.run(
        [BIN, "frenet", "--path", "path.csv", "--points", "points.csv", "--out", "sd.csv"],
        cwd=tmp_path,
        check=True,
    )
    with open(tmp_path / "sd.csv") as f:
        rows = list(csv.DictReader(f))
    names = {"interior": 0, "before_start": 1, "after_end": 2, "ambiguous": 3}
    path = fs.ReferencePath(np.loadtxt(tmp_path / "path.csv", delimiter=",", skiprows=1))
    s, d, status = path.to_frenet(np.loadtxt(tmp_path / "points.csv", delimiter=",", skiprows=1))
    assert len(rows) == len(s)
    assert [float(r["s"]) for r in rows] == s.tolist()
    assert [float(r["d"]) for r in rows] == d.tolist()
    assert [names[r["status"]] for r in rows] == status.tolist()


def av1_counts(file):
    """Tracks, steps and the AGENT's rows of an Argoverse 1 CSV, by the csv module."""
    with open(file) as f:
        rows = list(csv.DictReader(f))
    tracks = {r["TRACK_ID"] for r in rows}
    steps = sorted({float(r["TIMESTAMP"]) for r in rows})
    agent = sorted(
        (float(r["TIMESTAMP"]), float(r["X"]), float(r["Y"])) for r in rows if r["OBJECT_TYPE"] == "AGENT"
    )
    return len(tracks), steps, agent


@needs_shared
def test_read_scenario_argoverse1_matches_the_csv_module():
    files = sorted((SHARED / "argoverse1").glob("*.csv"))
    assert files
    for file in files[:6]:
        sc = fs.read_scenario(str(file))
        n_tracks, steps, agent = av1_counts(file)
        assert sc.format == "av1"
        assert sc.positions.shape == (n_tracks, len(steps), 2)
        assert sc.mask.shape == (n_tracks, len(steps))
        assert np.allclose(sc.timestamps - sc.timestamps[0], np.array(steps) - steps[0])
        focal = sc.positions[sc.focal][sc.mask[sc.focal]]
        assert np.allclose(focal, np.array([[x, y] for _, x, y in agent]))
        assert np.isfinite(sc.positions).all()


@needs_shared
def test_read_scenario_argoverse2_matches_pyarrow():
    pq = pytest.importorskip("pyarrow.parquet", reason="pyarrow is not installed")
    files = sorted((SHARED / "argoverse2").glob("*/scenario_*.parquet"))
    assert files
    for file in files:
        table = pq.read_table(file).to_pydict()
        sc = fs.read_scenario(str(file))
        assert sc.format == "av2"
        assert sc.positions.shape[0] == len(set(table["track_id"]))
        assert sc.positions.shape[1] == len(set(table["timestep"]))
        assert int(sc.mask.sum()) == len(table["track_id"]), "one observation per row"
        assert sc.has_map and len(sc.lanes()) > 0
        # Argoverse 2 gives a heading and a velocity with every observation.
        heading, known = sc.headings
        velocity, vknown = sc.velocities
        assert np.array_equal(known, sc.mask) and np.array_equal(vknown, sc.mask)
        columns = ("track_id", "timestep", "heading", "velocity_x", "velocity_y")
        rows = {(t, s): (h, vx, vy) for t, s, h, vx, vy in zip(*(table[c] for c in columns))}
        steps = sorted(set(table["timestep"]))
        for i, tid in enumerate(sc.track_ids):
            for j in np.flatnonzero(sc.mask[i])[:5]:
                h, vx, vy = rows[(tid, steps[j])]
                assert abs(heading[i, j] - h) < 1e-9
                assert abs(velocity[i, j, 0] - vx) < 1e-9 and abs(velocity[i, j, 1] - vy) < 1e-9


@needs_shared
def test_read_scenario_commonroad_matches_elementtree():
    files = sorted((SHARED / "commonroad").glob("*.xml"))
    assert files
    lanelets = {str(f): len(ET.parse(f).getroot().findall("lanelet")) for f in files}
    windows = list(fs.read_dir(str(SHARED / "commonroad"), "commonroad"))
    assert windows, "the samples hold prediction windows"
    for sc in windows:
        assert sc.format == "commonroad" and sc.has_map
        assert len(sc.lanes()) == lanelets[sc.source_file], sc.source_file
        assert sc.mask[sc.focal].all(), "the focal track is fully observed"
    first = fs.read_scenario(windows[0].source_file)
    assert first.id == windows[0].id
    # A file with no window long enough is an error naming it, not an empty result.
    for f in files:
        if str(f) not in {sc.source_file for sc in windows}:
            with pytest.raises(ValueError, match=f.name):
                fs.read_scenario(str(f))


@needs_shared
def test_read_dir_yields_every_scenario():
    files = sorted((SHARED / "argoverse1").glob("*.csv"))
    it = fs.read_dir(str(SHARED / "argoverse1"), "av1", chunk=4)
    assert it.files == len(files)
    ids = [sc.id for sc in it]
    assert sorted(ids) == sorted(f.stem for f in files)


@needs_shared
@pytest.mark.parametrize("frame", ["frenet", "cartesian", "argo-nt"])
def test_normalize_denormalize_round_trip(frame):
    file = sorted((SHARED / "argoverse2").glob("*/scenario_*.parquet"))[0]
    sc = fs.read_scenario(str(file))
    sample = fs.normalize(sc, frame=frame, top_k=3)
    assert sample.frame == frame
    assert sample.focal_heading.shape == (sc.obs_steps,), "Argoverse 2 gives headings"
    future = sample.focal_future
    assert future is not None and future.dtype == np.float32
    city = sample.denormalize(future.astype(np.float64))
    truth = sc.positions[sc.focal, sc.obs_steps : sc.obs_steps + sc.pred_steps]
    assert city.shape == truth.shape
    # float32 sample coordinates: ~1e-5 m at city-scale distances.
    assert np.abs(city - truth).max() < 1e-4 * max(1.0, np.abs(truth).max() / 100.0)
    modes = np.stack([future, future + 1.0])
    assert sample.denormalize(modes).shape == (2, sc.pred_steps, 2)
    if frame != "cartesian":
        assert len(sample.paths) >= 1
    with pytest.raises(ValueError, match="max_neighbours|unknown field"):
        fs.normalize(sc, frame=frame, no_such_option=1)
    with pytest.raises(ValueError, match="unknown frame"):
        fs.normalize(sc, frame="polar")


@needs_shared
def test_route_views_bring_every_route_back_to_the_city():
    file = sorted((SHARED / "argoverse2").glob("*/scenario_*.parquet"))[0]
    sc = fs.read_scenario(str(file))
    sample = fs.normalize(sc, frame="frenet-routes", route_paths=3)
    views = sample.route_views()
    features = sample.route_features()
    assert features.shape == (len(views), 13) and np.isfinite(features).all()
    label = sample.oracle_route()
    assert label is not None and 0 <= label < len(views)
    truth = sc.positions[sc.focal, sc.obs_steps : sc.obs_steps + sc.pred_steps]
    for view in views:
        assert view.frame == "frenet-routes" and len(view.paths) == 1
        city = view.denormalize(view.focal_future.astype(np.float64))
        assert np.abs(city - truth).max() < 1e-2
    with pytest.raises(ValueError, match="route_paths"):
        fs.normalize(sc, frame="frenet-routes", route_paths=0)
    with pytest.raises(ValueError, match="frenet-routes"):
        fs.normalize(sc, frame="frenet").route_views()


def test_metrics_follow_argoverse():
    gt = np.array([[1.0, 0.0], [2.0, 0.0]])
    modes = np.array([[[1.0, 1.0], [2.0, 1.0]], [[0.0, 0.0], [2.0, 0.5]]])
    m = fs.metrics(modes, None, gt)
    assert (m["best_mode"], m["min_fde"], m["min_ade"], m["miss"]) == (1, 0.5, 0.75, False)
    assert m["brier_min_fde"] is None
    m = fs.metrics(modes, np.array([0.75, 0.25]), gt, k=1)
    assert m["best_mode"] == 0 and m["min_fde"] == 1.0
    with pytest.raises(ValueError):
        fs.metrics(modes[:, :1], None, gt)


def constant_velocity(sc):
    """A stand-in for the user's model: 6 constant-velocity modes, city frame."""
    hist = sc.positions[sc.focal, : sc.obs_steps]
    v = hist[-1] - hist[-2]
    t = np.arange(1, sc.pred_steps + 1)[:, None]
    return np.stack([hist[-1] + v * t * f for f in (1.0, 0.9, 1.1, 0.8, 1.2, 0.0)])


@needs_cli
def test_bring_your_own_model_scores_as_the_cli(tmp_path):
    run = lambda *a: subprocess.run([BIN, *a], cwd=tmp_path, check=True, capture_output=True)
    run("synth", "--out", "syn", "--scenarios", "200", "--seed", "5")
    run("split", "--data", "syn", "--out", "bench")
    bench = fs.load_benchmark(str(tmp_path / "bench"))
    test_ids = bench["splits"]["test"]
    assert test_ids and set(bench["splits"]) == {"train", "val", "val_report", "test"}
    scenarios = []
    for sid in test_ids:
        sc = fs.read_scenario(str(tmp_path / bench["files"][sid]) if not os.path.isabs(bench["files"][sid]) else bench["files"][sid])
        modes = constant_velocity(sc)
        scenarios.append({"id": sid, "modes": modes.tolist()})
    predictions = {"k": 6, "scenarios": scenarios}
    (tmp_path / "pred.json").write_text(json.dumps(predictions))
    run("evaluate", "--bench", "bench", "--split", "test", "--predictions", "pred.json", "--out", "ev")
    cli = json.loads((tmp_path / "ev" / "metrics.json").read_text())
    py = fs.evaluate(str(tmp_path / "bench"), "test", predictions)
    assert py == cli
    assert py["k6"]["all"]["count"] == len(test_ids)
    # A missing scenario is an error naming it, never a smaller denominator.
    short = {"k": 6, "scenarios": scenarios[1:]}
    with pytest.raises(ValueError, match=test_ids[0]):
        fs.evaluate(str(tmp_path / "bench"), "test", short)
    (tmp_path / "short.json").write_text(json.dumps(short))
    out = subprocess.run(
        [BIN, "evaluate", "--bench", "bench", "--split", "test", "--predictions", "short.json", "--out", "ev2"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
    )
    assert out.returncode == 1 and test_ids[0] in out.stderr
    # Strict as the CLI: a misspelt key is an error naming it; probabilities
    # that do not sum to 1 are normalised with a UserWarning naming the scenario.
    misspelt = {"k": 6, "scenarios": [dict(scenarios[0], probabilites=[1 / 6] * 6)] + scenarios[1:]}
    with pytest.raises(ValueError, match="probabilites"):
        fs.evaluate(str(tmp_path / "bench"), "test", misspelt)
    summing_to_6 = {"k": 6, "scenarios": [dict(scenarios[0], probabilities=[1.0] * 6)] + scenarios[1:]}
    with pytest.warns(UserWarning, match=test_ids[0]):
        scored = fs.evaluate(str(tmp_path / "bench"), "test", summing_to_6)
    assert scored["k6"]["all"]["count"] == len(test_ids)
    # Data edited after the split is refused, naming the file.
    edited = bench["files"][test_ids[0]]
    edited = edited if os.path.isabs(edited) else str(tmp_path / edited)
    with open(edited, "a") as f:
        f.write("\n")
    with pytest.raises(ValueError, match="when split read it"):
        fs.evaluate(str(tmp_path / "bench"), "test", predictions)


@needs_cli
def test_interaction_release_reads_with_its_maps(tmp_path):
    """A generated INTERACTION release (the CLI writes it) reads from Python as the CLI scans it."""
    run = lambda *a: subprocess.run([BIN, *a], cwd=tmp_path, check=True, capture_output=True, text=True)
    run("synth", "--out", "INT", "--interaction-files", "1")
    scan = run("scan", "INT", "--json")
    report = json.loads(scan.stdout)
    it = fs.read_dir(str(tmp_path / "INT"), "interaction", chunk=2)
    assert it.files == 3
    scenarios = list(it)
    assert len(scenarios) == report["scenarios_ok"] > 0
    vehicle = tmp_path / "INT/recorded_trackfiles/GEN_CHN_Roundabout/vehicle_tracks_000.csv"
    sc = fs.read_scenario(str(vehicle))
    assert sc.format == "interaction"
    assert sc.city == "GEN_CHN_Roundabout"
    # Pedestrians come from pedestrian_tracks_000.csv and are never focal.
    types = sc.object_types
    assert types[sc.focal] != "pedestrian"
    assert all(s.object_types[s.focal] != "pedestrian" for s in scenarios)
    assert any("pedestrian" in s.object_types for s in scenarios)


@needs_cli
@pytest.mark.parametrize("fmt,flag", [("womd", "--womd-files"), ("scenarionet", "--scenarionet-files")])
def test_waymo_and_scenarionet_releases_read_as_the_cli_scans_them(tmp_path, fmt, flag):
    """A generated Waymo Open Motion release (TFRecord shards) and ScenarioNet
    dataset (pickles) read from Python as `scan` counts them, one scenario per
    track to predict, or one per file's scenario with targets="first"."""
    run = lambda *a: subprocess.run([BIN, *a], cwd=tmp_path, check=True, capture_output=True, text=True)
    run("synth", "--out", "D", flag, "2", "--scenarios", "4")
    report = json.loads(run("scan", "D", "--format", fmt, "--json").stdout)
    scenarios = list(fs.read_dir(str(tmp_path / "D"), fmt))
    assert len(scenarios) == report["scenarios_ok"] > 4
    assert report["scenarios_failed"] == 0 and report["lane_fit_median_m"] is not None
    first = list(fs.read_dir(str(tmp_path / "D"), fmt, targets="first"))
    assert len(first) == (4 if fmt == "womd" else 2)
    # "all": `<scenario id>_<track id>`, the focal track the id's suffix.
    for s in scenarios[:5]:
        assert s.format == fmt
        assert s.id.endswith("_" + s.track_ids[s.focal])
        assert (s.obs_steps, s.pred_steps) == (11, 80)
        assert s.mask[s.focal, : s.obs_steps].all() and np.isfinite(s.positions).all()
        assert s.has_map and s.lanes(50.0)
    with pytest.raises(ValueError, match="targets"):
        fs.read_dir(str(tmp_path / "D"), fmt, targets="some")
