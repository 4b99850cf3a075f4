"""Speed and memory of ST-Isomap against scikit-learn's Isomap, side by side in one process.

Data: real CMU exercise frames (all four trials), per-frame rotation features of the whole
body reduced to 40 dimensions by PCA, N points spaced evenly. One BLAS thread (as the service
runs). For each N: fit time and peak traced memory of the project (exact MDS, landmark MDS with
500 landmarks) and of scikit-learn (same k = 10, 5 components), and the time to project one new
point (median of 200 single-point calls) by each. Ratios are scikit-learn / project. The
project's rows also give the time of each stage of its last round's fit (``stages``:
neighbours, graph, joining, geodesics, mds, projector; empty for scikit-learn).

With ``--jobs`` (default: every core), the project's fits run a second time with
``n_jobs``: the neighbour search, Dijkstra and the MDS shared by that many threads
(scikit-learn's Isomap has no such option for Dijkstra; its ``n_jobs`` covers the neighbour
search only).

The project's Dijkstra is compiled by Numba. It is compiled, or loaded from Numba's on-disk
cache, once per process before anything is measured, as scikit-learn is imported before;
that time is printed and reported as ``compile_s``.

With ``--repeats R``, every fit of one N runs R times, the methods taking turns round by round
(so that a slow spell of the machine falls on all of them); ``fit_s`` is the fastest and
``first_fit_s`` the first round's.

    python bench/isomap_speed.py [--sizes 1000 5000 20000] [--jobs 2] [--repeats 3]
"""

from __future__ import annotations

import dataclasses
import sys
import time
import tracemalloc
from collections.abc import Callable
from functools import partial
from typing import Any

from bench import harness
from bench.common import cmu_dir, need, single_thread

single_thread()

import numpy as np  # noqa: E402

from primitives.data.io import read_motion  # noqa: E402
from primitives.isomap import STIsomap  # noqa: E402
from primitives.isomap.dijkstra import shortest_paths  # noqa: E402
from primitives.isomap.parallel import resolve_jobs  # noqa: E402
from primitives.represent.features import FeatureLayout  # noqa: E402
from primitives.represent.pca import fit_pca  # noqa: E402

K, COMPONENTS, LANDMARKS = 10, 5, 500


def cmu_points() -> np.ndarray:
    frames = []
    for path in sorted((need(cmu_dir()) / "amc").glob("*.amc")):
        m = read_motion(path)
        frames.append(FeatureLayout.from_channels(m.channels, None, m.euler).transform(m.values))
    x = np.vstack(frames)
    mean, comps = fit_pca(x, 40, 1.0)
    return (x - mean) @ comps


def measure(fn):
    tracemalloc.start()
    t0 = time.perf_counter()
    out = fn()
    seconds = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return out, seconds, peak / 2**20


def per_point(fn, queries: np.ndarray) -> float:
    fn(queries[:1])
    times = []
    for q in queries:
        t0 = time.perf_counter()
        fn(q[None, :])
        times.append(time.perf_counter() - t0)
    return 1000.0 * float(np.median(times))


def compile_dijkstra() -> float:
    """Seconds to compile the project's Dijkstra (or load it from Numba's cache) in this process."""
    import scipy.sparse as sp

    t0 = time.perf_counter()
    shortest_paths(sp.csr_matrix(np.array([[0.0, 1.0], [1.0, 0.0]])))
    return time.perf_counter() - t0


def fit_project(x: np.ndarray, n_landmarks: int | None, n_jobs: int | None) -> STIsomap:
    return STIsomap(n_components=COMPONENTS, n_neighbors=K, n_landmarks=n_landmarks, n_jobs=n_jobs).fit(x)


def fit_sklearn(x: np.ndarray) -> Any:
    from sklearn.manifold import Isomap

    return Isomap(n_components=COMPONENTS, n_neighbors=K).fit(x)


def run(
    sizes: list[int], sklearn_max: int = 5000, exact_max: int = 5000, jobs: int = 1, repeats: int = 1
) -> dict[str, object]:
    """Print the speed and scale table for ``sizes``; return its rows and the ratios at the largest N.

    With ``jobs`` > 1, the project's fits are also run with ``n_jobs=jobs`` (rows ``x{jobs}``;
    ratios ``fit_jobs``, ``memory_jobs``). Each fit runs ``repeats`` times, in turns; its time is
    the fastest (``first_fit_s`` the first).
    """
    import sklearn.manifold  # noqa: F401  (imported before any fit is measured)

    compile_s = compile_dijkstra()
    pool = cmu_points()
    rng = np.random.default_rng(0)
    print(f"data: {pool.shape[0]} CMU frames, {pool.shape[1]} PCA dims; k={K}, {COMPONENTS} components, 1 thread")
    print(f"Dijkstra compiled or loaded from cache in {compile_s:.2f} s (before any fit)")
    print(f"{'N':>6} {'method':<22} {'fit s':>8} {'peak MB':>9} {'project 1 ms':>13}")
    table: list[dict[str, object]] = []
    ratios: dict[str, float] = {}
    for n in sizes:
        if n > pool.shape[0]:
            # More points than frames: jittered copies (the pool is 14,727 frames).
            extra = pool[rng.integers(0, pool.shape[0], n - pool.shape[0])]
            x = np.vstack([pool, extra + rng.normal(scale=0.01, size=extra.shape)])
        else:
            x = pool[np.linspace(0, pool.shape[0] - 1, n).astype(int)]
        queries = pool[rng.integers(0, pool.shape[0], 200)] + rng.normal(scale=0.01, size=(200, x.shape[1]))
        fitters: dict[str, Callable[[], Any]] = {}
        for n_jobs in [None] + ([jobs] if jobs > 1 else []):
            tag = "" if n_jobs is None else f" x{jobs}"
            if n <= exact_max:
                fitters[f"project exact{tag}"] = partial(fit_project, x, None, n_jobs)
            fitters[f"project landmark {LANDMARKS}{tag}"] = partial(fit_project, x, LANDMARKS, n_jobs)
        if n <= sklearn_max:
            fitters["scikit-learn Isomap"] = partial(fit_sklearn, x)
        times: dict[str, list[float]] = {name: [] for name in fitters}
        peaks: dict[str, float] = dict.fromkeys(fitters, 0.0)
        rows = {}
        stages: dict[str, dict[str, float]] = {}
        for round_ in range(repeats):
            for name, fit in fitters.items():
                fitted, t, mb = measure(fit)
                times[name].append(t)
                peaks[name] = max(peaks[name], mb)
                if round_ == repeats - 1:
                    rows[name] = (min(times[name]), peaks[name], per_point(fitted.transform, queries))
                    stages[name] = dataclasses.asdict(fitted.fit_seconds_) if hasattr(fitted, "fit_seconds_") else {}
                del fitted
        for name, (t, mb, ms) in rows.items():
            print(f"{n:>6} {name:<22} {t:>8.2f} {mb:>9.0f} {ms:>13.3f}")
            if stages[name]:
                print(f"{'':>6} {'':<22} " + ", ".join(f"{k} {v:.1f} s" for k, v in stages[name].items()))
            table.append(
                {
                    "n": n,
                    "method": name,
                    "fit_s": t,
                    "first_fit_s": times[name][0],
                    "peak_mb": mb,
                    "project_ms": ms,
                    "stages": stages[name],
                }
            )
        if "scikit-learn Isomap" in rows and "project exact" in rows:
            sk_t, sk_mb, sk_ms = rows["scikit-learn Isomap"]
            ex_t, ex_mb, ex_ms = rows["project exact"]
            print(
                f"{n:>6} ratio sklearn/project  fit {sk_t / ex_t:.2f}x  memory {sk_mb / ex_mb:.2f}x  "
                f"projection {sk_ms / ex_ms:.1f}x"
            )
            ratios = {"n": n, "fit": sk_t / ex_t, "memory": sk_mb / ex_mb, "projection": sk_ms / ex_ms}
            if f"project exact x{jobs}" in rows:
                par_t, par_mb, _ = rows[f"project exact x{jobs}"]
                print(f"{n:>6} ratio sklearn/project x{jobs}  fit {sk_t / par_t:.2f}x  memory {sk_mb / par_mb:.2f}x")
                ratios.update({"jobs": jobs, "fit_jobs": sk_t / par_t, "memory_jobs": sk_mb / par_mb})
        sys.stdout.flush()
    return {"rows": table, "ratios": ratios, "compile_s": compile_s}


def main() -> None:
    parser = harness.parser(__doc__, mocap=True)
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 5000])
    parser.add_argument("--sklearn-max", type=int, default=5000, help="run scikit-learn up to this N")
    parser.add_argument("--exact-max", type=int, default=5000, help="run exact MDS up to this N")
    parser.add_argument(
        "--jobs", type=int, default=-1, help="also fit with n_jobs=JOBS threads (default -1: every core; 1: not)"
    )
    parser.add_argument("--repeats", type=int, default=1, help="fits per method and N, in turns; the fastest counts")
    args = harness.parse(parser)
    if args.repeats < 1:
        parser.error(f"--repeats must be at least 1, got {args.repeats}")
    report = run(args.sizes, args.sklearn_max, args.exact_max, resolve_jobs(args.jobs), args.repeats)
    harness.finish(args, report)


if __name__ == "__main__":
    main()
