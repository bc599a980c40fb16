"""Small helpers for messages a user reads."""


def plural(count: int, noun: str, plural_form: str | None = None) -> str:
    """'1 wire', '2 wires' (``plural_form`` for irregular nouns)."""
    return f"{count} {noun if count == 1 else (plural_form or noun + 's')}"
