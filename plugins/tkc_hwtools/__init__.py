"""Hardware tools: the `tkc demo`, `tkc calibrate` and `tkc record` subcommands."""
