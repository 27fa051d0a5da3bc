"""Scene files: validation names the file, key, value and allowed range; presets resolve."""

import pytest

from fluidsurf.solver.errors import InputError
from fluidsurf.solver.scene import PRESETS, load_scene, scene_from_dict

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
    assert scene.resolved_numerics() == {**PRESETS["converged"], "preset": "converged"}


def test_single_choices_override_the_preset():
    scene = scene_from_dict({"numerics": {"preset": "paper", "D": 0.0, "bending": "implicit"}})
    resolved = scene.resolved_numerics()
    assert resolved["D"] == 0.0 and resolved["bending"] == "implicit"
    assert resolved["viscous"] == PRESETS["paper"]["viscous"]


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
    ({"solver": {"method": "magic"}}, ["[solver] method", "direct | lagged-lu | fieldsplit | petsc"]),
    ({"model": {"surface": "frozen"}}, ["[model] surface", "evolving | fixed"]),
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
    assert "bending" not in fixed.resolved_numerics()
    assert not fixed.resolved_numerics()["area_penalty"]
    assert not fixed.resolved_numerics()["area_correction"]
    no_bending = scene_from_dict({"model": {"bending": False}, "numerics": {"preset": "paper"}})
    assert no_bending.model.bending is False and "bending" not in no_bending.resolved_numerics()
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
    from fluidsurf.solver.run_output import scene_to_toml

    scene = scene_from_dict(data)
    path = tmp_path / "scene.toml"
    path.write_text(scene_to_toml(scene.as_dict()))
    again = load_scene(str(path))
    assert again.model == scene.model
    assert again.resolved_numerics() == scene.resolved_numerics()
