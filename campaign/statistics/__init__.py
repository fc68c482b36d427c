"""Campaign statistics: pure functions over arrays, plus a thin layer over the store.

Data convention: per-case extrema of shape ``(n_cases,)`` or ``(n_cases, n_items)``, cases
in case-id order, NaN = missing case. Bad data never raises: the affected item is NaN and
a message is added to the result's ``warnings``. Methods and references:
``docs/statistics.md``.
"""

from .bivariate import (CombinedPeakStatistics, combined_peak_statistics, ellipse_matrix, ellipse_points,
                        ellipse_probability, ellipse_radius, inside_ellipse, max_norm_on_ellipse, mean_cov,
                        tangent_point)
from .combination import (TitanCombination, combine_independent, dispersion_factor, equivalent_axial_load,
                          sigma_from_three_sigma, titan_combination, titan_total_moment)
from .convergence import (ConvergenceTable, EarlyStop, checkpoints, convergence_table, early_stop_index,
                          monitor_bounds)
from .extrema import ExtremaSummary, item_extremes, moments
from .fits import (FAMILIES, FitResult, choose_fit, chosen_quantile, fit_all, fit_family, fit_maxima_minima)
from .sensitivity import Drivers, prcc_matrix, spearman_matrix, top_drivers
from .tolerance import (CONFIDENCE_DEFAULT, FIT_BOUND_METHODS, P_DEFAULT, BootstrapInterval, Bound,
                        bootstrap_quantile_ci, fit_tolerance_bound, fitted_family_bound, lognormal_bound,
                        min_cases_for_max, normal_bound, order_statistic_bound, order_statistic_rank,
                        pivot_factor, tolerance_bound, tolerance_factor, two_sided_confidence)

__all__ = [name for name in dir() if not name.startswith("_")]
