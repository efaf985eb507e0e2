"""The one exception type for bad user input.

Raised with a message that names the file, element or config key at fault. The apps print such
errors as one or two lines (no traceback) and exit non-zero; anything else is a bug and keeps its
traceback.
"""

from __future__ import annotations


class InputError(ValueError):
    """Bad input from the user: a file, an OSM element, a config key. The message says which."""
