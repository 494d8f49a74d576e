"""SH irradiance environment maps (paper §4-5): the basis, the Y_lm dw tables, the L_lm projection
(eq. 6), A_lm (eq. 9) and irradiance (eq. 8), deringing windows, the `sh` job."""
