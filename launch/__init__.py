"""Running bcsr: the command line, the in-process runner, pictures and benchmarks."""
