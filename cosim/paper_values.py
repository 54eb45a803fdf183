"""The paper's published numbers (docs/paper.tex), the reference column of `cosim reproduce`.

Values are (mean, std) where the paper gives a spread, else (value, None).
"""

from __future__ import annotations

TABLE2 = {  # nominal task: RMSE, max|e_y|, mean|delta|, e_y(T) (order of magnitude)
    "pid": {"rmse_ey": (0.0319, None), "max_abs_ey": (0.250, None), "mean_abs_delta": (0.00279, None),
            "final_ey": 1e-14},
    "mpc": {"rmse_ey": (0.0283, None), "max_abs_ey": (0.2375, None), "mean_abs_delta": (0.00155, None),
            "final_ey": 1e-37},
    "sac": {"rmse_ey": (0.0167, 0.0006), "max_abs_ey": (0.2375, None), "mean_abs_delta": (0.00302, 0.0002),
            "final_ey": 4e-3},
    "hybrid": {"rmse_ey": (0.0171, 0.0006), "max_abs_ey": (0.2375, None), "mean_abs_delta": (0.00290, 0.0002),
               "final_ey": 4e-3},
}

TABLE3 = {  # lambda: RMSE (mean, std), max|e_y|, mean|delta|, J
    1: ((0.02018, 0.00041), 0.2375, 0.00232, 0.14009),
    2: ((0.01876, 0.00047), 0.2375, 0.00253, 0.13878),
    3: ((0.01818, 0.00051), 0.2375, 0.00264, 0.13825),
    5: ((0.01767, 0.00056), 0.2375, 0.00274, 0.13779),
    8: ((0.01731, 0.00060), 0.2375, 0.00285, 0.13749),
    10: ((0.01719, 0.00060), 0.2375, 0.00288, 0.13738),
    12: ((0.01711, 0.00060), 0.2375, 0.00290, 0.13731),
    15: ((0.01702, 0.00059), 0.2375, 0.00293, 0.13724),
}

TABLE4 = {  # case: controller -> RMSE (mean, std)
    "case_a": {"pid": (0.0522, None), "mpc": (0.0502, None), "sac": (0.0340, 0.0006), "hybrid": (0.0347, 0.0006)},
    "case_b": {"pid": (0.0446, None), "mpc": (0.0402, None), "sac": (0.0227, 0.0005), "hybrid": (0.0234, 0.0005)},
    "case_c": {"pid": (0.0318, None), "mpc": (0.0282, None), "sac": (0.0167, 0.0006), "hybrid": (0.0171, 0.0006)},
    "case_d": {"pid": (0.0363, None), "mpc": (0.0300, None), "sac": (0.0179, 0.0005), "hybrid": (0.0183, 0.0005)},
}

TABLE5 = {  # controller -> divergent of 125, RMSE (mean, std), mean max|e_y| (mean, std), over convergent runs
    "pid": (0, (0.0321, 0.0156), (0.275, 0.131)),
    "mpc": (0, (0.0276, 0.0166), (0.265, 0.141)),
    "sac": (3, (0.0176, 0.0112), (0.244, 0.142)),
    "hybrid": (3, (0.0180, 0.0115), (0.244, 0.142)),
}
TABLE5_DIVERGENT = [(3, (0.4, 0.10)), (3, (-0.4, -0.10)), (4, (-0.4, -0.10))]  # (SAC seed, (e_y0, e_psi0))

HYBRID_LAM = 12.0
LAMS = (1, 2, 3, 5, 8, 10, 12, 15)
