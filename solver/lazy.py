"""A value computed on first use and kept on the instance: ``functools.cached_property`` without the lock.

Python 3.11's cached_property takes one lock per property (shared by every instance of the class) on each first
use; 3.12 dropped it because it serialized unrelated instances. The values kept here are functions of the frozen
instance alone, so two threads that compute one at the same moment store the same value. A grasp's answer reads
dozens of them, and the lock cost about a microsecond each.
"""

from __future__ import annotations

from typing import Any, Callable


class cached_property:  # noqa: N801 - named as the functools descriptor it replaces
    """Non-data descriptor: the first read calls ``function(instance)`` and stores the result in the instance's
    ``__dict__``, where every later read finds it without calling the descriptor."""

    def __init__(self, function: Callable[[Any], Any]):
        self.function = function
        self.name = function.__name__
        self.__doc__ = function.__doc__

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, instance: Any, owner: type | None = None) -> Any:
        if instance is None:
            return self
        value = instance.__dict__[self.name] = self.function(instance)
        return value
