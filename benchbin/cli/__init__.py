"""The ``benchbin`` command line."""
