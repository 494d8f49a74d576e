"""report.json's error statement (gi.bake.post.error_summary): never swamped by black texels
(issue 30: a few near-black texels made a real scene's mean 3.4e19), with the closed forms of
made-up texels as the oracle."""

import numpy as np

from gi.bake.post import DARK_SHARE, error_summary
from gi.core.color import LUMINANCE


def grey(e: np.ndarray) -> np.ndarray:
    """(T, 3) grey irradiance of luminance e (the weights sum to 1)."""
    return np.repeat(np.asarray(e, float)[:, None], 3, axis=1) / LUMINANCE.sum()


def test_black_texels_do_not_swamp_the_summary():
    # 1000 lit texels at 1% relative error, 5 texels at 1e-20 with a standard error of 1e-3
    e = np.r_[np.full(1000, 2.0), np.full(5, 1e-20)]
    se = np.r_[np.full(1000, 0.02), np.full(5, 1e-3)]
    s = error_summary(grey(e), se)
    assert np.isclose(s["relative_standard_error_mean"], 0.01, rtol=1e-12)
    assert np.isclose(s["relative_standard_error_median"], 0.01, rtol=1e-12)
    assert np.isclose(s["relative_standard_error_p95"], 0.01, rtol=1e-12)
    # sum of standard errors over the sum of E: (20 + 0.005) / 2000
    assert np.isclose(s["relative_standard_error_weighted"], 20.005 / 2000, rtol=1e-12)
    assert s["dark_texels"] == 5


def test_what_the_summary_counts():
    # half the texels at E = 1 (1% error), half at E = 3 (3%): the mean, median and p95 of
    # the per-texel relative errors, the weighted mean (0.01 + 0.09) / (1 + 3)
    e = np.r_[np.ones(500), np.full(500, 3.0)]
    se = np.r_[np.full(500, 0.01), np.full(500, 0.09)]
    s = error_summary(grey(e), se)
    assert np.isclose(s["relative_standard_error_mean"], 0.02, rtol=1e-12)
    assert np.isclose(s["relative_standard_error_median"], 0.02, rtol=1e-12)
    assert np.isclose(s["relative_standard_error_p95"], 0.03, rtol=1e-12)
    assert np.isclose(s["relative_standard_error_weighted"], 0.10 / 4, rtol=1e-12)
    assert s["dark_texels"] == 0
    # a texel just at the dark share counts, one just under it does not
    mean = (1000 * 1.0 + 2 * 0.0) / 1002
    edge = np.r_[np.ones(1000), DARK_SHARE * mean * 1.001, DARK_SHARE * mean * 0.5]
    assert error_summary(grey(edge), np.zeros(1002))["dark_texels"] == 1


def test_an_all_black_bake_reports_zeros():
    s = error_summary(np.zeros((4, 3)), np.zeros(4))
    assert s["relative_standard_error_mean"] == 0 and s["dark_texels"] == 4
    assert s["relative_standard_error_weighted"] == 0
