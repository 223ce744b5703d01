"""Analysis of session logs: tables, summaries, figures, reports, model-discrepancy fits."""

__all__ = ["SessionData", "load_session"]


def __getattr__(name: str):
    # Loaded on first use: the CLI imports this package to register `platform diagnose`
    # and `platform report`, and pandas (via the loader) must not slow every start-up.
    if name in __all__:
        from . import loader

        return getattr(loader, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
