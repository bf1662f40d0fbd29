"""The command line's exit codes: 0 ok, 2 bad input, 1 internal."""

EXIT_OK, EXIT_INTERNAL, EXIT_INPUT = 0, 1, 2
