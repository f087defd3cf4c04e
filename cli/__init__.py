"""The ``ailo`` command line: a thin typer shell over :mod:`stages`."""
