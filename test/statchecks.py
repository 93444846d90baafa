# Copyright 2026 building_vibration developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Statistical checks for stochastic output (docs/verification.md).

Welch estimates with a Hann window and 50 % overlap over K segments have
nu = 36 K^2 / (19 K - 1) equivalent degrees of freedom (Percival & Walden 1993), and
nu G_hat / G ~ chi^2_nu per bin.  A check passes when the number of tested bins outside
the (1 - alpha) band is within the binomial count expected at false-alarm probability
``p_fail``, and every tested bin lies inside a far wider band (alpha_hard).
"""

import numpy as np
import scipy.signal
import scipy.stats


def welch(x, fs, nperseg):
    """Welch PSD (Hann, 50 % overlap) and its equivalent degrees of freedom."""
    f, g = scipy.signal.welch(x, fs=fs, nperseg=nperseg, axis=0)
    k = (len(x) - nperseg) // (nperseg // 2) + 1
    return f, g, 36.0 * k ** 2 / (19.0 * k - 1.0)


def bins_in_band(f, f_lo, f_hi, spacing=2):
    """Indices of bins in [f_lo, f_hi], skipping DC and Nyquist, ``spacing`` apart."""
    idx = np.nonzero((f >= f_lo) & (f <= f_hi))[0]
    idx = idx[(idx > 0) & (idx < len(f) - 1)]
    return idx[::spacing]


def assert_psd_matches(f, estimate, target, nu, bins, *, alpha=0.01, alpha_hard=1e-7,
                       p_fail=1e-4, label=""):
    """Chi-square band per bin plus a binomial check of the fraction outside."""
    assert len(bins) >= 20, f"{label}: too few bins tested ({len(bins)})"
    ratio = estimate[bins] / target[bins]
    lo, hi = scipy.stats.chi2.ppf([alpha / 2, 1 - alpha / 2], nu) / nu
    outside = int(np.count_nonzero((ratio < lo) | (ratio > hi)))
    allowed = int(scipy.stats.binom.ppf(1 - p_fail, len(bins), alpha))
    assert outside <= allowed, (f"{label}: {outside} of {len(bins)} bins outside the "
                                f"{100 * (1 - alpha):g} % band [{lo:.3f}, {hi:.3f}] "
                                f"(allowed {allowed})")
    hard_lo, hard_hi = scipy.stats.chi2.ppf([alpha_hard / 2, 1 - alpha_hard / 2], nu) / nu
    for k, r in zip(bins, ratio):
        assert hard_lo <= r <= hard_hi, (f"{label}: bin {f[k]:.4g} Hz ratio {r:.3f} outside "
                                         f"[{hard_lo:.3f}, {hard_hi:.3f}]")
    # The mean of ln(G_hat / G) is psi(nu/2) - ln(nu/2), its variance psi'(nu/2) / n.
    from scipy.special import polygamma, psi
    logs = np.log(ratio)
    mean, sd = psi(nu / 2) - np.log(nu / 2), np.sqrt(polygamma(1, nu / 2) / len(bins))
    # Bins two apart still overlap slightly with a Hann window: allow 5 sd.
    assert abs(logs.mean() - mean) < 5 * sd, (f"{label}: mean log ratio {logs.mean():.4f}, "
                                              f"expected {mean:.4f} +/- {5 * sd:.4f}")


def assert_cross_spectrum_matches(estimate, target, g_ii, g_jj, nu, *, label=""):
    """
    Re of a Welch cross-spectrum against its target, per bin, as z-scores.

    z = (C_hat - C) / sqrt((G_ii G_jj + C^2) / nu); the count beyond 2.576 must be
    within its binomial tolerance (p_fail 1e-4) and every |z| below 5.3.  Returns z.
    """
    z = (np.asarray(estimate) - target) / np.sqrt((g_ii * g_jj + target ** 2) / nu)
    outside = np.count_nonzero(np.abs(z) > 2.576)
    assert outside <= scipy.stats.binom.ppf(1 - 1e-4, len(z), 0.01), (label, outside)
    assert np.all(np.abs(z) < 5.3), f"{label}: worst bin z = {np.abs(z).max():.2f}"
    return z


def mean_square_sd(frequency_hz, psd, duration):
    """Standard deviation of a mean-square estimate over ``duration`` s: sqrt(int G^2 / T)."""
    return np.sqrt(np.trapezoid(np.asarray(psd) ** 2, frequency_hz, axis=0) / duration)
