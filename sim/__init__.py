"""MuJoCo model of Daisy, terrains and the simulated drivers, installed as `daisy_runtime.sim`."""
