"""Base of every controller and scheduler parameter set (and of the engine's schema): strict, frozen, finite.

A frozen pydantic model that forbids unknown keys, refuses NaN and ±inf in every float,
and refuses a boolean where a number is expected (YAML's ``steps: true`` is not one
step). The scenario schema embeds these models directly, so a parameter has one
definition, one default and one validation.
"""

import types
import typing

from pydantic import BaseModel, ConfigDict, model_validator


def _number_not_bool(annotation) -> bool:
    """Whether a field of this annotation takes numbers but no booleans."""
    seen, todo = set(), [annotation]
    while todo:
        a = todo.pop()
        if a in (int, float, bool):
            seen.add(a)
        todo.extend(typing.get_args(a) if (typing.get_origin(a) is not None or isinstance(a, types.UnionType)) else ())
    return bool(seen & {int, float}) and bool not in seen


class Params(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    @model_validator(mode="before")
    @classmethod
    def _no_bool_for_a_number(cls, data):
        if isinstance(data, dict):
            for name, value in data.items():
                field = cls.model_fields.get(name) if isinstance(value, bool) else None
                if field is not None and _number_not_bool(field.annotation):
                    raise ValueError(f"{name}: expected a number, got a boolean ({value})")
        return data
