"""The published numbers of Hayashibe & Shimoda (2014), as printed, for comparison.

These are the paper's data, used only to print beside our results and to set
test bands; nothing here is a result of ours.
"""

from __future__ import annotations

TABLE1_TIMES = (4.0, 10.0, 14.0, 20.0, 40.0, 70.0)

#: Table 1. Per load [kg] and time [s]: PD (error [m], energy [J]); tacit
#: ((error, var), (energy, var), (FF, var), (FB, var)); high-gain PD (error, energy).
TABLE1: dict[float, dict[float, dict[str, tuple]]] = {
    0.0: {
        4.0: {
            "pd": (0.108, 16.44),
            "tacit": ((0.079, 0.0596), (15.71, 15.78), (5.42, 2.82), (10.33, 18.84)),
            "high_gain_pd": (0.030, 19.51),
        },
        10.0: {
            "pd": (0.107, 15.12),
            "tacit": ((0.043, 0.0078), (15.11, 0.14), (10.35, 1.33), (4.95, 1.15)),
            "high_gain_pd": (0.030, 17.93),
        },
        14.0: {
            "pd": (0.107, 14.99),
            "tacit": ((0.033, 0.0041), (15.68, 0.18), (12.60, 0.95), (3.31, 0.75)),
            "high_gain_pd": (0.030, 17.92),
        },
        20.0: {
            "pd": (0.107, 15.07),
            "tacit": ((0.027, 0.0014), (15.61, 0.06), (13.98, 0.30), (2.15, 0.26)),
            "high_gain_pd": (0.030, 17.92),
        },
        40.0: {
            "pd": (0.107, 15.06),
            "tacit": ((0.023, 0.0002), (15.25, 0.03), (14.61, 0.01), (1.87, 0.01)),
            "high_gain_pd": (0.030, 17.92),
        },
        70.0: {
            "pd": (0.107, 15.06),
            "tacit": ((0.022, 0.0), (15.05, 0.01), (14.41, 0.01), (1.82, 0.0)),
            "high_gain_pd": (0.030, 17.92),
        },
    },
    0.5: {
        4.0: {
            "pd": (0.174, 55.80),
            "tacit": ((0.147, 0.0411), (45.43, 9.99), (14.33, 8.56), (32.17, 18.17)),
            "high_gain_pd": (0.048, 36.19),
        },
        10.0: {
            "pd": (0.164, 29.01),
            "tacit": ((0.077, 0.0169), (21.08, 0.57), (13.92, 1.77), (7.56, 2.55)),
            "high_gain_pd": (0.047, 31.20),
        },
        14.0: {
            "pd": (0.163, 26.62),
            "tacit": ((0.066, 0.0042), (22.25, 1.18), (17.14, 1.80), (6.61, 0.03)),
            "high_gain_pd": (0.047, 31.20),
        },
        20.0: {
            "pd": (0.162, 26.20),
            "tacit": ((0.059, 0.0027), (20.10, 1.10), (16.87, 0.19), (4.63, 0.56)),
            "high_gain_pd": (0.047, 31.20),
        },
        40.0: {
            "pd": (0.162, 26.32),
            "tacit": ((0.049, 0.0008), (23.71, 0.16), (22.61, 0.17), (4.11, 0.04)),
            "high_gain_pd": (0.047, 31.20),
        },
        70.0: {
            "pd": (0.162, 26.32),
            "tacit": ((0.045, 0.0001), (23.20, 0.02), (22.30, 0.01), (3.85, 0.01)),
            "high_gain_pd": (0.047, 31.20),
        },
    },
}

#: Table 2, model-based optimisation: load [kg] -> (error [m], energy [J]).
TABLE2 = {0.0: (0.019, 16.51), 0.5: (0.019, 22.65)}

#: Discussion: FB share falls to about 12 % / 16 %, FF share rises to about 95 % / 96 %.
FINAL_SHARES = {0.0: {"fb": 0.12, "ff": 0.95}, 0.5: {"fb": 0.16, "ff": 0.96}}
