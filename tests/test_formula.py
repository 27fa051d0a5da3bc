"""[initial] formula: a whitelist of numpy expressions, checked and evaluated without eval."""

import ast
import builtins
import os

import numpy as np
import pytest

from fluidsurf.solver.errors import InputError
from fluidsurf.solver.scene.formula import MAX_DEPTH, MAX_LENGTH, parse_formula
from fluidsurf.solver.scene.scene import scene_from_dict

KEY = "[initial] formula[0]"
RNG = np.random.default_rng(3)
X, Y, Z = RNG.uniform(-1.5, 1.5, (3, 50))


def refused(text: str) -> str:
    with pytest.raises(InputError) as error:
        parse_formula(text, KEY)
    message = str(error.value)
    assert message.startswith(KEY), message
    return message


def test_the_shell_command_of_a_formula_is_refused_and_never_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    attack = ["np.lib.npyio.os.system('touch pwned') * 0 + 0*x", "0*x", "0*x"]
    with pytest.raises(InputError) as error:
        scene_from_dict({"initial": {"velocity": "formula", "formula": attack}}, "attack.toml")
    message = str(error.value)
    for word in ["attack.toml: ", KEY, "attribute access", "np.lib.npyio.os.system",
                 "allowed: numbers, the variables x, y, z"]:
        assert word in message, message
    assert os.listdir(tmp_path) == []


def test_formulas_are_never_given_to_eval_exec_or_compile(monkeypatch):
    """Only ast.parse compiles the text, to a syntax tree (compile with PyCF_ONLY_AST)."""
    real_compile = builtins.compile

    def forbidden(*args, **kwargs):
        raise AssertionError("a formula reached eval / exec")

    def only_ast(source, filename, mode, flags=0, *args, **kwargs):
        assert flags & ast.PyCF_ONLY_AST, "a formula was compiled to code"
        return real_compile(source, filename, mode, flags, *args, **kwargs)

    monkeypatch.setattr(builtins, "eval", forbidden)
    monkeypatch.setattr(builtins, "exec", forbidden)
    monkeypatch.setattr(builtins, "compile", only_ast)
    value = parse_formula("sin(x) + y * z", KEY).evaluate(X, Y, Z)
    monkeypatch.undo()
    np.testing.assert_allclose(value, np.sin(X) + Y * Z, rtol=1e-15)


@pytest.mark.parametrize("text, words", [
    ("x.__class__", ["attribute access", ".__class__"]),
    ("np.sin(x)", ["attribute access", "'np.sin'"]),
    ("__import__('os')", ["'__import__'"]),
    ("__builtins__", ["the name '__builtins__'"]),
    ("np", ["the name 'np'"]),
    ("lambda: x", ["lambda"]),
    ("[x for x in (y, z)]", ["list comprehension"]),
    ("sum(t for t in (x, y))", ["the function 'sum'"]),
    ("maximum(*(t for t in (x, y)))", ["the starred argument"]),
    ("(t for t in (x, y))", ["generator expression"]),
    ("x[0]", ["subscript", "'x[0]'"]),
    ("'rm -rf /'", ["the string", "rm -rf /"]),
    ("b'x'", ["the bytes"]),
    ("f'{x}'", ["f-string"]),
    ("sin(x=1)", ["the keyword argument x="]),
    ("where(x > 0, 1, b=2)", ["the keyword argument b="]),
    ("gamma(x)", ["the function 'gamma'"]),
    ("x(1)", ["calling the variable 'x'"]),
    ("sin(x)(y)", ["calling 'sin(x)'"]),
    ("sin", ["the function sin without a call"]),
    ("sin(x, y)", ["sin with 2 argument(s)", "sin takes 1"]),
    ("arctan2(y)", ["arctan2 with 1 argument(s)", "arctan2 takes 2"]),
    ("where(x > 0, y)", ["where with 2 argument(s)", "where takes 3"]),
    ("(y := 1) + x", ["assignment expression (:=)"]),
    ("x if y > 0 else z", ["conditional expression"]),
    ("x > 0 and y > 0", ["and / or"]),
    ("not x", ["the operator 'not'"]),
    ("x // 2", ["the operator '//'"]),
    ("x is y", ["the comparison 'is'"]),
    ("True + x", ["the bool"]),
    ("1j * x", ["the complex number"]),
    ("1e999 * x", ["the number '1e999'", "not a finite float"]),
    ("{x: y}", ["dict"]),
    ("x +", ["not a formula"]),
    ("", ["not a formula"]),
    ("x\0", ["not a formula"]),
])
def test_constructs_outside_the_whitelist_are_refused_by_name(text, words):
    message = refused(text)
    for word in words + ["allowed: numbers"]:
        assert word in message, message


def test_too_long_and_too_deep_formulas_are_refused_before_any_work():
    message = refused("x" + " + x" * 250)  # 1001 characters
    assert f"is 1001 characters long: allowed at most {MAX_LENGTH}" in message
    message = refused("-" * 150 + "x")
    assert "nests 151 levels deep" in message and f"at most {MAX_DEPTH}" in message
    assert parse_formula("-" * (MAX_DEPTH - 1) + "x", KEY).evaluate(X, Y, Z) == pytest.approx(
        (-1) ** (MAX_DEPTH - 1) * X)


def test_a_formula_must_be_a_string():
    message = refused(1.5)
    assert "wrong type: expected a string" in message


@pytest.mark.parametrize("text, expected", [
    ("sin(x)*cos(y) + z**2", lambda x, y, z: np.sin(x) * np.cos(y) + z ** 2),
    ("-y", lambda x, y, z: -y),
    ("+x - 2.5e-1 * y / (1 + z**2)", lambda x, y, z: x - 0.25 * y / (1 + z ** 2)),
    ("x % 0.5 + 7 % 3", lambda x, y, z: np.mod(x, 0.5) + 1),
    ("2 ** -x", lambda x, y, z: 2.0 ** -x),
    ("(x < 0) + 2 * (y >= 0.5) + 4 * (z == z) + 8 * (x != x) + (x <= y) - (y > z)",
     lambda x, y, z: ((x < 0) + 2 * (y >= 0.5) + 4 + (x <= y) - (y > z)).astype(float)),
    ("-1 < x < 0.5", lambda x, y, z: ((-1 < x) & (x < 0.5)).astype(float)),
    ("where(z > 0, x, -y)", lambda x, y, z: np.where(z > 0, x, -y)),
    ("-y * where(z > 0, 1, 0)", lambda x, y, z: -y * (z > 0)),
    ("x * (z > 0)", lambda x, y, z: x * (z > 0)),
    ("where(x - x, 1, 2)", lambda x, y, z: np.full_like(x, 2.0)),
    ("arctan2(y, x) + arctan(z) + arcsin(x / 2) + arccos(y / 2)",
     lambda x, y, z: np.arctan2(y, x) + np.arctan(z) + np.arcsin(x / 2) + np.arccos(y / 2)),
    ("exp(x) + log(1 + z**2) + sqrt(abs(y)) + tan(x / 2)",
     lambda x, y, z: np.exp(x) + np.log(1 + z ** 2) + np.sqrt(np.abs(y)) + np.tan(x / 2)),
    ("sinh(x) + cosh(y) + tanh(z)", lambda x, y, z: np.sinh(x) + np.cosh(y) + np.tanh(z)),
    ("minimum(x, y) + maximum(y, 0.1)",
     lambda x, y, z: np.minimum(x, y) + np.maximum(y, 0.1)),
    ("pi * e + 0 * x", lambda x, y, z: np.full_like(x, np.pi * np.e)),
    ("  2  # a comment", lambda x, y, z: np.full_like(x, 2.0)),
])
def test_documented_formulas_give_numpy_s_values(text, expected):
    value = parse_formula(text, KEY).evaluate(X, Y, Z)
    assert value.shape == X.shape and value.dtype == float
    np.testing.assert_allclose(value, expected(X, Y, Z), rtol=1e-14, atol=1e-14)


def test_a_constant_is_broadcast_to_a_new_array():
    value = parse_formula("3", KEY).evaluate(X, Y, Z)
    assert value.shape == X.shape and np.all(value == 3.0)
    value[0] = 1.0  # writable, not a broadcast view


def test_non_finite_values_name_the_formula_and_a_point():
    with pytest.raises(InputError) as error:
        parse_formula("log(x)", KEY).evaluate(np.array([1.0, -2.0]), np.zeros(2), np.zeros(2))
    message = str(error.value)
    for word in [KEY, "'log(x)'", "not finite at 1 of 2 points", "(x, y, z) = (-2.0, 0.0, 0.0)"]:
        assert word in message, message
    with pytest.raises(InputError, match="not finite at 2 of 2"):
        zeros = np.zeros(2)
        parse_formula("1 / 0 + 9 ** 9 ** 9", KEY).evaluate(zeros, zeros, zeros)


def test_the_scene_checks_every_formula_and_returns_them_parsed():
    initial = scene_from_dict({"initial": {"velocity": "formula",
                                           "formula": ["-y", "x", "0"]}}).initial
    formulas = initial.formulas()
    assert [f.key for f in formulas] == [f"[initial] formula[{i}]" for i in range(3)]
    velocity = np.column_stack([f.evaluate(X, Y, Z) for f in formulas])
    np.testing.assert_array_equal(velocity, np.column_stack([-Y, X, np.zeros_like(X)]))
    with pytest.raises(InputError) as error:
        scene_from_dict({"initial": {"formula": ["0", "0", "open('f')"]}}, "bad.toml")
    assert str(error.value).startswith("bad.toml: [initial] formula[2] = \"open('f')\": "
                                       "the function 'open'"), str(error.value)
    with pytest.raises(InputError, match=r"bad.toml: \[initial\] formula\[1\] = 2 has the "
                                         "wrong type: expected a string"):
        scene_from_dict({"initial": {"formula": ["0", 2, "0"]}}, "bad.toml")
