"""Reading a TOML file in Python with the C++ loaders' bounds.

The C++ loaders (scenarios, gains) read bounded and check the text before
they parse it (``freewrist/config/toml_text.hpp``); what Python reads with
``tomllib`` (raw scenario data to derive variants from, sweep specs) goes
through :func:`read_toml`, which reads with the same C++ code
(``_core.read_toml_file``): a regular file of at most 1 MiB, a path without
NUL bytes, UTF-8 text, nesting at most ``MAX_TOML_NESTING`` deep, dotted keys
of at most ``MAX_TOML_KEY_PARTS`` parts. Each failure is the caller's error
type ``(file, field, reason)``, field ``(file)`` or ``(syntax)``: never an
``OSError``, a ``UnicodeDecodeError``, a ``RecursionError``, a read of
``/dev/zero`` without end or a dotted key that ``tomllib`` takes minutes over.
"""

from __future__ import annotations

import tomllib

from . import _core as core

MAX_TOML_NESTING = core.MAX_TOML_NESTING
MAX_TOML_KEY_PARTS = core.MAX_TOML_KEY_PARTS


def read_toml(path, what: str, error=core.ConfigFileError) -> dict:
    """The file at path parsed by ``tomllib``, or ``error(file, field, reason)`` raised ("what" names the file's role)."""
    try:
        text = core.read_toml_file(str(path), what)
    except core.ConfigFileError as e:
        if error is core.ConfigFileError:
            raise
        raise error(e.file, e.field, e.reason) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise error(str(path), "(syntax)", str(e)) from None


__all__ = ["MAX_TOML_KEY_PARTS", "MAX_TOML_NESTING", "read_toml"]
