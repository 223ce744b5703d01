"""CLI subcommands of the analysis layer (registered through motorlab.commands entry points)."""
