"""Benchmark of the Python bindings against a numpy reference of the paper's
transform (run by hand, not by CI):

    python crates/python/bench.py [--points 1000000]

The reference re-implements the algorithm of the paper's `frenet.py`
(Frenet-Strategy) in a few lines of numpy, as that code does: for each point,
the nearest centerline vertex by a vectorised distance over all vertices, the
segment after it (or before it at the end), and s, d from the projection onto
that segment's line through its slope — which is why the original gives NaN on
vertical segments. Both are timed in the same run on the same points.
"""

import argparse
import time

import numpy as np

import frenetshift as fs


def reference_path(n_vertices: int = 200) -> np.ndarray:
    """An S-bend, 1 m vertex spacing: curved, never vertical (the reference
    would give NaN on a vertical segment)."""
    t = np.linspace(0.0, 1.0, n_vertices)
    x = 200.0 * t
    y = 20.0 * np.sin(2.0 * np.pi * t)
    return np.stack([x, y], axis=1)


def trajectories(path: np.ndarray, total: int, length: int, rng) -> np.ndarray:
    """`total` points as trajectories of `length` consecutive points near the path."""
    out = []
    n = total // length
    for _ in range(n):
        start = rng.uniform(5.0, 120.0)
        xs = start + np.arange(length) * rng.uniform(0.5, 1.5)
        ys = np.interp(xs, path[:, 0], path[:, 1]) + rng.uniform(-4.0, 4.0)
        out.append(np.stack([xs, ys], axis=1))
    return np.concatenate(out)


def dense_winding() -> np.ndarray:
    """The hard path of `frenetshift bench frenet`: 400 vertices 0.15 m apart,
    winding (radii down to ~1.3 m), with a 12 m vertical stretch."""
    s = (np.arange(1, 400) - 0.5) * 0.15
    wave = lambda u: np.sin(2.0 * np.pi * u / 8.0)
    h = np.where(s < 24.0, wave(s), np.where(s < 36.0, np.pi / 2.0, wave(s - 36.0)))
    steps = 0.15 * np.stack([np.cos(h), np.sin(h)], axis=1)
    return np.concatenate([[[4000.0, -2500.0]], [4000.0, -2500.0] + np.cumsum(steps, axis=0)])


def along(path, n: int, offset: float, rng) -> np.ndarray:
    """`n` 50-point trajectories at a constant ±offset along `path`."""
    length = path.length
    start = rng.uniform(0.0, 0.7 * length, n)
    speed = rng.uniform(2.0, 15.0, n)
    d = np.where(rng.uniform(size=n) < 0.5, -offset, offset)
    s = (start[:, None] + speed[:, None] * 0.1 * np.arange(50)).ravel()
    return path.to_cartesian(s, np.repeat(d, 50))


def scattered(path, vertices: np.ndarray, n: int, rng) -> np.ndarray:
    """Half a grid over the path's box grown by 10 m, half points within ±3 m of it, shuffled."""
    lo, hi = vertices.min(0) - 10.0, vertices.max(0) + 10.0
    side = int(np.ceil(np.sqrt(n // 2)))
    gx, gy = np.meshgrid((np.arange(side) + 0.5) / side, (np.arange(side) + 0.5) / side)
    grid = lo + np.stack([gx.ravel(), gy.ravel()], axis=1)[: n // 2] * (hi - lo)
    near = path.to_cartesian(rng.uniform(0.0, path.length, n - len(grid)), rng.uniform(-3.0, 3.0, n - len(grid)))
    pts = np.concatenate([grid, near])
    return pts[rng.permutation(len(pts))]


def numpy_reference(path: np.ndarray, points: np.ndarray):
    """The paper's algorithm, per point, numpy over the vertices."""
    seg = np.diff(path, axis=0)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    s_out = np.empty(len(points))
    d_out = np.empty(len(points))
    for k, p in enumerate(points):
        i = int(np.argmin(np.hypot(path[:, 0] - p[0], path[:, 1] - p[1])))
        i = min(i, len(path) - 2)
        (x0, y0), (x1, y1) = path[i], path[i + 1]
        slope = (y1 - y0) / (x1 - x0)  # NaN/inf on a vertical segment
        # Foot of the perpendicular on the line y = y0 + slope (x - x0).
        xf = (p[0] + slope * (p[1] - y0) + slope * slope * x0) / (1.0 + slope * slope)
        yf = y0 + slope * (xf - x0)
        s_out[k] = cum[i] + np.hypot(xf - x0, yf - y0) * np.sign(xf - x0) * np.sign(x1 - x0)
        cross = (x1 - x0) * (p[1] - y0) - (y1 - y0) * (p[0] - x0)
        d_out[k] = np.sign(cross) * np.hypot(p[0] - xf, p[1] - yf)
    return s_out, d_out


def best_of(f, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=1_000_000)
    parser.add_argument("--reference-points", type=int, default=20_000,
                        help="points timed for the (slow) numpy reference")
    args = parser.parse_args()
    rng = np.random.default_rng(1)
    vertices = reference_path()
    path = fs.ReferencePath(vertices)
    points = trajectories(vertices, args.points, 50, rng)

    t_fwd = best_of(lambda: path.to_frenet(points), 5)
    s, d, status = path.to_frenet(points)
    t_inv = best_of(lambda: path.to_cartesian(s, d), 5)
    back = path.to_cartesian(s, d)
    interior = status == 0
    err = np.hypot(*(back[interior] - points[interior]).T)

    few = points[: args.reference_points]
    t_ref = best_of(lambda: numpy_reference(vertices, few), 1)
    s_ref, d_ref = numpy_reference(vertices, few)
    agree = np.abs(s_ref - s[: len(few)])[interior[: len(few)]]

    traj = points[:50]
    calls = 20_000
    t0 = time.perf_counter()
    for _ in range(calls):
        path.to_frenet(traj)
    per_call = (time.perf_counter() - t0) / calls

    fwd_rate = len(points) / t_fwd
    ref_rate = len(few) / t_ref
    print(f"points: {len(points):,} ({len(points) // 50:,} trajectories of 50) on a {len(vertices)}-vertex S-bend")
    print(f"frenetshift forward: {fwd_rate / 1e6:.1f} M points/s ({t_fwd * 1e3:.1f} ms per call)")
    print(f"frenetshift inverse: {len(points) / t_inv / 1e6:.1f} M points/s")
    print(f"numpy reference (the paper's algorithm): {ref_rate / 1e6:.3f} M points/s on {len(few):,} points")
    print(f"speed-up: {fwd_rate / ref_rate:.0f}x")
    print(f"round trip (interior points): mean {err.mean():.2e} m, max {err.max():.2e} m")
    print(f"|s - s_reference| on interior points: median {np.median(agree):.2e} m")
    print(f"one 50-point trajectory per call: {per_call * 1e6:.1f} us per call")
    print(f"NaN in outputs: {int(np.isnan(s).sum() + np.isnan(d).sum() + np.isnan(back).sum())}")
    # The hard cases (as `frenetshift bench frenet`; to_frenet uses every core on long inputs).
    winding_vertices = dense_winding()
    winding = fs.ReferencePath(winding_vertices)
    bend = path
    for name, p, pts in (
        ("trajectories 1 m off the dense winding path", winding, along(winding, args.points // 50, 1.0, rng)),
        ("trajectories 4 m off the S-bend", bend, along(bend, args.points // 50, 4.0, rng)),
        ("scattered points, dense winding path", winding, scattered(winding, winding_vertices, args.points, rng)),
        ("scattered points, S-bend", bend, scattered(bend, vertices, args.points, rng)),
    ):
        t = best_of(lambda: p.to_frenet(pts), 3)
        print(f"{name}: {len(pts) / t / 1e6:.1f} M points/s")


if __name__ == "__main__":
    main()
