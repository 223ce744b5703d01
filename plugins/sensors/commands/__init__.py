"""CLI subcommands of the sensors plugin (`detect`, `calibrate`, `selftest`)."""
