"""The bottom layer: errors, input checks, atomic writes, progress, seeds, cores, the work
executors and the recording's file handling. It imports nothing else of the package (see
``docs/architecture.md``)."""
