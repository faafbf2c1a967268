"""``--quick``: reduced budgets for a fast first look at a design (minutes instead of the paper's budgets).

Each override names a documented parameter (pg_core/params.py); everything else keeps its value.
"""

QUICK_OVERRIDES: dict[str, float | int] = {
    "grasp.n_points": 500,  # paper: 1000
    "grasp.n_candidates": 1500,  # paper: 3000
    "traj.population": 2000,  # paper: 10000
    "traj.max_evals": 60000,  # default 300000
    "traj.max_time": 120.0,  # s per candidate
    "traj.successes": 1,  # paper: 3
    "topopt.voxel": 0.003,  # paper: 0.002 m
    "topopt.iterations": 25,  # paper: 50
    "verify.surface_samples": 5000,
    "sim.trials": 1,  # default 10: the placement as designed only
    "sim.tilt_rate": 2.0,  # rad/s, default 0.5
}
