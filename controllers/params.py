"""Base of every controller and scheduler parameter set: a frozen pydantic model that forbids unknown keys.

The scenario schema embeds these models directly, so a parameter has one
definition, one default and one validation.
"""

from pydantic import BaseModel, ConfigDict


class Params(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
