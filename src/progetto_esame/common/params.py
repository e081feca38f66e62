"""One parameter policy for every node: a dataclass of defaults, ``validate()``, one reader.

Each node's parameters are one dataclass whose field defaults are the report's values
and whose ``validate()`` raises :class:`ParamError` naming the parameter, its value and
the allowed range. :func:`fill_params` fills such a dataclass from any lookup (the
nodes pass rospy's private parameters, tests a dict), converting what YAML gives
(``1`` for a float field, ``2.0`` for an int field) and refusing what it cannot
convert. The node adapter (``progetto_esame.nodes.common.read_params``) ends the
node with ``logfatal`` on the error: a bad value never runs silently.
"""
import dataclasses
import math
import typing
from typing import Any, Callable, Optional, Sequence, Type, TypeVar

__all__ = ['ParamError', 'MISSING', 'fill_params', 'require_number', 'require_int',
           'require_choice']

T = TypeVar('T')


class ParamError(ValueError):
    """A parameter has a value the node cannot work with; the message names it."""


class _Missing:
    def __repr__(self) -> str:
        return 'MISSING'


#: what a lookup returns for a parameter that is not set (the default is kept)
MISSING = _Missing()


def _base_type(tp):
    """The type a field holds: ``Optional[float]`` -> float, ``'float'`` -> float."""
    if isinstance(tp, str):
        tp = {'float': float, 'int': int, 'bool': bool, 'str': str}.get(tp, tp)
    origin = typing.get_origin(tp)
    if origin is typing.Union:
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1:
            return _base_type(args[0])
    return tp


def _convert(name: str, tp, value: Any) -> Any:
    """``value`` as the field's type; ParamError when it is not one."""
    base = _base_type(tp)
    if value is None:
        return None
    if base is bool:
        if isinstance(value, bool):
            return value
        raise ParamError('%s must be true or false, got %r' % (name, value))
    if base is int:
        if isinstance(value, bool):
            raise ParamError('%s must be an integer, got %r' % (name, value))
        if isinstance(value, float) and value.is_integer():
            return int(value)
        if isinstance(value, int):
            return value
        raise ParamError('%s must be an integer, got %r' % (name, value))
    if base is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParamError('%s must be a number, got %r' % (name, value))
        return float(value)
    if base is str:
        if not isinstance(value, str):
            raise ParamError('%s must be a string, got %r' % (name, value))
        return value
    return value        # lists, dicts: the dataclass's validate() checks them


def fill_params(cls: Type[T], lookup: Callable[[str], Any], validate: bool = True) -> T:
    """An instance of the dataclass ``cls`` with every field ``lookup(name)`` gives
    (MISSING keeps the default), converted to the field's type, then validated."""
    hints = typing.get_type_hints(cls)
    values = {}
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        v = lookup(f.name)
        if v is MISSING:
            continue
        values[f.name] = _convert(f.name, hints.get(f.name, f.type), v)
    obj = cls(**values)
    if validate and hasattr(obj, 'validate'):
        out = obj.validate()
        if out is not None:
            obj = out
    return obj


def require_number(obj: Any, name: str, lo: Optional[float] = None, hi: Optional[float] = None,
                   lo_open: bool = False, hi_open: bool = False,
                   allow_none: bool = False) -> None:
    """ParamError unless ``obj.name`` is a finite number in the given range."""
    v = getattr(obj, name)
    if v is None and allow_none:
        return
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    if ok and lo is not None:
        ok = v > lo if lo_open else v >= lo
    if ok and hi is not None:
        ok = v < hi if hi_open else v <= hi
    if not ok:
        lo_s = '' if lo is None else ('%s %g' % ('>' if lo_open else '>=', lo))
        hi_s = '' if hi is None else ('%s %g' % ('<' if hi_open else '<=', hi))
        rng = ' and '.join(s for s in (lo_s, hi_s) if s)
        raise ParamError('%s must be a finite number%s, got %r'
                         % (name, (' ' + rng) if rng else '', v))


def require_int(obj: Any, name: str, lo: Optional[int] = None, hi: Optional[int] = None) -> None:
    """ParamError unless ``obj.name`` is an integer in [lo, hi]."""
    v = getattr(obj, name)
    ok = isinstance(v, int) and not isinstance(v, bool)
    if ok and lo is not None:
        ok = v >= lo
    if ok and hi is not None:
        ok = v <= hi
    if not ok:
        rng = ' and '.join(s for s in (('>= %d' % lo) if lo is not None else '',
                                        ('<= %d' % hi) if hi is not None else '') if s)
        raise ParamError('%s must be an integer%s, got %r' % (name, (' ' + rng) if rng else '', v))


def require_choice(obj: Any, name: str, choices: Sequence[Any]) -> None:
    """ParamError unless ``obj.name`` is one of ``choices``."""
    v = getattr(obj, name)
    if v not in choices:
        raise ParamError('%s must be one of %s, got %r' % (name, ', '.join(map(repr, choices)), v))
