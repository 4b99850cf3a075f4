"""The project's numerical paths against the alternatives, side by side in one process.

Where the project keeps its own code next to a maintained library, or replaced its own code
with one, this measures the choice, per call:

1. Joint angles to rotation features, one frame (the live path) and 2,000 frames: the
   project's all-bones Rodrigues product against one ``scipy.spatial.transform.Rotation``
   call per bone (the definition, ``euler_matrices``).
2. The primitive's RBF interpolant (``scipy.interpolate.RBFInterpolator``, linear kernel,
   degree 1, which the project uses) against the block linear system it replaced: fit and
   one evaluation, 24 instances of 32 frames x 20 channels, 3 parameters.
3. The Kalman filter: filterpy's predict and update every frame against the project's
   steady-state reuse of filterpy's converged gain (what ``JointKalman`` does), 62 channels.

    python bench/library_paths.py [--repeat 5] [--json]

Prints per-call microseconds (the median of ``--repeat`` timings) of the path the project uses
(``current``) and of the alternative and, last with ``--json``, one JSON object with ``rows``
and ``ratios`` (alternative over current; > 1: the project's path is faster).
"""

from __future__ import annotations

import timeit
from collections.abc import Callable

from bench import harness
from bench.common import single_thread

single_thread()

import numpy as np  # noqa: E402
from filterpy.kalman import KalmanFilter  # noqa: E402
from scipy.interpolate import RBFInterpolator  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from primitives.data.synthetic import ADONIS_CHANNELS  # noqa: E402
from primitives.represent.features import FeatureLayout  # noqa: E402
from service.filtering import JointKalman  # noqa: E402


def per_call_us(fn: Callable[[], object], number: int, repeat: int) -> float:
    """Median over ``repeat`` runs of the mean time of one call, microseconds."""
    fn()
    return float(np.median(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6)


def block_solve_rbf(params: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The hand-written fit that ``RBFInterpolator`` replaced: kernel and linear part in one solve."""
    n, d = params.shape
    k = np.sqrt(((params[:, None, :] - params[None, :, :]) ** 2).sum(axis=2))
    p = np.hstack([np.ones((n, 1)), params])
    system = np.block([[k, p], [p.T, np.zeros((d + 1, d + 1))]])
    rhs = np.vstack([values, np.zeros((d + 1, values.shape[1]))])
    solution = np.linalg.lstsq(system, rhs, rcond=None)[0]
    return params, solution[:n], solution[n:]


def features(repeat: int) -> list[dict[str, object]]:
    layout = FeatureLayout.from_channels(tuple(ADONIS_CHANNELS))
    rng = np.random.default_rng(0)
    rows = []
    for n_frames, number in ((1, 3000), (2000, 20)):
        x = rng.uniform(-180, 180, size=(n_frames, len(ADONIS_CHANNELS)))
        sequences = ["".join("xyz"[a] for a in bone.axes) for bone in layout.bones]

        def scipy_path(x: np.ndarray = x, sequences: list[str] = sequences) -> list[np.ndarray]:
            return [
                Rotation.from_euler(seq, x[:, list(bone.columns)], degrees=True).as_matrix()
                for seq, bone in zip(sequences, layout.bones, strict=True)
            ]

        def project_path(x: np.ndarray = x) -> np.ndarray:
            return layout.transform(x)

        rows.append(
            {
                "what": f"features, {n_frames} frame(s)",
                "current_us": per_call_us(project_path, number, repeat),
                "alternative_us": per_call_us(scipy_path, number, repeat),
                "alternative": "scipy Rotation per bone",
            }
        )
    return rows


def rbf(repeat: int) -> list[dict[str, object]]:
    rng = np.random.default_rng(1)
    params, values = rng.normal(size=(24, 3)), rng.normal(size=(24, 32 * 20 + 1))
    fitted = RBFInterpolator(params, values, kernel="linear", degree=1)
    centres, weights, poly = block_solve_rbf(params, values)
    q = rng.normal(size=3)

    def block_eval() -> np.ndarray:
        r = np.sqrt(((centres - q) ** 2).sum(axis=1))
        return r @ weights + np.r_[1.0, q] @ poly

    assert np.allclose(block_eval(), fitted(q[None])[0], atol=1e-8)
    return [
        {
            "what": "RBF fit",
            "current_us": per_call_us(lambda: RBFInterpolator(params, values, kernel="linear", degree=1), 100, repeat),
            "alternative_us": per_call_us(lambda: block_solve_rbf(params, values), 100, repeat),
            "alternative": "block least-squares solve (replaced)",
        },
        {
            "what": "RBF evaluation",
            "current_us": per_call_us(lambda: fitted(q[None]), 2000, repeat),
            "alternative_us": per_call_us(block_eval, 2000, repeat),
            "alternative": "block least-squares solve (replaced)",
        },
    ]


def kalman(repeat: int) -> list[dict[str, object]]:
    dt, n = 1 / 120, 62
    z = np.random.default_rng(2).normal(size=n)
    project = JointKalman(n, dt)
    for _ in range(200):  # past the steady state
        project.update(z)
    every = KalmanFilter(dim_x=2, dim_z=1)
    every.F, every.H = np.array([[1.0, dt], [0.0, 1.0]]), np.array([[1.0, 0.0]])
    every.R, every.Q = np.array([[0.25]]), 2000.0**2 * np.array([[dt**4 / 4, dt**3 / 2], [dt**3 / 2, dt**2]])
    state = np.zeros((2, n))

    def filterpy_every_frame() -> None:
        nonlocal state
        every.predict()
        every.update(np.zeros((1, 1)))
        state = every.F @ state
        state = state + every.K @ (z - state[0])[None, :]

    return [
        {
            "what": "Kalman update, 62 channels",
            "current_us": per_call_us(lambda: project.update(z), 5000, repeat),
            "alternative_us": per_call_us(filterpy_every_frame, 5000, repeat),
            "alternative": "filterpy predict+update every frame",
        }
    ]


def main() -> None:
    parser = harness.parser(__doc__, mocap=False)
    parser.add_argument("--repeat", type=int, default=5, help="timings per figure (the median is reported)")
    args = harness.parse(parser)
    rows = [*features(args.repeat), *rbf(args.repeat), *kalman(args.repeat)]
    for row in rows:
        print(
            f"{row['what']:<28} current {row['current_us']:>9.2f} us   {row['alternative']:<38} "
            f"{row['alternative_us']:>9.2f} us   ratio {float(row['alternative_us']) / float(row['current_us']):5.2f}x"  # type: ignore[arg-type]
        )
    ratios = {str(r["what"]): float(r["alternative_us"]) / float(r["current_us"]) for r in rows}  # type: ignore[arg-type]
    harness.finish(args, {"rows": rows, "ratios": ratios})


if __name__ == "__main__":
    main()
