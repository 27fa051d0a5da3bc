"""Small shape modes of the sphere against their closed form (docs/linear_modes.md).

The unit sphere with one zonal harmonic, r = 1 + A P_l(cos theta) ([surface] kind =
"harmonic-sphere"), released at rest, oscillates or creeps back to the sphere as the
damped oscillator

    M u'' + C u' + K u = 0,   M = 1 + 4/(l(l+1)),   C = (4/Re)(l-1)(l+2)/(l(l+1)),
                              K = (1/Be)(l-1) l (l+1)(l+2)

(fluidsurf.solver.exact.SphereMode). The mode amplitude u(t) is measured at every output
step as the P_l coefficient of the radius |x| over the vertices (a least-squares fit of
|x| by P_0 .. P_8 of the vertex's polar angle, weighted by solid angle), and fitted by
u = c + a f1 + b f2, with f1, f2 the oscillator's solutions for a free damping and
stiffness (under- or overdamped: `fit_mode`). Compared: the period and the decay rate,
or the two real rates where the formula says the mode is overdamped (l = 2 at Re = 0.1,
and l = 3 at Re = 0.1, Be = 2); there u and V_l, the P_l coefficient of V, are fitted
together (u carries the fast exponential only weakly).

Every case (l = 2, 3; Re = 0.1, 1, 10; Be = 0.25, 2) runs three times: at amplitude A
and tau, at A/2 (linearity: the change is the nonlinear part) and at tau/2 (the scheme
is first order in tau: 2 q(tau/2) - q(tau) is the extrapolation to tau -> 0). tau is
1/50 of the fastest time scale 1/|s| of the formula's roots s, at most 5e-3; t_end is
min(3 periods, max(4 / decay rate, 1.5 periods)), or 3 / the slow rate if overdamped.
Output: a run folder per run (measures.csv, scene.toml, provenance.json, the first and
last frame, mode.csv with t, u, V_l), linear_modes.md / .csv (the table) and
linear_modes.png (u(t) / A against the formula for every case).

--convergence runs one case (--cases, default 2:1:2) on every h of --h-levels and every
tau of --taus (the same t_end) and tabulates the period and rate errors against h and
tau, with the tau -> 0 extrapolation of consecutive halvings.

    .venv/bin/python demos/linear_modes.py [--quick] [--out DIR] [--overwrite]
        [--plot-only] [--h H] [--amplitude A] [--cases L:RE:BE ...] [--preset P]
        [--set section.key=value ...]
    .venv/bin/python demos/linear_modes.py --convergence [--cases 2:1:2]
        [--h-levels 0.1 0.07 0.05] [--taus 5e-3 2.5e-3 1.25e-3] [--t-end T] [--out DIR]

Runtime, one process on the development machine (2 cores shared with other jobs),
measured 2026-12-18: --quick (h = 0.2, the runs at A and A/2, 1/20 of the time scale)
1.8 min; the full sweep (h = 0.07, 36 runs, 63,000 steps) 39 min; --convergence with
the defaults (9 runs, 21,000 steps) 24 min.
"""

from __future__ import annotations

import argparse
import csv
import math
import pathlib
import sys
import time

import numpy as np
from numpy.polynomial import legendre

from fluidsurf.solver.exact import SphereMode
from fluidsurf.solver.mesh.surface_report import gather_vertex_data

HERE = pathlib.Path(__file__).resolve().parent
SCENE = HERE / "linear_modes.toml"
FIGURE = "linear_modes.png"
#: The cases of the sweep: (l, Re, Be).
CASES = tuple((degree, Re, Be) for degree in (2, 3) for Re in (0.1, 1.0, 10.0)
              for Be in (0.25, 2.0))
AMPLITUDE = 0.01
FULL_H, QUICK_H = 0.07, 0.2
#: tau = 1 / (STEPS_PER_TIME_SCALE |s|_max), at most TAU_MAX.
STEPS_PER_TIME_SCALE, QUICK_STEPS_PER_TIME_SCALE = 50, 20
TAU_MAX = 5e-3
#: The most measures rows (and mode samples) a run writes: `every` is chosen to fit.
SAMPLES = 1000
#: The zonal degrees the radius is fitted with (0 .. ZONAL_DEGREE): the mode's own and
#: those the mesh and the second-order terms put next to it.
ZONAL_DEGREE = 8


# -- the mode amplitude ---------------------------------------------------------------


def solid_angle_weights(x: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Each vertex's third of the solid angles of its triangles seen from the origin (they
    sum to 4 pi on a closed surface star-shaped about the origin)."""
    u = x / np.linalg.norm(x, axis=1)[:, None]
    a, b, c = (u[cells[:, k]] for k in range(3))
    triple = np.abs(np.einsum("ij,ij->i", a, np.cross(b, c)))
    denominator = (1 + np.einsum("ij,ij->i", a, b) + np.einsum("ij,ij->i", b, c)
                   + np.einsum("ij,ij->i", c, a))
    omega = 2 * np.arctan2(triple, denominator)
    return np.bincount(cells.ravel(), np.repeat(omega / 3, 3), minlength=len(x))


def zonal_coefficients(x: np.ndarray, cells: np.ndarray, values: np.ndarray,
                       degree: int = ZONAL_DEGREE) -> np.ndarray:
    """The coefficients c_k of sum_k c_k P_k(cos theta), k = 0 .. degree, nearest to the
    vertex values in the solid-angle-weighted least-squares sense (theta the polar angle
    of the vertex's direction from the origin)."""
    z = x[:, 2] / np.linalg.norm(x, axis=1)
    root_w = np.sqrt(solid_angle_weights(x, cells))
    basis = legendre.legvander(z, degree)
    coefficients, *_ = np.linalg.lstsq(basis * root_w[:, None], values * root_w, rcond=None)
    return coefficients


class ModeSeries:
    """run_scene's on_output callback: t, the P_l coefficient u of the radius |x| (the mode
    amplitude) and that of the normal velocity V at every output step, on rank 0."""

    def __init__(self, degree: int):
        self.degree = degree
        self.rows: list[tuple[float, float, float]] = []

    def record(self, simulation, row) -> None:
        n = simulation.geometry.n_local
        gathered = gather_vertex_data(simulation.surface, {"V": simulation.V.x.array[:n]})
        if gathered is None:
            return
        x, cells, fields = gathered
        radius = zonal_coefficients(x, cells, np.linalg.norm(x, axis=1))[self.degree]
        velocity = zonal_coefficients(x, cells, fields["V"])[self.degree]
        self.rows.append((simulation.t, radius, velocity))

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        data = np.array(self.rows, dtype=np.float64).reshape(-1, 3)
        return data[:, 0], data[:, 1], data[:, 2]


# -- the fit --------------------------------------------------------------------------


def _prony_roots(t: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The two exponents s of u ~ c + a e^(s1 t) + b e^(s2 t) from the linear recurrence
    u_(n+2) = p u_(n+1) + q u_n + r on the uniformly spaced samples (Prony)."""
    dt = t[1] - t[0]
    irregular = np.flatnonzero(np.abs(np.diff(t) - dt) > 1e-6 * dt)
    end = len(t) if not len(irregular) else irregular[0] + 1
    u = u[:end]
    matrix = np.column_stack([u[1:-1], u[:-2], np.ones(len(u) - 2)])
    (p, q, _), *_ = np.linalg.lstsq(matrix, u[2:], rcond=None)
    z = np.roots([1.0, -p, -q]).astype(complex)
    return np.log(z) / dt


def mode_basis(t: np.ndarray, gamma: float, q: float) -> np.ndarray:
    """Columns 1, f1, f2 with f1, f2 the solutions of u'' + 2 gamma u' + (gamma^2 + q) u = 0
    with (f1, f1') = (1, -gamma), (f2, f2') = (0, 1) at t = 0: e^(-gamma t) cos(w t) and
    e^(-gamma t) sin(w t) / w for q = w^2 > 0, their cosh and sinh for q < 0 (two real
    rates gamma -+ w), continuous through critical damping (q = 0: 1 and t, times
    e^(-gamma t))."""
    w = math.sqrt(abs(q))
    if w * max(float(t[-1]), 1e-300) < 1e-8:
        first, second = np.exp(-gamma * t), t * np.exp(-gamma * t)
    elif q > 0:
        first = np.exp(-gamma * t) * np.cos(w * t)
        second = np.exp(-gamma * t) * np.sin(w * t) / w
    else:
        slow, fast = np.exp((w - gamma) * t), np.exp(-(w + gamma) * t)
        first, second = 0.5 * (slow + fast), 0.5 * (slow - fast) / w
    return np.column_stack([np.ones_like(t), first, second])


def _linear_part(columns: np.ndarray, u: np.ndarray):
    coefficients, *_ = np.linalg.lstsq(columns, u, rcond=None)
    return coefficients, columns @ coefficients - u


def _misfit(t, gamma, q, series):
    """The misfits of every series (each its own c, a, b), each over its largest |value|."""
    basis = mode_basis(t, gamma, q)
    return np.concatenate([_linear_part(basis, y)[1] / np.max(np.abs(y)) for y in series])


def fit_mode(t: np.ndarray, u: np.ndarray, velocity: np.ndarray | None = None) -> dict:
    """Fit u(t) = c + a f1(t) + b f2(t) (`mode_basis`: a damped oscillator's solutions,
    under- or overdamped) by least squares in (gamma, q), the linear coefficients c, a, b
    eliminated, starting from Prony's estimate. With `velocity` (V_l, the P_l coefficient
    of V, = u' to first order) both series are fitted with one (gamma, q), each with its
    own c, a, b and scaled by its largest |value|: released at rest, an overdamped u
    carries the fast exponential only with the weight slow / (fast - slow), V_l with the
    slow one's.

    Returns {"damping": 2 gamma (the fitted C/M), "stiffness": gamma^2 + q (K/M),
    "decay_rate": gamma, "overdamped": q < 0, "period": 2 pi / sqrt(q) or None, "rates":
    (gamma - sqrt(-q), gamma + sqrt(-q)) or None, "offset": c of u, "residual": the rms
    misfit of u over max |u - c|}.
    """
    from scipy.optimize import least_squares

    t, u = np.asarray(t, dtype=np.float64), np.asarray(u, dtype=np.float64)
    series = [u] if velocity is None else [u, np.asarray(velocity, dtype=np.float64)]
    s = _prony_roots(t, u)
    gamma = max(float(-np.mean(s.real)), 1e-3)
    q = float(np.real(s[0] * s[1])) - gamma**2
    scale = np.array([gamma, max(abs(q), gamma**2, 1e-2)])
    fit = least_squares(lambda p: _misfit(t, *(p * scale), series),
                        [1.0, q / scale[1]], x_scale="jac", xtol=1e-15, ftol=1e-15,
                        gtol=1e-15)
    gamma, q = fit.x * scale
    coefficients, misfit = _linear_part(mode_basis(t, gamma, q), u)
    w = math.sqrt(abs(q))
    offset = float(coefficients[0])
    return {"damping": float(2 * gamma), "stiffness": float(gamma**2 + q),
            "decay_rate": float(gamma), "overdamped": bool(q < 0),
            "period": float(2 * np.pi / w) if q > 0 else None,
            "rates": (float(gamma - w), float(gamma + w)) if q < 0 else None,
            "offset": offset,
            "residual": float(np.sqrt(np.mean(misfit**2)) / np.max(np.abs(u - offset)))}


def quantities(mode: SphereMode, fit: dict | None = None) -> dict[str, float | None]:
    """What is compared: {"period", "decay rate"}, or {"slow rate", "fast rate"} where the
    formula says the mode is overdamped; of the formula, or of a fit (None where the fit
    came out in the other regime)."""
    if mode.overdamped:
        rates = mode.rates if fit is None else fit["rates"]
        return dict(zip(("slow rate", "fast rate"), rates or (None, None)))
    if fit is None:
        return {"period": mode.period, "decay rate": mode.decay_rate}
    return {"period": fit["period"], "decay rate": None if fit["overdamped"]
            else fit["decay_rate"]}


# -- runs -----------------------------------------------------------------------------


def time_scales(mode: SphereMode, steps_per_time_scale: int = STEPS_PER_TIME_SCALE
                ) -> tuple[float, float]:
    """(tau, t_end) for a mode, from the formula's time scales (docstring)."""
    fastest = max(abs(s) for s in mode.roots)
    tau = min(TAU_MAX, 1.0 / (steps_per_time_scale * fastest))
    if mode.overdamped:
        t_end = 3.0 / mode.rates[0]
    else:
        t_end = min(3 * mode.period, max(4 / mode.decay_rate, 1.5 * mode.period))
    return float(f"{tau:.3g}"), float(f"{t_end:.3g}")


def mode_scene(degree: int, Re: float, Be: float, h: float, amplitude: float, tau: float,
               t_end: float, preset: str = "converged", overrides=()):
    """The scene of one run: demos/linear_modes.toml with the case, and output for the
    fit (a row every few steps, the first and last frame, no state, no plots)."""
    from fluidsurf.solver.scene.scene import Time, load_scene, step_count

    every = max(1, math.ceil(step_count(Time(tau=tau, t_end=t_end)) / SAMPLES))
    return load_scene(str(SCENE), [
        f"surface.h={h}", f"surface.l={degree}", f"surface.amplitude={amplitude}",
        f"model.Re={Re}", f"model.Be={Be}", f'numerics.preset="{preset}"',
        f"time.tau={tau}", f"time.t_end={t_end}", f"output.every={every}",
        "output.pvd_every=1000000000", "output.plots=false", "output.checkpoint=false",
        *overrides])


def run_mode(scene, out: pathlib.Path, comm=None, overwrite: bool = False) -> dict:
    """Run a harmonic-sphere scene into out, record the mode, write out/mode.csv; returns
    read_mode(out) on rank 0 (None elsewhere)."""
    from mpi4py import MPI

    from fluidsurf.solver.stepping.run import run_scene

    comm = comm or MPI.COMM_WORLD
    series = ModeSeries(scene.surface.l)
    start = time.perf_counter()
    run_scene(scene, str(out), comm, progress=False, command=sys.argv,
              on_output=series.record, overwrite=overwrite)
    wall = time.perf_counter() - start
    if comm.rank != 0:
        return None
    t, u, velocity = series.arrays()
    with open(out / "mode.csv", "w", newline="") as file:
        file.write(f"# wall_s = {wall:.6g}\n")
        writer = csv.writer(file)
        writer.writerow(["t", "u", "V_l"])
        writer.writerows(zip(t.tolist(), u.tolist(), velocity.tolist()))
    return read_mode(out)


def read_mode(out: pathlib.Path) -> dict:
    """A run folder's mode.csv, scene and size: {"t", "u", "V_l", "wall_s", "vertices",
    "steps", "scene"}."""
    from fluidsurf.solver.errors import InputError
    from fluidsurf.solver.output.run_loader import load_run

    run = load_run(out)
    path = pathlib.Path(out) / "mode.csv"
    if not path.exists():
        raise InputError(f"{out}: no mode.csv (not a run of demos/linear_modes.py)")
    lines = path.read_text().splitlines()
    wall = float(lines[0].split("=")[1])
    data = np.loadtxt(lines[2:], delimiter=",", ndmin=2)
    return {"t": data[:, 0], "u": data[:, 1], "V_l": data[:, 2], "wall_s": wall,
            "vertices": run.provenance["mesh"]["vertices"],
            "steps": int(run.measures["step"][-1]), "scene": run.scene}


# -- tables and the figure ------------------------------------------------------------


def _case_name(degree, Re, Be) -> str:
    return f"l{degree}_Re{Re:g}_Be{Be:g}"


def _run_name(amplitude, tau, h=None) -> str:
    return (f"h{h:g}_" if h is not None else "") + f"A{amplitude:g}_tau{tau:g}"


def _percent(value, reference) -> float | None:
    return None if value is None or reference is None else 100 * (value / reference - 1)


def _extrapolate(coarse, fine):
    return None if coarse is None or fine is None else 2 * fine - coarse


def _text(value, digits=4) -> str:
    if value is None:
        return "-"
    if isinstance(value, str):
        return value
    if isinstance(value, (int, np.integer)):
        return str(value)
    return f"{value:.{digits}g}"


def _signed(value) -> str:
    return "-" if value is None else f"{value:+.2f} %"


def write_table(rows: list[dict], out: pathlib.Path, name: str, title: str) -> str:
    """rows (dicts of the same keys) as out/name.csv and a markdown table out/name.md;
    returns the markdown."""
    keys = list(rows[0])
    with open(out / f"{name}.csv", "w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=keys)
        writer.writeheader()
        writer.writerows(rows)
    lines = [f"{title}", "", "| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    lines += ["| " + " | ".join(row[k] if isinstance(row[k], str) else _text(row[k])
                                for k in keys) + " |" for row in rows]
    text = "\n".join(lines) + "\n"
    (out / f"{name}.md").write_text(text)
    return text


def sweep_rows(results: dict) -> list[dict]:
    """Two rows per case: the formula's quantity, the fits at (A, tau), (A, tau/2), the
    tau -> 0 extrapolation and its error, and the change at A/2."""
    rows = []
    for (l, Re, Be), runs in results.items():
        mode = SphereMode(l, Re, Be)
        exact = quantities(mode)
        base = quantities(mode, runs["base"]["fit"])
        half_amplitude = quantities(mode, runs["half_amplitude"]["fit"])
        fine = quantities(mode, runs["half_tau"]["fit"]) if "half_tau" in runs else {}
        for key, value in exact.items():
            extrapolated = _extrapolate(base[key], fine.get(key))
            linearity = _percent(half_amplitude[key], base[key])
            rows.append({
                "l": str(l), "Re": _text(Re), "Be": _text(Be),
                "regime": "overdamped" if mode.overdamped else "oscillation",
                "quantity": key, "formula": _text(value),
                "tau": _text(runs["base"]["tau"], 3),
                "fit": _text(base[key]), "error": _signed(_percent(base[key], value)),
                "fit tau/2": _text(fine.get(key)),
                "error tau/2": _signed(_percent(fine.get(key), value)),
                "tau -> 0": _text(extrapolated),
                "error tau -> 0": _signed(_percent(extrapolated, value)),
                "change at A/2": _signed(linearity)})
    return rows


def convergence_rows(results: dict, mode: SphereMode) -> list[dict]:
    """A row per (h, tau), then per h the tau -> 0 extrapolations of consecutive halvings."""
    exact = quantities(mode)
    rows = []

    def row(h, tau, vertices, steps, wall, values):
        entry = {"h": _text(h, 3), "tau": tau, "vertices": vertices, "steps": steps,
                 "wall_s": wall}
        for key, value in exact.items():
            entry[key] = _text(values.get(key))
            entry[f"{key} error"] = _signed(_percent(values.get(key), value))
        return entry

    for h in sorted({h for h, _ in results}, reverse=True):
        taus = sorted((tau for hh, tau in results if hh == h), reverse=True)
        values = {}
        for tau in taus:
            run = results[(h, tau)]
            values[tau] = quantities(mode, run["fit"])
            rows.append(row(h, _text(tau, 3), run["vertices"], run["steps"],
                            _text(run["wall_s"], 3), values[tau]))
        for coarse, fine in zip(taus, taus[1:]):
            if abs(coarse / fine - 2) < 1e-6:
                extrapolated = {k: _extrapolate(values[coarse][k], values[fine][k])
                                for k in exact}
                rows.append(row(h, f"{_text(coarse, 3)}, {_text(fine, 3)} -> 0", "", "", "",
                                extrapolated))
    return rows


def mode_figure(results: dict, title: str):
    """u(t) / A of every case (the run at A and the finest tau) against the formula's."""
    from fluidsurf.solver.output.plots import TIME_LABEL, grid_shape, new_figure, set_title

    columns, rows = grid_shape(len(results))
    figure, axes = new_figure(columns, rows, width=4.0, height=3.0)
    for axis in axes.ravel()[len(results):]:
        axis.set_visible(False)
    for axis, ((l, Re, Be), runs) in zip(axes.ravel(), results.items()):
        run = runs.get("half_tau", runs["base"])
        mode = SphereMode(l, Re, Be)
        t, u = run["t"], run["u"]
        amplitude = u[0]
        fine_t = np.linspace(0, t[-1], 600)
        axis.plot(fine_t, mode.solution(fine_t, 1.0), color="0.3", lw=2.0, alpha=0.6,
                  label="formula")
        axis.plot(t, u / amplitude, "--", color="C0", lw=1.2,
                  label=f"fluidsurf (tau = {run['tau']:.3g})")
        axis.axhline(0, color="0.8", lw=0.6)
        exact, fitted = quantities(mode), quantities(mode, run["fit"])
        text = ", ".join(f"{k} {_text(fitted[k], 3)} ({_text(v, 3)})" for k, v in exact.items())
        axis.set_title(f"l = {l}, Re = {Re:g}, Be = {Be:g}\n{text}", fontsize=8.5)
        axis.set_xlabel(TIME_LABEL)
        axis.set_ylabel("u(t) / u(0)  (P_l coefficient of |x|)")
        axis.legend(fontsize=7, loc="upper right")
    set_title(figure, title + "\npanel titles: the plotted run's fit (the formula)")
    return figure


# -- main -----------------------------------------------------------------------------


def parse_case(text: str) -> tuple[int, float, float]:
    try:
        l, Re, Be = text.split(":")
        return int(l), float(Re), float(Be)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected L:RE:BE, e.g. 2:1:2") from None


def build_parser() -> argparse.ArgumentParser:
    from fluidsurf.solver.logs import quiet_logging

    quiet_logging()
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true",
                        help=f"h = {QUICK_H}, 1/{QUICK_STEPS_PER_TIME_SCALE} of the time scale, "
                        "no tau/2 runs (CI)")
    parser.add_argument("--out", default=None, help="output folder (default "
                        "runs/linear_modes[_quick|_convergence])")
    parser.add_argument("--overwrite", action="store_true",
                        help="write into run folders that already hold runs (their earlier "
                        "files are removed first); without it such folders are refused before "
                        "any run")
    parser.add_argument("--plot-only", action="store_true",
                        help="no simulation: the table and figure from the runs in --out")
    parser.add_argument("--resume", action="store_true",
                        help="read the runs already complete in --out (mode.csv written, the "
                        "same scene) instead of running them again; run the others")
    parser.add_argument("--h", type=float, default=None,
                        help=f"edge length of the sweep (default {FULL_H}; --quick {QUICK_H})")
    parser.add_argument("--amplitude", type=float, default=AMPLITUDE,
                        help=f"initial amplitude A of the mode (default {AMPLITUDE})")
    parser.add_argument("--cases", nargs="+", type=parse_case, default=None, metavar="L:RE:BE",
                        help="the cases to run (default: the 12 of the sweep; --convergence: "
                        "2:1:2)")
    parser.add_argument("--preset", default="converged", choices=["converged", "paper"])
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="SECTION.KEY=VALUE",
                        help="override a scene value of every run (repeatable)")
    parser.add_argument("--convergence", action="store_true",
                        help="one case on every h of --h-levels and tau of --taus")
    parser.add_argument("--h-levels", nargs="+", type=float, default=[0.1, 0.07, 0.05])
    parser.add_argument("--taus", nargs="+", type=float, default=[5e-3, 2.5e-3, 1.25e-3])
    parser.add_argument("--t-end", type=float, default=None,
                        help="--convergence: t_end (default from the formula's time scales)")
    parser.add_argument("--dpi", type=int, default=110)
    return parser


#: What a resumed run's scene.toml must match: (section, key).
SAME_SCENE = tuple(("surface", k) for k in ("kind", "h", "l", "amplitude")) + tuple(
    ("model", k) for k in ("Re", "Be", "omega_t")) + (("numerics", "preset"),) + tuple(
    ("time", k) for k in ("tau", "t_end"))


def _complete(folder: pathlib.Path, scene) -> bool:
    """Whether folder holds a finished run of this scene (for --resume)."""
    import tomllib

    if not (folder / "mode.csv").exists() or not (folder / "scene.toml").exists():
        return False
    with open(folder / "scene.toml", "rb") as file:
        stored = tomllib.load(file)
    wanted = scene.as_dict()
    return all(stored.get(section, {}).get(key) == wanted[section].get(key)
               for section, key in SAME_SCENE)


def _prepare(args, plan: dict, comm):
    """Refuse (exit 2) before any run: folders that hold runs (unless --overwrite, or
    --resume for complete runs of the same scene); with --plot-only, missing runs."""
    from fluidsurf.solver.output.figures import check_run_folders

    folders = [folder for folder, scene in plan.values()
               if not (args.resume and _complete(folder, scene))]
    check_run_folders(args, folders, "linear_modes", comm)


def _result(folder, scene, args, comm):
    """Run (or with --plot-only or --resume read) one run folder; its mode and fit on
    rank 0."""
    if args.plot_only or (args.resume and _complete(folder, scene)):
        data = read_mode(folder) if comm.rank == 0 else None
    else:
        data = run_mode(scene, folder, comm, overwrite=args.overwrite)
        if comm.rank == 0:
            print(f"linear_modes: {folder}: {data['steps']} steps in {data['wall_s']:.1f} s",
                  flush=True)
    if data is not None:
        data["tau"] = scene.time.tau
        mode = SphereMode(scene.surface.l, scene.model.Re, scene.model.Be)
        data["fit"] = fit_mode(data["t"], data["u"], data["V_l"] if mode.overdamped else None)
    return data


def main() -> int:
    from mpi4py import MPI

    from fluidsurf.solver.output.figures import save

    args = build_parser().parse_args()
    comm = MPI.COMM_WORLD
    suffix = "_convergence" if args.convergence else "_quick" if args.quick else ""
    out = pathlib.Path(args.out or f"runs/linear_modes{suffix}")
    started = time.perf_counter()
    if args.convergence:
        cases = args.cases or [(2, 1.0, 2.0)]
        if len(cases) != 1:
            print("linear_modes: error: --convergence runs one case", file=sys.stderr)
            return 2
        mode = SphereMode(*cases[0])
        _, t_end = time_scales(mode)
        t_end = args.t_end or t_end
        plan = {(h, tau): (out / _case_name(*cases[0]) / _run_name(args.amplitude, tau, h),
                           mode_scene(*cases[0], h, args.amplitude, tau, t_end, args.preset,
                                      args.overrides))
                for h in args.h_levels for tau in args.taus}
        _prepare(args, plan, comm)
        results = {key: _result(folder, scene, args, comm) for key, (folder, scene) in plan.items()}
        if comm.rank == 0:
            l, Re, Be = cases[0]
            title = (f"l = {l}, Re = {Re:g}, Be = {Be:g}, A = {args.amplitude:g}, preset "
                     f"{args.preset}, t_end = {t_end:g}: fit against the formula "
                     + ", ".join(f"{k} {_text(v)}" for k, v in quantities(mode).items()))
            print(write_table(convergence_rows(results, mode), out, "convergence", title))
            print(f"linear_modes: {time.perf_counter() - started:.0f} s; output in {out}")
        return 0

    cases = args.cases or list(CASES)
    h = args.h or (QUICK_H if args.quick else FULL_H)
    per_scale = QUICK_STEPS_PER_TIME_SCALE if args.quick else STEPS_PER_TIME_SCALE
    plan = {}
    for case in cases:
        tau, t_end = time_scales(SphereMode(*case), per_scale)
        runs = {"base": (args.amplitude, tau), "half_amplitude": (args.amplitude / 2, tau)}
        if not args.quick:
            runs["half_tau"] = (args.amplitude, tau / 2)
        for key, (amplitude, step) in runs.items():
            plan[(case, key)] = (out / _case_name(*case) / _run_name(amplitude, step),
                                 mode_scene(*case, h, amplitude, step, t_end, args.preset,
                                            args.overrides))
    _prepare(args, plan, comm)
    results: dict = {}
    for (case, key), (folder, scene) in plan.items():
        results.setdefault(case, {})[key] = _result(folder, scene, args, comm)
    if comm.rank == 0:
        title = (f"Shape modes r = 1 + u(t) P_l(cos theta) of the unit sphere, u(0) = "
                 f"{args.amplitude:g}, at rest: fluidsurf (h = {h:g}, preset {args.preset}) "
                 "against M u'' + C u' + K u = 0")
        print(write_table(sweep_rows(results), out, "linear_modes", title))
        path = save(mode_figure(results, title), out / FIGURE, dpi=args.dpi)
        print(f"linear_modes: {time.perf_counter() - started:.0f} s; table "
              f"{out / 'linear_modes.md'}, figure {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
