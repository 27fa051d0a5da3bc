"""Formulas of x, y, z in scene files ([initial] formula), checked and evaluated safely.

A formula is read with `ast.parse(mode="eval")` and its syntax tree is checked against
the whitelist below; it is evaluated by walking that tree with numpy. The text is never
compiled to code (ast.parse only builds the tree) nor given to `eval` or `exec`, and
nothing outside the whitelist (attributes, subscripts, strings, lambdas, comprehensions,
keyword arguments, other names, other functions) is accepted, so a scene file cannot
run code.

Syntax (Python's expression syntax, restricted):

    numbers     integer and floating-point literals: 2, 0.5, 1e-3 (finite; no booleans,
                complex numbers or strings)
    variables   x, y, z (the vertex coordinates), and the constants pi and e
    operators   unary + -, binary + - * / ** % (% takes the sign of the divisor, as in
                numpy), parentheses
    comparisons < <= > >= == != give 1.0 where true and 0.0 where false; chains such
                as 0 < x < 1 mean (0 < x) and (x < 1)
    functions   sin cos tan arcsin arccos arctan sinh cosh tanh exp log sqrt abs (one
                argument; log is the natural logarithm), arctan2(a, b), minimum(a, b),
                maximum(a, b), where(c, a, b) (a where c != 0, else b); called by bare
                name with positional arguments

Examples: a rotation about z, formula = ["-y", "x", "0"]; a swirl confined to the upper
half, formula = ["-y * where(z > 0, 1, 0)", "x * (z > 0)", "0"];
formula = ["sin(pi * x) * cos(y) + z**2", "arctan2(y, x)", "0"].

A formula is at most MAX_LENGTH = 1000 characters and its operators and calls nest at
most MAX_DEPTH = 100 deep (so that parsing and evaluating it stay cheap). A formula
whose value is not finite at some point (log(x) where x <= 0, a division by zero)
raises InputError when it is evaluated, naming the point.
"""

from __future__ import annotations

import ast
import math

import numpy as np

from fluidsurf.solver.errors import InputError

MAX_LENGTH = 1000
MAX_DEPTH = 100

VARIABLES = ("x", "y", "z")
CONSTANTS = {"pi": math.pi, "e": math.e}


def _where(condition, a, b):
    return np.where(np.asarray(condition) != 0, a, b)


#: name -> (numpy function, number of arguments)
FUNCTIONS = {
    "sin": (np.sin, 1), "cos": (np.cos, 1), "tan": (np.tan, 1),
    "arcsin": (np.arcsin, 1), "arccos": (np.arccos, 1), "arctan": (np.arctan, 1),
    "sinh": (np.sinh, 1), "cosh": (np.cosh, 1), "tanh": (np.tanh, 1),
    "exp": (np.exp, 1), "log": (np.log, 1), "sqrt": (np.sqrt, 1), "abs": (np.abs, 1),
    "arctan2": (np.arctan2, 2), "minimum": (np.minimum, 2), "maximum": (np.maximum, 2),
    "where": (_where, 3),
}

ARGUMENTS = {1: "a", 2: "a, b", 3: "c, a, b"}  # as the module docstring names them
UNARY = {ast.UAdd: np.positive, ast.USub: np.negative}
BINARY = {ast.Add: np.add, ast.Sub: np.subtract, ast.Mult: np.multiply,
          ast.Div: np.true_divide, ast.Pow: np.power, ast.Mod: np.mod}
COMPARE = {ast.Lt: np.less, ast.LtE: np.less_equal, ast.Gt: np.greater,
           ast.GtE: np.greater_equal, ast.Eq: np.equal, ast.NotEq: np.not_equal}

ALLOWED = ("allowed: numbers, the variables x, y, z, the constants pi, e, unary + -, "
           "binary + - * / ** %, comparisons < <= > >= == !=, parentheses, and the functions "
           + ", ".join(f"{name}({ARGUMENTS[count]})" for name, (_, count) in FUNCTIONS.items()))

# What a refused construct is called in the message (the node's class name otherwise).
CONSTRUCTS = {
    ast.Attribute: "attribute access", ast.Subscript: "subscript", ast.Slice: "slice",
    ast.Lambda: "lambda", ast.ListComp: "list comprehension",
    ast.SetComp: "set comprehension", ast.DictComp: "dict comprehension",
    ast.GeneratorExp: "generator expression", ast.Starred: "starred argument",
    ast.NamedExpr: "assignment expression (:=)", ast.JoinedStr: "f-string",
    ast.FormattedValue: "f-string", ast.IfExp: "conditional expression (use where)",
    ast.BoolOp: "and / or (use where, minimum, maximum)", ast.List: "list",
    ast.Tuple: "tuple", ast.Set: "set", ast.Dict: "dict", ast.Await: "await",
    ast.Yield: "yield", ast.YieldFrom: "yield", ast.Not: "not", ast.Invert: "~",
    ast.FloorDiv: "//", ast.MatMult: "@", ast.BitAnd: "&", ast.BitOr: "|",
    ast.BitXor: "^", ast.LShift: "<<", ast.RShift: ">>", ast.Is: "is", ast.IsNot: "is not",
    ast.In: "in", ast.NotIn: "not in",
}


def _shown(text: str, limit: int = 80) -> str:
    return repr(text if len(text) <= limit else text[:limit] + "...")


class Formula:
    """A checked formula: `evaluate(x, y, z)` walks its syntax tree with numpy."""

    __slots__ = ("text", "key", "_tree")

    def __init__(self, text: str, key: str, tree: ast.Expression):
        self.text, self.key, self._tree = text, key, tree

    def __repr__(self) -> str:
        return f"Formula({self.text!r}, {self.key!r})"

    def __eq__(self, other) -> bool:
        return isinstance(other, Formula) and (self.text, self.key) == (other.text, other.key)

    def __hash__(self) -> int:
        return hash((self.text, self.key))

    def evaluate(self, x, y, z) -> np.ndarray:
        """The formula at the points (x, y, z) (arrays of one shape): a new float array of
        that shape (a constant formula is broadcast). InputError if a value is not finite.
        """
        x, y, z = (np.asarray(c, dtype=float) for c in (x, y, z))
        values = {"x": x, "y": y, "z": z, **{k: np.float64(v) for k, v in CONSTANTS.items()}}
        with np.errstate(all="ignore"):
            result = np.asarray(self._value(self._tree.body, values), dtype=float)
        result = np.array(np.broadcast_to(result, np.broadcast_shapes(x.shape, y.shape, z.shape)))
        bad = ~np.isfinite(result)
        if bad.any():
            i = int(np.flatnonzero(bad.ravel())[0])
            point = tuple(float(np.broadcast_to(c, result.shape).ravel()[i]) for c in (x, y, z))
            raise InputError(f"{self.key} = {_shown(self.text)} is not finite at "
                             f"{int(bad.sum())} of {result.size} points, e.g. "
                             f"{result.ravel()[i]} at (x, y, z) = {point}")
        return result

    def _value(self, node, values):
        if isinstance(node, ast.Constant):
            return np.float64(node.value)
        if isinstance(node, ast.Name):
            return values[node.id]
        if isinstance(node, ast.UnaryOp):
            return UNARY[type(node.op)](self._value(node.operand, values))
        if isinstance(node, ast.BinOp):
            return BINARY[type(node.op)](self._value(node.left, values),
                                         self._value(node.right, values))
        if isinstance(node, ast.Compare):
            left, result = self._value(node.left, values), np.float64(1.0)
            for op, comparator in zip(node.ops, node.comparators):
                right = self._value(comparator, values)
                result = result * COMPARE[type(op)](left, right)
                left = right
            return np.asarray(result, dtype=float)
        if isinstance(node, ast.Call):
            function = FUNCTIONS[node.func.id][0]
            return function(*(self._value(argument, values) for argument in node.args))
        raise AssertionError(f"unchecked node {node!r}")  # parse_formula refuses it


def _depth(tree: ast.AST) -> int:
    """How deep the expression nodes nest (iteratively: no recursion on user input)."""
    deepest, stack = 0, [(tree.body, 1)]
    while stack:
        node, depth = stack.pop()
        deepest = max(deepest, depth)
        stack.extend((child, depth + 1) for child in ast.iter_child_nodes(node)
                     if isinstance(child, ast.expr))
    return deepest


def parse_formula(text: str, key: str) -> Formula:
    """Check `text` against the whitelist (module docstring); InputError otherwise.

    key names the formula in messages, e.g. "[initial] formula[0]"; every message says
    what was refused and what is allowed.
    """
    if not isinstance(text, str):
        raise InputError(f"{key} = {text!r} has the wrong type: expected a string (a formula "
                         "of x, y, z, e.g. \"-y\")")
    where = f"{key} = {_shown(text)}"
    if len(text) > MAX_LENGTH:
        raise InputError(f"{where} is {len(text)} characters long: allowed at most "
                         f"{MAX_LENGTH}")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except (SyntaxError, ValueError, MemoryError, RecursionError) as error:
        reason = getattr(error, "msg", None) or str(error)
        raise InputError(f"{where} is not a formula ({reason}); {ALLOWED}") from None
    depth = _depth(tree)
    if depth > MAX_DEPTH:
        raise InputError(f"{where} nests {depth} levels deep (each operator and call is a "
                         f"level): allowed at most {MAX_DEPTH}")

    def refuse(what: str):
        raise InputError(f"{where}: {what} is not allowed; {ALLOWED}")

    def operator(op) -> str:
        return CONSTRUCTS.get(type(op), type(op).__name__)

    def segment(node) -> str:
        return _shown(ast.get_source_segment(text.strip(), node) or type(node).__name__, 60)

    called = set()  # the Name nodes that are the function of a call
    for node in ast.walk(tree.body):
        if isinstance(node, ast.Constant):
            value = node.value
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                kind = {str: "string", bytes: "bytes", complex: "complex number"}.get(
                    type(value), type(value).__name__)
                refuse(f"the {kind} {segment(node)}")
            try:
                finite = math.isfinite(float(value))
            except OverflowError:
                finite = False
            if not finite:
                refuse(f"the number {segment(node)} (not a finite float)")
        elif isinstance(node, ast.Name):
            if id(node) in called:
                continue
            if node.id in FUNCTIONS:
                refuse(f"the function {node.id} without a call (write {node.id}(...))")
            if node.id not in VARIABLES and node.id not in CONSTANTS:
                refuse(f"the name {node.id!r}")
        elif isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name):
                construct = CONSTRUCTS.get(type(node.func))
                refuse(f"{construct} {segment(node.func)}" if construct else
                       f"calling {segment(node.func)} (only the functions below, by name)")
            name = node.func.id
            if name not in FUNCTIONS:
                refuse(f"calling the variable {name!r}" if name in VARIABLES or name in CONSTANTS
                       else f"the function {name!r}")
            for keyword in node.keywords:
                refuse(f"the keyword argument {keyword.arg or '**'}= in {segment(node)}")
            for argument in node.args:
                if isinstance(argument, ast.Starred):
                    refuse(f"the starred argument {segment(argument)}")
            count = FUNCTIONS[name][1]
            if len(node.args) != count:
                refuse(f"{name} with {len(node.args)} argument(s) in {segment(node)} "
                       f"({name} takes {count})")
            called.add(id(node.func))
        elif isinstance(node, ast.UnaryOp):
            if type(node.op) not in UNARY:
                refuse(f"the operator {operator(node.op)!r} in {segment(node)}")
        elif isinstance(node, ast.BinOp):
            if type(node.op) not in BINARY:
                refuse(f"the operator {operator(node.op)!r} in {segment(node)}")
        elif isinstance(node, ast.Compare):
            for op in node.ops:
                if type(op) not in COMPARE:
                    refuse(f"the comparison {operator(op)!r} in {segment(node)}")
        elif isinstance(node, (ast.Load, ast.operator, ast.unaryop, ast.cmpop)):
            continue  # checked with their expression
        else:
            construct = CONSTRUCTS.get(type(node), type(node).__name__)
            detail = f" .{node.attr}" if isinstance(node, ast.Attribute) else ""
            refuse(f"{construct}{detail} {segment(node)}")
    return Formula(text, key, tree)
