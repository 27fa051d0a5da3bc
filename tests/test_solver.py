"""The coupled scheme: invariants, convergence and benchmarks on CI-sized meshes.

Every run here is a real dolfinx/PETSc solve on a gmsh surface. Sizes are chosen so
the whole file runs in a few minutes on two cores.
"""

import csv
import dataclasses
import json
import math

import numpy as np
import pytest
import ufl
from dolfinx import fem
from mpi4py import MPI

from conftest import FLUIDSURF, mpirun_command, observed_orders, run_command
from fluidsurf.forms.common import Choices
from fluidsurf.forms.tangential_velocity import viscous_form
from fluidsurf.solver.errors import SimulationFailure
from fluidsurf.solver.scene.scene import scene_from_dict
from fluidsurf.solver.stepping.run import run_scene
from fluidsurf.solver.stepping.simulation import Simulation


def converged_choices(**overrides) -> Choices:
    """The forms' Choices of the default scene (the converged preset), with overrides."""
    numerics = scene_from_dict({}).resolved_numerics()
    keys = {field.name for field in dataclasses.fields(Choices)} - {"flow"}
    return Choices(**{**{key: getattr(numerics, key) for key in keys}, "flow": "navier-stokes",
                      **overrides})


def simulate(scene_data: dict, t_end: float, every: int = 1):
    """Run a scene in memory (serial) and return its measure rows as arrays."""
    scene_data = {**scene_data, "time": {**scene_data.get("time", {}), "t_end": t_end}}
    scene = scene_from_dict(scene_data)
    simulation = Simulation(scene, MPI.COMM_SELF)
    rows = [simulation.measures()]
    steps = int(round(t_end / scene.time.tau))
    for _ in range(steps):
        simulation.step()
        if simulation.step_index % every == 0:
            rows.append(simulation.measures())
    return {key: np.array([row[key] for row in rows]) for key in rows[0]}


def killing_scene(h, tau, **numerics):
    return {"surface": {"kind": "sphere", "h": h}, "initial": {"velocity": "killing"},
            "time": {"tau": tau}, "numerics": numerics}


def perturbed_scene(h, tau, **numerics):
    return {"surface": {"kind": "perturbed-sphere", "h": h, "r0": 0.4},
            "time": {"tau": tau}, "numerics": numerics}


# -- the viscous operator and Killing fields ------------------------------------------


def killing_dissipation(h: float, viscous: str) -> float:
    """a_visc(v, v) - (K v, v) for the Killing field v = (-z, 0, x) on the unit sphere."""
    simulation = Simulation(scene_from_dict(killing_scene(h, 0.01)), MPI.COMM_SELF)
    dx = ufl.Measure("dx", domain=simulation.mesh, metadata={"quadrature_degree": 4})
    v = simulation.v
    form = (viscous_form(v, v, ufl.Identity(3) - ufl.outer(simulation.normal, simulation.normal),
                         converged_choices(viscous=viscous))
            - simulation.gauss_curvature * ufl.dot(v, v)) * dx
    return fem.assemble_scalar(fem.form(form))


def covariant_gradient(vector, projection):
    """P (grad w) P, the covariant gradient of a tangential field in Cartesian form: the
    literal reading that viscous_form regroups."""
    return ufl.dot(projection, ufl.dot(ufl.grad(vector), projection))


def test_the_covariant_viscous_form_is_the_literal_one_regrouped():
    """viscous_form writes (P grad v P, P grad alpha P) as (grad v Q, Q grad alpha),
    Q = P P, for a cheaper kernel: the assembled matrices agree to round-off on a
    perturbed sphere after a step (P not idempotent between the vertices)."""
    from dolfinx.fem.petsc import assemble_matrix

    simulation = Simulation(scene_from_dict(perturbed_scene(0.15, 0.005)), MPI.COMM_SELF)
    simulation.step()
    space = simulation.vector_space
    v, alpha = ufl.TrialFunction(space), ufl.TestFunction(space)
    P = ufl.Identity(3) - ufl.outer(simulation.normal, simulation.normal)
    dx = ufl.Measure("dx", domain=simulation.mesh, metadata={"quadrature_degree": 4})
    values = []
    for form in (ufl.inner(covariant_gradient(v, P), covariant_gradient(alpha, P)),
                 viscous_form(v, alpha, P, converged_choices(viscous="covariant"))):
        matrix = assemble_matrix(fem.form(form * dx))
        matrix.assemble()
        values.append(matrix.getValuesCSR()[2])
    literal, regrouped = values
    assert np.abs(regrouped - literal).max() <= 1e-13 * np.abs(literal).max()
    # Not the projection-free reading: the regrouping keeps P's effect.
    cartesian = assemble_matrix(fem.form(
        viscous_form(v, alpha, P, converged_choices(viscous="cartesian")) * dx))
    cartesian.assemble()
    assert np.abs(cartesian.getValuesCSR()[2] - literal).max() > 1e-3 * np.abs(literal).max()


@pytest.mark.slow
def test_killing_field_is_free_of_viscous_dissipation_under_the_covariant_operator():
    sizes = [0.2, 0.1, 0.05]
    covariant = [abs(killing_dissipation(h, "covariant")) for h in sizes]
    cartesian = [killing_dissipation(h, "cartesian") for h in sizes]
    print("covariant", covariant, "cartesian", cartesian)
    assert np.all(observed_orders(sizes, covariant) > 1.5)
    # The literal component reading adds (B v, B v) = int |v|^2 = 8 pi / 3 on the unit sphere.
    assert cartesian[-1] == pytest.approx(8 * math.pi / 3, rel=0.02)


def fixed_sphere_killing_loss(h, viscous):
    scene = killing_scene(h, 0.01, viscous=viscous)
    scene["model"] = {"surface": "fixed"}
    rows = simulate(scene, t_end=1.0, every=10)
    return 1 - rows["E_T"][-1] / rows["E_T"][0], 1 - rows["L_y"][-1] / rows["L_y"][0]


def test_killing_field_is_kept_on_a_fixed_sphere():
    """Frozen geometry, V = 0: under the covariant default the Killing field loses energy
    and angular momentum only by discretisation error, which falls like h^2."""
    coarse, fine = fixed_sphere_killing_loss(0.2, "covariant"), fixed_sphere_killing_loss(
        0.1, "covariant")
    print("energy / momentum loss over t = 1: h = 0.2", coarse, "h = 0.1", fine)
    assert 0 <= fine[0] < 0.02 and abs(fine[1]) < 0.02
    assert coarse[0] / fine[0] > 3.0


def test_cartesian_reading_damps_a_killing_field():
    """The literal component reading: dE_T/dt = -(1/Re) int |B v|^2 = -(2/Re) E_T on the
    unit sphere (B = -P), so E_T(1) / E_T(0) = exp(-2)."""
    energy_loss, _ = fixed_sphere_killing_loss(0.1, "cartesian")
    assert 1 - energy_loss == pytest.approx(math.exp(-2.0), rel=0.05)


# -- the perturbed sphere under the converged preset ----------------------------------


@pytest.mark.slow
def test_converged_preset_agrees_between_tau_and_half_tau_through_the_first_peak():
    h, tau = 0.15, 4.9e-3  # the paper's tau
    t_end = 80 * tau
    coarse = simulate(perturbed_scene(h, tau), t_end, every=1)
    fine = simulate(perturbed_scene(h, tau / 2), t_end, every=2)
    # Measured at h = 0.15: 5.1 % (E_N) and 3.0 % (E_T) of the peak; the scheme is first
    # order in tau and the stiff start keeps tau = 4.9e-3 pre-asymptotic for E_N
    # (tau/2 against tau/4: 4.3 %), which docs/results.md reports.
    for key, bound in (("E_N", 0.06), ("E_T", 0.04)):
        scale = np.max(fine[key])
        difference = np.max(np.abs(coarse[key] - fine[key])) / scale
        print(key, "peak", scale, "at t =", fine["t"][np.argmax(fine[key])],
              "max relative difference", difference)
        assert difference < bound
    # The first peak of E_N lies inside the window.
    assert np.argmax(fine["E_N"]) < len(fine["E_N"]) - 1


@pytest.mark.slow
def test_converged_preset_relaxes_the_perturbed_sphere():
    rows = simulate(perturbed_scene(0.15, 0.01), t_end=3.5, every=10)
    print("sigma_S", rows["sigma_S"][[0, -1]], "area drift",
          np.max(np.abs(rows["area"] / rows["area"][0] - 1)), "drift",
          rows["normal_drift_deg"].max())
    assert rows["sigma_S"][-1] < 0.05 * rows["sigma_S"][0]
    assert np.max(np.abs(rows["area"] / rows["area"][0] - 1)) < 0.01
    assert rows["normal_drift_deg"].max() < 10.0


# -- the Killing benchmark -----------------------------------------------------------


@pytest.mark.slow
def test_killing_benchmark_flattens_and_keeps_angular_momentum():
    """The rotation about y flattens the sphere (x and z extents grow first); |L| is kept
    up to discretisation error, which falls with refinement (h^2/tau fixed)."""
    drifts = []
    for h in (0.2, 0.14, 0.1):
        tau = 0.447 * h**2 / 2
        rows = simulate(killing_scene(h, tau), t_end=1.0, every=1)
        first = np.argmax(np.abs(rows["extent_x"] - rows["extent_x"][0]) > 1e-3)
        assert rows["extent_x"][first] > rows["extent_x"][0]
        assert rows["extent_z"][first] > rows["extent_z"][0]
        assert rows["extent_y"][first] < rows["extent_y"][0]
        momentum = np.sqrt(rows["L_x"] ** 2 + rows["L_y"] ** 2 + rows["L_z"] ** 2)
        drifts.append(np.max(np.abs(momentum / momentum[0] - 1)))
    print("angular momentum drifts", drifts)
    assert drifts[0] > drifts[1] > drifts[2]


# -- failures keep the output ---------------------------------------------------------


def test_a_failed_solve_names_step_and_time_and_keeps_the_output(tmp_path):
    scene = scene_from_dict({
        **perturbed_scene(0.2, 0.01),
        "time": {"tau": 0.01, "t_end": 0.1},
        "output": {"every": 1, "plots": False},
        "solver": {"method": "petsc", "petsc_options": {
            "ksp_type": "cg", "pc_type": "none", "ksp_max_it": 1, "ksp_rtol": 1e-12}},
    })
    with pytest.raises(SimulationFailure, match=r"step 1 \(t = 0\.01\).*did not converge"):
        run_scene(scene, str(tmp_path), MPI.COMM_SELF, progress=False)
    provenance = json.loads((tmp_path / "provenance.json").read_text())
    assert provenance["status"] == "failed" and "step 1" in provenance["error"]
    with open(tmp_path / "measures.csv") as file:
        rows = list(csv.DictReader(file))
    assert len(rows) == 1 and float(rows[0]["t"]) == 0.0
    state = np.load(tmp_path / "state.npz")
    assert float(state["t"]) == 0.0 and np.all(np.isfinite(state["x"]))


@pytest.mark.slow
def test_run_folder_holds_what_a_researcher_needs(tmp_path):
    scene = tmp_path / "scene.toml"
    scene.write_text('[surface]\nkind = "perturbed-sphere"\nh = 0.2\n[time]\ntau = 0.01\n'
                     't_end = 0.05\n[output]\nevery = 1\n')
    out = tmp_path / "run"
    result = run_command([FLUIDSURF, "run", str(scene), "--out", str(out)], timeout=300)
    assert result.returncode == 0, result.stderr
    assert "ms/step" in result.stdout and "ETA" in result.stdout
    for name in ("measures.csv", "surface.pvd", "scene.toml", "provenance.json", "state.npz",
                 "energies.png", "shape.png"):
        assert (out / name).exists(), name
    header = (out / "measures.csv").read_text().splitlines()[0].split(",")
    assert header[:17] == ["step", "t", "E_T", "E_N", "sigma_S", "div_error", "area", "volume",
                           "extent_x", "extent_y", "extent_z", "L_x", "L_y", "L_z",
                           "normal_drift_deg", "ksp_its", "wall_s"]
    provenance = json.loads((out / "provenance.json").read_text())
    assert provenance["status"] == "done" and provenance["numerics"]["preset"] == "converged"
    assert provenance["mesh"]["vertices"] > 0 and provenance["dolfinx_version"] == "0.5.2"


@pytest.mark.slow
@pytest.mark.mpi
@pytest.mark.parametrize("method, mesh_motion", [("lagged-lu", "normal"),
                                                 ("fieldsplit", "normal"), ("fieldsplit", "ale")])
def test_one_and_two_ranks_agree(tmp_path, method, mesh_motion):
    scene = tmp_path / "scene.toml"
    scene.write_text('[surface]\nkind = "perturbed-sphere"\nh = 0.15\n[time]\ntau = 0.01\n'
                     't_end = 0.1\n[output]\nevery = 2\nplots = false\n'
                     f'[solver]\nmethod = "{method}"\n'
                     f'[numerics]\nmesh_motion = "{mesh_motion}"\n')
    results = {}
    for ranks in (1, 2):
        out = tmp_path / f"ranks{ranks}"
        prefix = mpirun_command(2) if ranks == 2 else []
        result = run_command(prefix + [FLUIDSURF, "run", str(scene), "--out", str(out),
                                       "--quiet"], timeout=600)
        assert result.returncode == 0, result.stderr
        with open(out / "measures.csv") as file:
            results[ranks] = list(csv.DictReader(file))
    assert len(results[1]) == len(results[2])
    for one, two in zip(results[1], results[2]):
        for key in ("E_T", "E_N", "sigma_S", "div_error", "area", "volume", "extent_x",
                    "L_x", "L_y", "L_z", "normal_drift_deg"):
            a, b = float(one[key]), float(two[key])
            assert b == pytest.approx(a, rel=1e-7, abs=1e-10), (one["step"], key, a, b)


# -- decay of divergence-free modes on a fixed sphere ---------------------------------

# nu x grad_S Y_l on the unit sphere for the harmonic polynomials Y_2 = x y, Y_3 = x y z.
ROTATED_HARMONICS = {
    1: ("-z", "0", "x"),
    2: ("-x*z", "y*z", "x*x - y*y"),
    3: ("x*y*y - x*z*z", "y*z*z - x*x*y", "x*x*z - y*y*z"),
}


@pytest.mark.parametrize("degree", [1, 2, 3])
def test_rotated_harmonic_decays_at_the_stokes_rate(degree):
    """Fixed unit sphere, Stokes: v = nu x grad_S Y_l decays like exp(-(l(l+1) - 2) t/Re)
    in amplitude (l = 1, the Killing field, does not decay)."""
    tau, t_end, Re = 2e-3, 0.1, 1.0
    scene = {"surface": {"kind": "sphere", "h": 0.1},
             "initial": {"velocity": "formula", "formula": list(ROTATED_HARMONICS[degree])},
             "model": {"surface": "fixed", "flow": "stokes", "Re": Re},
             "time": {"tau": tau}}
    rows = simulate(scene, t_end=t_end, every=5)
    amplitude = np.sqrt(rows["E_T"] / rows["E_T"][0])
    rate = -np.polyfit(rows["t"], np.log(amplitude), 1)[0]
    expected = (degree * (degree + 1) - 2) / Re
    # Backward Euler alone would observe log(1 + expected tau) / tau (0.4 % and 1 % low
    # for l = 2, 3); the P1 viscous operator adds about 2-3 % (measured: 4.09, 10.19).
    print("degree", degree, "rate", rate, "expected", expected,
          "backward Euler", np.log1p(expected * tau) / tau)
    if degree == 1:
        assert rate < 0.02
    else:
        assert rate == pytest.approx(expected, rel=0.03)


@pytest.mark.slow
def test_a_run_does_not_overwrite_an_earlier_one(tmp_path):
    scene = tmp_path / "scene.toml"
    scene.write_text('[surface]\nkind = "sphere"\nh = 0.25\n[time]\ntau = 0.01\nt_end = 0.01\n'
                     '[output]\nplots = false\n')
    out = tmp_path / "run"
    first = run_command([FLUIDSURF, "run", str(scene), "--out", str(out), "--quiet"], timeout=300)
    assert first.returncode == 0, first.stderr
    second = run_command([FLUIDSURF, "run", str(scene), "--out", str(out), "--quiet"],
                         timeout=300)
    assert second.returncode == 2 and "already holds a run" in second.stderr
    third = run_command([FLUIDSURF, "run", str(scene), "--out", str(out), "--quiet",
                         "--overwrite"], timeout=300)
    assert third.returncode == 0, third.stderr


@pytest.mark.parametrize("H0", [0.0, -1.0, 1.0])
def test_no_flow_is_damped_helfrich_flow_with_decreasing_energy(H0):
    """flow = "none": the normal equation alone (v = p = 0), damped Helfrich flow with the
    area penalty. The mesh moves with V^m only in the next step, so V^m is paired with
    the surface S^(m+1) it produces: E_N(V^m) + E_helfrich(S^(m+1)) + penalty(S^(m+1)).
    Measured: monotone at tau = 0.01; at tau = 0.005 the first three steps raise it by
    up to 0.13 % of its start (the explicit geometry lag), after that it only falls.
    With a spontaneous curvature H0 the energy is 1/(2 Be) int (H - H0)^2 and the force
    its derived variation (forms/normal_velocity.py), through the implicit H* path."""
    scene = perturbed_scene(0.2, 0.01)
    scene["model"] = {"flow": "none", "H0": H0}
    rows = simulate(scene, t_end=1.0, every=1)
    assert np.all(rows["E_T"] == 0.0)
    energy = rows["E_N"][:-1] + rows["E_helfrich"][1:] + rows["E_area_penalty"][1:]
    increases = np.diff(energy)
    print("energy", energy[[0, 10, -1]], "largest increase", increases.max())
    assert np.all(increases <= 1e-9 * energy[0])
    # The excess over the sphere of the same area, 1/(2 Be) A0 (H_S - H0)^2, falls to
    # a few percent of its start (measured: 3.2 % at H0 = 0, 5.0 % at H0 = -1; at H0 = 1
    # the energy ends just below that sphere's, by 0.3 % of the initial excess: with only
    # the area held the sphere need not be the minimiser, and H carries an O(h^2) error).
    area0 = rows["area"][0]
    sphere = area0 * (-2 / math.sqrt(area0 / (4 * math.pi)) - H0) ** 2 / (2 * 2.0)
    print("excess over the sphere of equal area", (energy[-1] - sphere) / (energy[0] - sphere))
    assert energy[-1] - sphere < 0.1 * (energy[0] - sphere)
    # Without the pressure multiplier only the penalty (omega_a = 1e3) holds the area:
    # measured up to 3.9 % off by t = 0.3, back to 0.3 % at t = 1.
    assert np.max(np.abs(rows["area"] / rows["area"][0] - 1)) < 0.05


@pytest.mark.parametrize("Re", [0.1, 1.0])
def test_no_flow_dynamics_differ_markedly_from_the_full_model(Re):
    """The paper's Fig. 2 statement: without the tangential flow the relaxation of
    sigma_S differs markedly, even for small Re. Measured at h = 0.2, tau = 0.01 over
    t <= 1: at Re = 1 sigma_S(0.4) is 1.00 without flow and 3.59 with it (and without
    flow it overshoots and rises again to 2.17 at t = 0.7); at Re = 0.1, 13.0 and 9.4."""
    sigma = {}
    for flow in ("none", "navier-stokes"):
        scene = perturbed_scene(0.2, 0.01)
        scene["model"] = {"flow": flow, "Re": Re}
        sigma[flow] = simulate(scene, t_end=1.0, every=10)["sigma_S"]
    difference = np.abs(sigma["none"] - sigma["navier-stokes"]) / sigma["navier-stokes"]
    print("sigma_S none", sigma["none"], "full", sigma["navier-stokes"])
    assert difference.max() > 0.3


@pytest.mark.slow
@pytest.mark.parametrize("mesh_motion", ["normal", "ale"])
def test_restart_from_the_last_good_state_continues_the_same_run(tmp_path, mesh_motion):
    scene = tmp_path / "scene.toml"
    scene.write_text('[surface]\nkind = "perturbed-sphere"\nh = 0.25\n[time]\ntau = 0.01\n'
                     't_end = 0.06\n[output]\nevery = 3\nplots = false\n'
                     f'[numerics]\nmesh_motion = "{mesh_motion}"\n')
    straight, first, second = tmp_path / "straight", tmp_path / "first", tmp_path / "second"
    assert run_command([FLUIDSURF, "run", str(scene), "--out", str(straight), "--quiet"],
                       timeout=300).returncode == 0
    assert run_command([FLUIDSURF, "run", str(scene), "--out", str(first), "--quiet",
                        "--set", "time.t_end=0.03"], timeout=300).returncode == 0
    resumed = run_command([FLUIDSURF, "run", str(scene), "--out", str(second), "--quiet",
                           "--restart", str(first / "state.npz")], timeout=300)
    assert resumed.returncode == 0, resumed.stderr

    def last_row(folder):
        with open(folder / "measures.csv") as file:
            return list(csv.DictReader(file))[-1]

    a, b = last_row(straight), last_row(second)
    assert a["step"] == b["step"] == "6"
    for key in ("E_T", "E_N", "sigma_S", "area", "volume", "L_y"):
        assert float(b[key]) == pytest.approx(float(a[key]), rel=1e-9, abs=1e-14), key
    wrong = run_command([FLUIDSURF, "run", str(scene), "--out", str(tmp_path / "x"), "--quiet",
                         "--set", "surface.h=0.2", "--restart", str(first / "state.npz")],
                        timeout=300)
    assert wrong.returncode == 2 and "another scene: [surface] h" in wrong.stderr


@pytest.mark.slow
def test_a_scene_can_start_from_a_surface_file(tmp_path):
    """kind = "file": a gmsh-made surface read back (path relative to the scene), with
    mesh-fit normals, runs like a built-in one."""
    mesh = tmp_path / "meshes" / "sphere.msh"
    mesh.parent.mkdir()
    made = run_command([FLUIDSURF, "surface", "ellipsoid", "--h", "0.25", "--out", str(mesh)],
                       timeout=120)
    assert made.returncode == 0, made.stderr
    scene = tmp_path / "scene.toml"
    scene.write_text('[surface]\nkind = "file"\npath = "meshes/sphere.msh"\n[time]\ntau = 0.01\n'
                     't_end = 0.03\n[output]\nevery = 1\nplots = false\n')
    out = tmp_path / "run"
    result = run_command([FLUIDSURF, "run", str(scene), "--out", str(out), "--quiet"],
                         timeout=300)
    assert result.returncode == 0, result.stderr
    provenance = json.loads((out / "provenance.json").read_text())
    assert provenance["mesh"]["normal_source"] == "mesh-fit"
    with open(out / "measures.csv") as file:
        rows = list(csv.DictReader(file))
    assert len(rows) == 4 and float(rows[-1]["E_N"]) > 0
