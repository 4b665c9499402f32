"""The property test's machinery: what each argument of the public API takes, its bad
values and its valid ones, and one run of a public call with one argument replaced.

An argument is described by a :class:`Kind` (a number with bounds, a vector of a given
length, a matrix, a name among choices, an instance of a type, ...). Each kind gives two
hypothesis strategies: ``bad`` (values the argument must refuse: wrong types, wrong
shapes, NaN/inf, unknown names, values out of range) and ``good`` (values it must
accept). A :class:`Case` is one public call with valid keyword arguments and, for each
argument under test, its kind, the :class:`~usm_qp.errors.UsmQpError` subclass a bad
value must raise and the word its message must contain (the argument's name as the
user reads it). :func:`check` runs one case with one argument replaced and asserts both
ways: a bad value is refused with that category naming that argument, a good value is
accepted. :data:`TALLY` counts the cases tried (tests/conftest.py prints it).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from hypothesis import strategies as st

from usm_qp.errors import UsmQpError

TALLY: Counter = Counter()  # tried / refused / valid, and refusals per category


class Opaque:
    """An object of no type any argument takes."""

    def __repr__(self) -> str:
        return "Opaque()"


RAGGED = [[1.0, 2.0], [3.0]]
JUNK = (None, "nope", b"x", {"a": 1}, Opaque(), 1 + 2j, RAGGED, np.array(["a", "b"]))


def _junk(optional: bool, extra: Sequence = ()) -> list:
    return [v for v in JUNK if not (optional and v is None)] + list(extra)


@dataclass(frozen=True)
class Kind:
    """What one argument takes: strategies of values it refuses and values it accepts;
    ``listed``: the fixed bad values among ``bad``, each of which is also tried once."""

    bad: st.SearchStrategy
    good: st.SearchStrategy
    listed: tuple = ()


def _below(bound: float, inclusive: bool) -> st.SearchStrategy:
    """Numbers below ``bound`` (and ``bound`` itself when ``inclusive``)."""
    return st.floats(max_value=bound, exclude_max=not inclusive, allow_nan=False,
                     allow_infinity=False, min_value=bound - 1e6)


def _above(bound: float, inclusive: bool) -> st.SearchStrategy:
    """Numbers above ``bound`` (and ``bound`` itself when ``inclusive``)."""
    return st.floats(min_value=bound, exclude_min=not inclusive, allow_nan=False,
                     allow_infinity=False, max_value=bound + 1e6)


def _range_breakers(gt, ge, lt, le) -> list[st.SearchStrategy]:
    """Strategies of numbers that break each bound given (x > gt, x >= ge, ...)."""
    out = []
    if gt is not None:
        out.append(_below(gt, inclusive=True))
    if ge is not None:
        out.append(_below(ge, inclusive=False))
    if lt is not None:
        out.append(_above(lt, inclusive=True))
    if le is not None:
        out.append(_above(le, inclusive=False))
    return out


def number(lo: float, hi: float, *, gt=None, ge=None, lt=None, le=None,
           optional: bool = False, inf_ok: bool = False) -> Kind:
    """A real number; valid ones drawn from [lo, hi] (within the bounds)."""
    fixed = _junk(optional, [True, False, "1.0", [1.0], np.array([1.0]), math.nan])
    if not inf_ok:
        fixed += [math.inf, -math.inf]
    bad = st.one_of(st.sampled_from(fixed), *_range_breakers(gt, ge, lt, le))
    good = st.floats(lo, hi, allow_nan=False)
    good = st.one_of(good, good.map(np.float64))
    return Kind(bad, st.one_of(good, st.just(None)) if optional else good, tuple(fixed))


def integer(lo: int, hi: int, *, ge=None, lt=None, optional: bool = False) -> Kind:
    """An integer (not a bool, not a float); valid ones drawn from [lo, hi]."""
    fixed = _junk(optional, [True, False, 1.5, 2.0, "1", [1], math.nan, math.inf])
    breakers = []
    if ge is not None:
        breakers.append(st.integers(ge - 10**6, ge - 1))
    if lt is not None:
        breakers.append(st.integers(lt, lt + 10**6))
    good = st.integers(lo, hi)
    good = st.one_of(good, good.map(np.int64))
    return Kind(st.one_of(st.sampled_from(fixed), *breakers),
                st.one_of(good, st.just(None)) if optional else good, tuple(fixed))


def flag(optional: bool = False) -> Kind:
    """True or False (no 0/1, no strings)."""
    fixed = _junk(optional, [0, 1, 1.0, "true", "false", [True]])
    good = st.sampled_from([True, False] + ([None] if optional else []))
    return Kind(st.sampled_from(fixed), good, tuple(fixed))


def choice(options: Sequence[str], *, optional: bool = False) -> Kind:
    """One name of ``options`` (modes, frames, solvers, geometries)."""
    options = list(options)
    fixed = _junk(optional, [1, True, "", "no_such_name", options[0] + " ", [options[0]]])
    if options[0].upper() != options[0]:
        fixed.append(options[0].upper())
    fixed = [v for v in fixed if not (isinstance(v, str) and v in options)]
    text = st.text(st.characters(min_codepoint=33, max_codepoint=126), min_size=1,
                   max_size=12).filter(lambda s: s not in options)
    good = st.sampled_from(options + ([None] if optional else []))
    return Kind(st.one_of(st.sampled_from(fixed), text), good, tuple(fixed))


def name(optional: bool = False) -> Kind:
    """A non-empty string (a task's or a back-end's own name)."""
    fixed = _junk(optional, ["", 1, True, ["a"]])
    fixed = [v for v in fixed if not isinstance(v, str) or not v]
    good = st.text(st.characters(min_codepoint=97, max_codepoint=122), min_size=1,
                   max_size=10)
    return Kind(st.sampled_from(fixed), st.one_of(good, st.just(None)) if optional else good,
                tuple(fixed))


def _entries(ge=None, gt=None, le=None, lo: float = -10.0, hi: float = 10.0):
    lo = max(lo, gt if gt is not None else -math.inf, ge if ge is not None else -math.inf)
    hi = min(hi, le if le is not None else math.inf)
    return st.floats(lo, hi, allow_nan=False, exclude_min=gt is not None and lo == gt)


def _with_bad_entry(dim: int, entry: st.SearchStrategy, bad_entry: st.SearchStrategy):
    """Vectors of length ``dim`` with one entry replaced by a bad one."""
    return st.tuples(st.lists(entry, min_size=dim, max_size=dim), st.integers(0, dim - 1),
                     bad_entry).map(lambda t: np.array([*t[0][:t[1]], t[2], *t[0][t[1] + 1:]]))


def vector(dim: int, *, ge=None, gt=None, le=None, lo: float = -10.0, hi: float = 10.0,
           broadcast: bool = False, optional: bool = False, inf_ok: bool = False,
           values: bool = True, any_length: bool = False, extra_bad: Sequence = ()) -> Kind:
    """A vector of ``dim`` real numbers (a list or an array); ``broadcast``: one number
    stands for all; ``ge``/``gt``/``le`` bound every entry. ``values`` False: the call
    checks shapes and types only (its values are checked later, e.g. per tick);
    ``any_length``: any length >= 1 is valid (checked against something else later)."""
    entry = _entries(ge, gt, le, lo, hi)
    fixed = _junk(optional, [True, "1.0", np.zeros((2, 2, 2)), np.zeros((dim, 1)), [],
                             np.ones(dim, dtype=bool), *extra_bad])
    if not any_length:
        fixed += [np.ones(dim + 1)] + ([np.ones(dim - 1)] if dim > 1 else [])
    if not broadcast and not any_length:
        fixed.append(1.0)
    breakers = []
    if values:
        fixed.append(np.full(dim, math.nan))
        if not inf_ok:
            fixed.append(np.full(dim, math.inf))
        breakers = [_with_bad_entry(dim, entry, b) for b in _range_breakers(gt, ge, None, le)]
        breakers.append(_with_bad_entry(dim, entry, st.sampled_from(
            [math.nan] + ([] if inf_ok else [math.inf, -math.inf]))))
    good = st.lists(entry, min_size=1 if any_length else dim, max_size=dim + 2 * any_length)
    good = st.one_of(good, good.map(np.array))
    if broadcast:
        good = st.one_of(good, entry)
    return Kind(st.one_of(st.sampled_from(fixed), *breakers),
                st.one_of(good, st.just(None)) if optional else good, tuple(fixed))


def matrix(rows: int, cols: int, *, optional: bool = False, good=None, values: bool = True,
           any_cols: bool = False, extra_bad: Sequence = ()) -> Kind:
    """A ``rows`` x ``cols`` real matrix; valid ones from ``good`` (default: any finite);
    ``values`` False: the call checks shapes and types only; ``any_cols``: any number of
    columns >= 1 is valid (the width is checked against something else later)."""
    fixed = _junk(optional, [True, 1.0, np.zeros(rows * cols), np.zeros((rows, cols, 1)),
                             np.zeros((rows + 1, cols)), np.zeros((0, cols)),
                             [[1.0] * cols, [2.0]], np.ones((rows, cols), dtype=bool),
                             *extra_bad])
    if not any_cols:
        fixed.append(np.zeros((rows, cols + 1)))
    if values:
        fixed += [np.full((rows, cols), math.nan), np.full((rows, cols), math.inf)]
    if good is None:
        entries = st.floats(-10.0, 10.0, allow_nan=False)
        good = st.lists(st.lists(entries, min_size=cols, max_size=cols), min_size=rows,
                        max_size=rows).map(np.array)
    return Kind(st.sampled_from(fixed), st.one_of(good, st.just(None)) if optional else good,
                tuple(fixed))


def instance(*good: object, optional: bool = False, extra_bad: Sequence = ()) -> Kind:
    """One of the objects ``good`` (a robot, a resolution, a path, ...); anything else
    (junk, numbers, strings, ``extra_bad``: objects of the wrong type) is refused."""
    fixed = _junk(optional, [1, 1.5, True, "x", [], *extra_bad])
    values = list(good) + ([None] if optional else [])
    return Kind(st.sampled_from(fixed), st.sampled_from(values), tuple(fixed))


def fixed(bad: Sequence, good: Sequence) -> Kind:
    """Listed bad and good values (names, files, nests a strategy cannot describe)."""
    return Kind(st.sampled_from(list(bad)), st.sampled_from(list(good)), tuple(bad))


@dataclass(frozen=True)
class Arg:
    """An argument under test: its kind, the category a bad value raises, and the word
    its message must contain (default: the argument's name)."""

    kind: Kind
    error: type[UsmQpError] | tuple[type[UsmQpError], ...]
    word: str | tuple[str, ...] | None = None

    def named(self, argument: str, value, message: str) -> bool:
        """Whether ``message`` contains the word (any of them; ``"{value}"`` stands for
        the bad value itself, ``"{name}"`` for its last part when it is a path: a file
        named in the message), case-sensitive."""
        words = self.word or argument
        words = (words,) if isinstance(words, str) else words
        file_name = Path(value).name if isinstance(value, str | Path) and value else "\0"
        return any(w.replace("{value}", str(value)).replace("{name}", file_name) in message
                   for w in words)


class Fresh:
    """A keyword argument built anew for every call (an object a call may change)."""

    def __init__(self, make: Callable):
        self.make = make


@dataclass(frozen=True)
class Case:
    """A public call ``call(**valid)``; ``args`` maps the arguments under test to their
    :class:`Arg`. ``name`` is the public name it covers (``Robot.jacobian``); ``examples``
    the hypothesis examples per argument (fewer for slow calls)."""

    name: str
    call: Callable
    valid: dict
    args: dict[str, Arg]
    examples: int = 30
    known: dict[str, str] = field(default_factory=dict)  # argument -> a known failure

    def run(self, argument: str, value):
        kwargs = {k: v.make() if isinstance(v, Fresh) else v for k, v in self.valid.items()}
        kwargs[argument] = value
        return self.call(**kwargs)


def pairs(cases: Sequence[Case]) -> list:
    """(case, argument) pairs, for pytest's parametrize (ids ``Case.argument``); a known
    failure (in a module being reworked elsewhere) is a strict xfail, so that its fix
    shows as an unexpected pass that removes the mark."""
    import pytest

    return [pytest.param(case, argument, id=f"{case.name}.{argument}",
                         marks=[pytest.mark.xfail(strict=True, reason=case.known[argument])]
                         if argument in case.known else [])
            for case in cases for argument in case.args]


def check(case: Case, argument: str, data) -> None:
    """Draw a bad or a good value for ``argument`` and check the call both ways."""
    arg = case.args[argument]
    bad = data.draw(st.booleans(), label="bad")
    check_value(case, argument, data.draw(arg.kind.bad if bad else arg.kind.good,
                                          label=argument), bad)


def check_value(case: Case, argument: str, value, bad: bool) -> None:
    """Call ``case`` with ``argument=value``: refused as the table says if ``bad``,
    accepted if not."""
    arg = case.args[argument]
    TALLY["tried"] += 1
    where = f"{case.name}({argument}={value!r})"
    try:
        case.run(argument, value)
    except UsmQpError as e:
        if not bad:
            raise AssertionError(f"{where}: a valid value was refused: "
                                 f"{type(e).__name__}: {e}") from e
        if not isinstance(e, arg.error):
            expected = arg.error if isinstance(arg.error, tuple) else (arg.error,)
            raise AssertionError(f"{where}: {type(e).__name__} ({e}), expected "
                                 f"{' or '.join(c.__name__ for c in expected)}") from e
        if not arg.named(argument, value, str(e)):
            raise AssertionError(f"{where}: the message does not name "
                                 f"{arg.word or argument!r}: {e}") from e
        TALLY["refused"] += 1
        TALLY[f"refused:{type(e).__name__}"] += 1
    except Exception as e:  # noqa: BLE001 - any other exception is what this test finds
        raise AssertionError(f"{where} raised {type(e).__name__}: {e}") from e
    else:
        if bad:
            raise AssertionError(f"{where}: a bad value was accepted")
        TALLY["valid"] += 1


def property_test(cases: Sequence[Case]) -> Callable:
    """The property test over ``cases``: one pytest test per (case, argument), each a
    hypothesis run of :func:`check` (seeded: derandomized, no example database)."""
    import pytest
    from hypothesis import HealthCheck, given, settings

    @pytest.mark.parametrize(("case", "argument"), pairs(cases))
    def test_one_bad_argument_is_refused_and_named(case: Case, argument: str) -> None:
        for value in case.args[argument].kind.listed:  # every listed bad value once
            check_value(case, argument, value, bad=True)

        @settings(max_examples=case.examples, deadline=None, derandomize=True,
                  database=None, suppress_health_check=[HealthCheck.too_slow])
        @given(data=st.data())
        def run(data):
            check(case, argument, data)

        run()

    return test_one_bad_argument_is_refused_and_named
