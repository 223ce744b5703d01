"""`platform` subcommands provided by the Death Star plugin (simulate, simulate-sweep, track)."""
