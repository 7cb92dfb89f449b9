"""Studies on generated code: trajectories, the seed study, CasADi optimisation, workspace maps."""
