"""Tools that work on the source checkout, not on an installed ``t2reward``: the server
binary as a child process (``tools.server_process``) for tests, benchmarks and scripts,
and the generator of the package's gRPC stubs (``python -m tools.stubgen``). They find
the binary under ``target/`` and the protos under ``proto/``, so they live next to those
instead of inside the wheel."""
