"""Co-simulation master, scenarios, sweeps, Taguchi tuning and exports of the AUV toolkit."""
