"""Pipeline stages: each a function ``(input paths, params) -> artifacts`` that the CLI and DVC call."""
