"""Identifier field types of the messages: every identifier a message carries can reach a key, so each
passes ``keys.validate_id`` when it is decoded (1-64 characters of ``A-Z a-z 0-9 _ - .``; no wildcard).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Annotated

from pydantic import AfterValidator

from placectl.errors import InputError
from placectl.schemas.keys import validate_id


def id_checker(what: str) -> Callable[[str], str]:
    """The validator of an identifier field: ``validate_id(value, what=what)``, refusals as ValueError."""

    def check(value: str) -> str:
        try:
            return validate_id(value, what=what)
        except InputError as err:  # pydantic reports ValueErrors as validation errors, not other exceptions
            raise ValueError(str(err)) from None

    return check


JobId = Annotated[str, AfterValidator(id_checker("job id"))]
JobKey = Annotated[str, AfterValidator(id_checker("job key"))]
ClientId = Annotated[str, AfterValidator(id_checker("client id"))]
LearnerId = Annotated[str, AfterValidator(id_checker("learner id"))]
WorkerId = Annotated[str, AfterValidator(id_checker("worker id"))]
