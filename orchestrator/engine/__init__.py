"""The co-simulation engine: FMU build, system description, fmpy master, in-process loop, runs."""
