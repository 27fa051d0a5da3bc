"""Scene files: validation names the file, key, value and allowed range; presets resolve."""

import dataclasses
import math
import pathlib
import typing

import pytest

from fluidsurf.solver.errors import InputError
from fluidsurf.solver.scene.scene import (PRESETS, SECTIONS, Numerics, Output, ResolvedNumerics,
                                          Time, frame_counts, load_scene, scene_from_dict,
                                          step_count)

DEMOS = pathlib.Path(__file__).resolve().parent.parent / "demos"

PAPER_SHAPE = """
[surface]
kind = "perturbed-sphere"
h = 4.68e-2
r0 = 0.4
[initial]
velocity = "zero"
[model]
Re = 1.0
Be = 2.0
omega_t = 1e5
omega_a = 1e3
[numerics]
preset = "converged"
[time]
tau = 4.9e-3
t_end = 10.0
[output]
every = 10
"""


def test_the_documented_scene_shape_loads(tmp_path):
    path = tmp_path / "scene.toml"
    path.write_text(PAPER_SHAPE)
    scene = load_scene(str(path))
    assert scene.surface.kind == "perturbed-sphere" and scene.surface.h == 4.68e-2
    assert scene.time.tau == 4.9e-3 and scene.output.every == 10
    assert scene.resolved_numerics().as_dict() == {**PRESETS["converged"], "preset": "converged"}


def test_single_choices_override_the_preset():
    scene = scene_from_dict({"numerics": {"preset": "paper", "D": 0.0, "bending": "implicit"}})
    resolved = scene.resolved_numerics()
    assert resolved.D == 0.0 and resolved.bending == "implicit"
    assert resolved.viscous == PRESETS["paper"]["viscous"]


def test_the_resolved_numerics_are_one_typed_field_per_choice():
    """ResolvedNumerics has the keys of Numerics and no defaults (PRESETS is the one
    table of them); as_dict keeps the presets' order, preset last."""
    fields = dataclasses.fields(ResolvedNumerics)
    assert ({field.name for field in fields}
            == {field.name for field in dataclasses.fields(Numerics)})
    assert all(field.default is dataclasses.MISSING for field in fields)
    for name, values in PRESETS.items():
        resolved = scene_from_dict({"numerics": {"preset": name}}).resolved_numerics()
        assert resolved == ResolvedNumerics(**values, preset=name)
        assert list(resolved.as_dict()) == [*values, "preset"]
    with pytest.raises(dataclasses.FrozenInstanceError):
        resolved.D = 1.0


@pytest.mark.parametrize("data, words", [
    ({"model": {"Re": -1.0}}, ["[model] Re = -1.0", "Re > 0"]),
    ({"model": {"Reynolds": 1.0}}, ["unknown key [model] Reynolds", "Re"]),
    ({"physics": {}}, ["unknown section [physics]"]),
    ({"time": {"tau": "small"}}, ["[time] tau = 'small'", "wrong type", "float"]),
    ({"numerics": {"preset": "fast"}}, ["[numerics] preset = 'fast'", "converged | paper"]),
    ({"numerics": {"viscous": "laplace"}}, ["viscous", "covariant | cartesian"]),
    ({"surface": {"kind": "torus", "r": 2.0}}, ["[surface] r = 2.0", "0 < r < R"]),
    ({"initial": {"velocity": "spin"}}, ["[initial] velocity", "zero | killing | formula"]),
    ({"initial": {"axis": [0, 0]}}, ["axis needs 3 entries"]),
    ({"output": {"every": 0}}, ["[output] every = 0", "every >= 1"]),
    ({"solver": {"method": "magic"}},
     ["[solver] method", "direct | lagged-lu | fieldsplit | petsc"]),
    ({"model": {"surface": "frozen"}}, ["[model] surface", "evolving | fixed"]),
    # the normals of S^m take the names of [surface] normals
    ({"numerics": {"normal": "mesh"}},
     ["[numerics] normal = 'mesh'", "evolved | mesh-angle | mesh-area | mesh-fit"]),
])
def test_bad_values_name_key_value_and_range(data, words):
    with pytest.raises(InputError) as error:
        scene_from_dict(data, "bad.toml")
    message = str(error.value)
    assert message.startswith("bad.toml: ")
    for word in words:
        assert word in message, message


def test_overrides_are_parsed_as_toml_and_validated():
    scene = scene_from_dict({}, overrides=["time.tau=0.01", "numerics.preset=\"paper\"",
                                           "initial.velocity=killing"])
    assert scene.time.tau == 0.01 and scene.numerics.preset == "paper"
    assert scene.initial.velocity == "killing"
    with pytest.raises(InputError, match="section.key=value"):
        scene_from_dict({}, overrides=["tau=0.01"])
    with pytest.raises(InputError, match="tau > 0"):
        scene_from_dict({}, overrides=["time.tau=-1"])


def test_missing_and_broken_files(tmp_path):
    with pytest.raises(InputError, match="no such scene file"):
        load_scene(str(tmp_path / "none.toml"))
    broken = tmp_path / "broken.toml"
    broken.write_text("[model\nRe = 1\n")
    with pytest.raises(InputError, match="not valid TOML"):
        load_scene(str(broken))


# -- [model] bending, H0 and the conflicts between model keys ---------------------------


def test_bending_follows_the_surface_unless_set():
    assert scene_from_dict({}).model.bending is True
    fixed = scene_from_dict({"model": {"surface": "fixed"}})
    assert fixed.model.bending is False
    assert fixed.resolved_numerics().bending is None
    assert "bending" not in fixed.resolved_numerics().as_dict()
    assert not fixed.resolved_numerics().area_penalty
    assert not fixed.resolved_numerics().area_correction
    no_bending = scene_from_dict({"model": {"bending": False}, "numerics": {"preset": "paper"}})
    assert no_bending.model.bending is False and no_bending.resolved_numerics().bending is None
    assert "bending" not in no_bending.resolved_numerics().as_dict()
    assert scene_from_dict({"model": {"H0": -1.5}}).model.H0 == -1.5


@pytest.mark.parametrize("model, numerics, words", [
    ({"surface": "fixed", "flow": "none"}, {}, ['surface = "fixed"', 'flow = "none"']),
    ({"surface": "fixed", "bending": True}, {}, ['surface = "fixed"', "bending = true"]),
    ({"surface": "fixed", "H0": -2.0}, {}, ['surface = "fixed"', "H0 = -2.0"]),
    ({"surface": "fixed", "omega_a": 1e3}, {}, ['surface = "fixed"', "omega_a = 1000.0"]),
    ({"surface": "fixed"}, {"area_penalty": True}, ['surface = "fixed"', "area_penalty"]),
    ({"surface": "fixed"}, {"area_correction": True}, ['surface = "fixed"', "area_correction"]),
    ({"surface": "fixed"}, {"bending": "explicit"}, ['surface = "fixed"', "[numerics] bending"]),
    ({"bending": False, "H0": 1.0}, {}, ["bending = false", "H0 = 1.0"]),
    ({"bending": False, "flow": "none"}, {}, ["bending = false", 'flow = "none"']),
    ({"bending": False}, {"bending": "implicit"}, ["bending = false", "[numerics] bending"]),
])
def test_conflicting_model_keys_are_named(model, numerics, words):
    with pytest.raises(InputError) as error:
        scene_from_dict({"model": model, "numerics": numerics}, "conflict.toml")
    message = str(error.value)
    assert message.startswith("conflict.toml: [model] ")
    for word in words:
        assert word in message, message


def test_fieldsplit_needs_a_tangential_velocity():
    with pytest.raises(InputError) as error:
        scene_from_dict({"model": {"flow": "none"}, "solver": {"method": "fieldsplit"}},
                        "split.toml")
    message = str(error.value)
    for word in ["split.toml", '[solver] method = "fieldsplit"', '[model] flow = "none"']:
        assert word in message, message


def test_the_solver_and_its_tolerance_follow_the_scene_unless_set():
    default = scene_from_dict({}).solver
    assert (default.method, default.rtol) == ("fieldsplit", 1e-12)
    no_flow = scene_from_dict({"model": {"flow": "none"}}).solver
    assert (no_flow.method, no_flow.rtol) == ("lagged-lu", 1e-10)
    assert scene_from_dict({"solver": {"method": "lagged-lu"}}).solver.rtol == 1e-10
    assert scene_from_dict({"solver": {"rtol": 1e-9}}).solver.rtol == 1e-9


@pytest.mark.parametrize("data, words", [
    ({"model": {"bending": "no"}}, ["[model] bending = 'no'", "wrong type", "bool"]),
    ({"model": {"H0": float("nan")}}, ["[model] H0 = nan", "a finite number"]),
])
def test_bad_bending_and_H0_values(data, words):
    with pytest.raises(InputError) as error:
        scene_from_dict(data, "bad.toml")
    for word in words:
        assert word in str(error.value), str(error.value)


@pytest.mark.parametrize("data", [
    {"model": {"surface": "fixed", "flow": "stokes"}, "numerics": {"preset": "paper"}},
    {"model": {"bending": False}},
    {"model": {"H0": -1.0}, "numerics": {"bending": "explicit"}},
])
def test_the_scene_as_run_loads_again(tmp_path, data):
    """scene.toml of a run (every default filled) is itself a valid scene, reduced
    models included: keys that do not apply are left out rather than written."""
    from fluidsurf.solver.output.run_output import scene_to_toml

    scene = scene_from_dict(data)
    path = tmp_path / "scene.toml"
    path.write_text(scene_to_toml(scene.as_dict()))
    again = load_scene(str(path))
    assert again.model == scene.model
    assert again.resolved_numerics() == scene.resolved_numerics()


# -- non-finite values ------------------------------------------------------------------


def _float_keys():
    """Every float key of every section (float or float | None), from the dataclasses."""
    keys = []
    for section, cls in SECTIONS.items():
        hints = typing.get_type_hints(cls)
        for field in dataclasses.fields(cls):
            kind = hints[field.name]
            if kind is float or float in typing.get_args(kind):
                keys.append((section, field.name))
    return keys


FLOAT_KEYS = _float_keys()


def test_the_float_keys_are_found():
    for key in [("surface", "h"), ("initial", "angular_velocity"), ("model", "omega_t"),
                ("numerics", "D"), ("time", "tau"), ("time", "t_end"), ("solver", "rtol"),
                ("checks", "min_quality")]:
        assert key in FLOAT_KEYS


@pytest.mark.parametrize("value", [math.inf, -math.inf, math.nan], ids=["inf", "-inf", "nan"])
@pytest.mark.parametrize("section, key", FLOAT_KEYS, ids=[f"{s}.{k}" for s, k in FLOAT_KEYS])
def test_every_float_key_refuses_non_finite_values(section, key, value):
    with pytest.raises(InputError) as error:
        scene_from_dict({section: {key: value}}, "bad.toml")
    assert str(error.value) == (f"bad.toml: [{section}] {key} = {value!r} is out of range: "
                                "allowed a finite number")


@pytest.mark.parametrize("axis, words", [
    ([math.inf, 0, 0], ["[initial] axis = [inf, 0, 0]", "entry 0 = inf", "a finite number"]),
    ([0, math.nan, 1], ["[initial] axis = [0, nan, 1]", "entry 1 = nan", "a finite number"]),
    (["x", 0, 0], ["entry 0 = 'x'", "wrong type: expected a number"]),
    ([0, True, 0], ["entry 1 = True", "wrong type: expected a number"]),
    ([0, 0, 0], ["[initial] axis = [0, 0, 0] is zero"]),
])
def test_axis_entries_are_finite_numbers(axis, words):
    with pytest.raises(InputError) as error:
        scene_from_dict({"initial": {"axis": axis}}, "bad.toml")
    message = str(error.value)
    assert message.startswith("bad.toml: "), message
    for word in words:
        assert word in message, message


# -- step and frame budgets -------------------------------------------------------------


@pytest.mark.parametrize("t_end, tau, steps", [
    (0.1, 4.9e-3, 21), (1.0, 0.01, 100), (10.0, 4.9e-3, 2041), (0.5, 1.0, 1), (1.0, 0.3, 4),
    (200.0000000001, 1.0, 200),  # a rounding residue: no extra step of 1e-10 tau
    (200.00001, 1.0, 201),       # a real last step of 1e-5 tau
    (3e7 * 0.7, 0.7, 30_000_000),  # t_end / tau = 30000000.000000004: beyond 1e-9
])
def test_step_count_lands_on_t_end_without_a_rounding_step(t_end, tau, steps):
    assert step_count(Time(tau=tau, t_end=t_end)) == steps


def test_step_count_of_whole_multiples_of_tau():
    for tau in (4.9e-3, 0.01, 1e-3, 1 / 3, 0.0179, 1.01e-3, 0.7):
        for n in (*range(1, 3001), 10**6, 4 * 10**6):
            assert step_count(Time(tau=tau, t_end=n * tau)) == n, (n, tau)
            assert step_count(Time(tau=tau, t_end=n * tau * (1 + 1e-7))) == n + 1, (n, tau)


def test_step_count_beyond_the_float_range_is_exact():
    assert step_count(Time(tau=5e-324, t_end=1e308)) > 10**631


def test_frame_counts_include_the_start_and_the_end():
    time = Time(tau=0.01, t_end=1.0)  # 100 steps
    assert frame_counts(time, Output(every=10)) == (11, 11)
    assert frame_counts(time, Output(every=30, pvd_every=7)) == (5, 16)
    assert frame_counts(time, Output(every=1, pvd_every=1000)) == (101, 2)


def test_an_absurd_step_count_is_refused_naming_the_budget():
    with pytest.raises(InputError) as error:
        scene_from_dict({"time": {"tau": 1e-300}}, "bad.toml")
    message = str(error.value)
    for word in ["bad.toml: [time] t_end = 10.0", "tau = 1e-300", "about 10^300 steps",
                 "[time] max_steps = 1000000", "--set time.max_steps=N"]:
        assert word in message, message
    with pytest.raises(InputError) as error:
        scene_from_dict({"time": {"tau": 1e-5, "t_end": 10.00001}, "output": {"every": 1000}},
                        "bad.toml")
    message = str(error.value)
    for word in ["takes 1000001 steps", "[time] max_steps = 1000000",
                 "--set time.max_steps=1000001"]:
        assert word in message, message
    at_the_budget = {"time": {"tau": 1e-5, "t_end": 10.0}, "output": {"every": 1000}}
    assert step_count(scene_from_dict(at_the_budget).time) == 1_000_000
    raised = scene_from_dict({"time": {"tau": 1e-6, "max_steps": 10**7},
                              "output": {"every": 10**5}})
    assert step_count(raised.time) == 10**7


def test_adaptive_stepping_is_refused_only_from_its_initial_tau():
    with pytest.raises(InputError) as error:
        scene_from_dict({"time": {"adaptive": True, "tau": 1e-6}}, "bad.toml")
    message = str(error.value)
    for word in ["adaptive steps starting at tau = 1e-06", "10000000 steps at that tau",
                 "[time] max_steps = 1000000"]:
        assert word in message, message
    # tau_min is a floor the steps may never reach: it is not counted.
    assert scene_from_dict({"time": {"adaptive": True, "tau": 0.01, "tau_min": 1e-12}})


def test_too_many_output_rows_or_frames_are_refused_naming_the_budget():
    with pytest.raises(InputError) as error:
        scene_from_dict({"output": {"every": 1}}, "bad.toml")
    message = str(error.value)
    for word in ["bad.toml: [output] every = 1 writes 2042 measures.csv rows", "2041 steps",
                 "[output] max_frames = 2000", "--set output.max_frames=2042"]:
        assert word in message, message
    with pytest.raises(InputError) as error:
        scene_from_dict({"output": {"every": 100, "pvd_every": 1}}, "bad.toml")
    message = str(error.value)
    for word in ["bad.toml: [output] pvd_every = 1 writes 2042 surface.pvd frames",
                 "[output] max_frames = 2000"]:
        assert word in message, message
    # 1999 steps: the start and 1999 rows, exactly the budget; one more step is refused.
    assert scene_from_dict({"time": {"tau": 0.005, "t_end": 1999 * 0.005},
                            "output": {"every": 1}})
    with pytest.raises(InputError, match="writes 2001 measures.csv rows"):
        scene_from_dict({"time": {"tau": 0.005, "t_end": 2000 * 0.005}, "output": {"every": 1}})
    assert scene_from_dict({"output": {"every": 1, "max_frames": 2042}}).output.max_frames == 2042


@pytest.mark.parametrize("data, words", [
    ({"time": {"max_steps": 0}}, ["[time] max_steps = 0", "max_steps >= 1"]),
    ({"output": {"max_frames": 0}}, ["[output] max_frames = 0", "max_frames >= 1"]),
    ({"time": {"max_steps": 1.5}}, ["[time] max_steps = 1.5", "wrong type", "int"]),
])
def test_the_budgets_are_positive_integers(data, words):
    with pytest.raises(InputError) as error:
        scene_from_dict(data, "bad.toml")
    for word in words:
        assert word in str(error.value), str(error.value)


@pytest.mark.parametrize("demo", sorted(path.name for path in DEMOS.glob("*.toml")))
def test_every_demo_scene_fits_the_default_budgets(demo):
    scene = load_scene(str(DEMOS / demo))
    assert (scene.time.max_steps, scene.output.max_frames) == (1_000_000, 2000)


# -- --set overrides name themselves ----------------------------------------------------


@pytest.mark.parametrize("data, overrides, start, words", [
    ({}, ["physics.x=1"], "--set 'physics.x=1': ", ["unknown section [physics]"]),
    ({}, ["model.Reynolds=1"], "--set 'model.Reynolds=1': ", ["unknown key [model] Reynolds"]),
    ({}, ["time.tau=small"], "--set 'time.tau=small': ",
     ["[time] tau = 'small' has the wrong type"]),
    ({}, ["model.Re=-1"], "--set 'model.Re=-1': ", ["[model] Re = -1.0", "Re > 0"]),
    ({}, ["time.tau=inf"], "--set 'time.tau=inf': ", ["[time] tau = inf", "a finite number"]),
    ({}, ["surface.h=nan"], "--set 'surface.h=nan': ", ["[surface] h = nan", "a finite number"]),
    ({}, ["initial.axis=[0, inf, 0]"], "--set 'initial.axis=[0, inf, 0]': ",
     ["entry 1 = inf", "a finite number"]),
    ({}, ['initial.formula=["x.__class__", "0", "0"]'],
     "--set 'initial.formula=[\"x.__class__\", \"0\", \"0\"]': ",
     ["[initial] formula[0]", "attribute access"]),
    ({"surface": {"kind": "torus"}}, ["surface.R=0.3"], "bad.toml with --set 'surface.R=0.3': ",
     ["[surface] r = 0.4", "0 < r < R"]),
    ({"model": {"surface": "fixed"}}, ["model.H0=-2"], "bad.toml with --set 'model.H0=-2': ",
     ['[model] surface = "fixed" with H0 = -2.0']),
    ({}, ['model.surface="fixed"', 'model.flow="none"'],
     "--set 'model.surface=\"fixed\"', --set 'model.flow=\"none\"': ", ['flow = "none"']),
    ({}, ["time.tau=1e-300"], "bad.toml with --set 'time.tau=1e-300': ",
     ["[time] max_steps = 1000000"]),
    ({}, ["output.every=1"], "bad.toml with --set 'output.every=1': ",
     ["[output] max_frames = 2000"]),
    ({"time": {"adaptive": True}}, ["time.tau=0.5"], "bad.toml with --set 'time.tau=0.5': ",
     ["adaptive stepping starts at tau = 0.5"]),
    ({"model": {"flow": "none"}}, ['solver.method="fieldsplit"'],
     "bad.toml with --set 'solver.method=\"fieldsplit\"': ", ['[solver] method = "fieldsplit"']),
])
def test_errors_about_an_override_name_the_override(data, overrides, start, words):
    with pytest.raises(InputError) as error:
        scene_from_dict(data, "bad.toml", overrides)
    message = str(error.value)
    assert message.startswith(start), message
    for word in words:
        assert word in message, message


def test_errors_about_the_file_still_name_the_file_alone():
    with pytest.raises(InputError) as error:
        scene_from_dict({"model": {"Re": -1.0}}, "bad.toml", ["time.tau=0.01"])
    assert str(error.value).startswith("bad.toml: [model] Re = -1.0"), str(error.value)


# -- [solver] petsc_options cannot name Python code -------------------------------------


@pytest.mark.parametrize("options, key", [
    ({"pc_type": "python", "pc_python_type": "antigravity.Fly"}, "pc_python_type"),
    ({"FIELDSPLIT_V_PC_PYTHON_TYPE": "os.getcwd"}, "FIELDSPLIT_V_PC_PYTHON_TYPE"),
    ({"ksp_type": "python", "ksp_python_type": "fluidsurf.solver.cli.main"}, "ksp_python_type"),
])
def test_petsc_options_naming_python_objects_are_refused(options, key):
    with pytest.raises(InputError) as error:
        scene_from_dict({"solver": {"method": "petsc", "petsc_options": options}}, "bad.toml")
    message = str(error.value)
    for word in [f"bad.toml: [solver] petsc_options.{key} = {options[key]!r} is not allowed",
                 "imports and calls", "fluidsurf.solver.linear.block_lu.VertexBlockLU"]:
        assert word in message, message


@pytest.mark.parametrize("options, key", [
    ({"ksp_view": "ascii:/tmp/overwritten.txt"}, "ksp_view"),
    ({"ksp_monitor": "ascii:../elsewhere"}, "ksp_monitor"),
    ({"options_file": "more.opts"}, "options_file"),
    ({"log_view": ""}, "log_view"),
    ({"mat_view": "binary:matrix.bin"}, "mat_view"),
])
def test_petsc_options_that_read_or_write_files_are_refused(options, key):
    with pytest.raises(InputError, match=rf"petsc_options.{key} = .* read or write a file"):
        scene_from_dict({"solver": {"method": "petsc", "petsc_options": options}}, "bad.toml")


def test_petsc_options_of_the_solver_s_own_kinds_load():
    options = {"ksp_type": "fgmres", "fieldsplit_v_pc_type": "asm",
               "fieldsplit_scalars_pc_python_type":
                   "fluidsurf.solver.linear.block_lu.VertexBlockLU"}
    assert scene_from_dict({"solver": {"petsc_options": options}}).solver.petsc_options == options
