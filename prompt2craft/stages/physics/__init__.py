"""The physics stage: the MuJoCo model of an assembly, its settings, simulation, function tests
and offscreen renders (each module imported on use; this package imports nothing)."""
