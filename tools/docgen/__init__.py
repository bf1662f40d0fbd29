"""Writers of the generated documentation pages under docs/reference/ (run ``tools/gen_docs.py``)."""


class GenerationError(Exception):
    """A page cannot be generated (benchbin not installed, a plugin that does not load); the message says why."""
