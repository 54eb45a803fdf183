"""Base of every v2x parameter set: a frozen pydantic model that forbids unknown keys.

The v2x package may not import `controllers` (nor the reverse), so it holds this one copy of
`controllers.params.Params`'s configuration; a test keeps the two identical.
"""

from pydantic import BaseModel, ConfigDict


class Params(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
