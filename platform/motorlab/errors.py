"""Error types shared by every layer.

`BadInput` is the one exception the CLI turns into exit code 2 with a
one-paragraph message and no traceback (see docs/spec/cli.md).
"""

from __future__ import annotations


class BadInput(Exception):
    """The user gave us something we cannot use: a file, a field, an option.

    The message must name the file, the line or field, and what would be valid.
    """


class PluginError(BadInput):
    """A plugin is missing, misnamed, or does not honour its declared interface."""
