"""The console's form fields, held to the JSON API's rules.

Every field is read with a length limit, and its value is checked with the same pydantic type the
API's bodies use (``formats.wire``: ``is_label``, ``is_room_id``), so a
value the API refuses with 422 the console refuses at its field, on either engine: no control
character, NUL included, reaches the database through a form.
"""

from __future__ import annotations

from starlette.datastructures import FormData, UploadFile

from formats import is_label

MAX_FIELD = 4096
"""Characters of a one-line field (a label, a number, a choice) that are read at all."""
MAX_ROOMS_FIELD = 1000 * 130
"""Characters of a token's rooms field: 1,000 room ids and their separators."""

TEXT_RULE = "at most 128 characters, no control characters"
ROOM_RULE = "letters, digits and _ . : - (at most 128), starting with a letter or digit"


def text(form: FormData, key: str, errors: dict[str, str], limit: int = MAX_FIELD) -> str:
    """A text field, stripped ('' if absent); a file or a value over ``limit`` characters is an
    error at the field."""
    raw = form.get(key)
    if raw is None:
        return ""
    if isinstance(raw, UploadFile):
        errors[key] = "a text value, not a file"
        return ""
    if len(raw) > limit:
        errors[key] = f"at most {limit:,} characters"
        return ""
    return raw.strip()


def label(form: FormData, key: str, errors: dict[str, str], *, required: bool = False) -> str:
    """A label field under the API's ``Label`` rule (and not empty, if ``required``)."""
    value = text(form, key, errors)
    if key not in errors and (not is_label(value) or (required and not value)):
        errors[key] = "1 to 128 characters, no control characters" if required else TEXT_RULE
    return value
