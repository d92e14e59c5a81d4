"""Benchmarks for ``hil bench NAME``: one module each, defining
``add_arguments(parser)`` (optional) and ``run(args) -> dict`` (figures, with
the bare limit measured in the same run beside them) and ``describe(result)
-> str`` (optional human-readable table)."""
