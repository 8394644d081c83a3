#!/usr/bin/env python3
"""Bin weightings of the beam cross-spectrum, compared on the reference-null scenes: SCOT (the
estimator's default, the beams' complex coherence g), maximum-likelihood / Hannan-Thomson
(g |g| / (1 - |g|^2), |g|^2 capped at 0.9), the same with |g|^2 debiased for the 8-frame average,
g |g|, and a propeller-line mask (g times (1 - median-filtered / raw reference-beam power)^2 over
+-6 bins, i.e. only bins where a tonal line stands above the broadband floor). Even part removed
as in the estimator. Usage: see reference_nulls.sh."""
import sys

import numpy as np

import reference_nulls as rn

MODES = ["scot", "ml", "ml-debias", "scot-squared", "line-mask"]


def median_filter(x, h):
    return np.array([np.median(x[max(0, i - h) : i + h + 1]) for i in range(len(x))])


def weighted(R, mode, cap=0.9):
    C, pw, pp = rn.beam(R, 1.0)
    g = C / np.sqrt(np.maximum(pw * pp, 1e-30))
    if mode == "scot":
        W = g
    elif mode == "ml":
        m2 = np.minimum(abs(g) ** 2, cap)
        W = g * np.sqrt(m2) / (1 - m2)
    elif mode == "ml-debias":
        m2 = np.clip((abs(g) ** 2 - 1 / 8) / (1 - 1 / 8), 0, cap)
        W = g / np.maximum(abs(g), 1e-9) * m2 / (1 - m2)
    elif mode == "scot-squared":
        W = g * abs(g)
    else:
        floor = median_filter(pp, 6)
        W = g * np.clip(1 - floor / np.maximum(pp, 1e-30), 0, 1) ** 2
    return 1j * np.where(rn.band, W, 0).imag


if __name__ == "__main__":
    lags = np.arange(20, 700)
    print("| scene | " + " | ".join(MODES) + " |")
    print("|---" * (len(MODES) + 1) + "|")
    for arg in sys.argv[1:]:
        path, d = arg.split(":")
        R_list = rn.csd(path)
        true = rn.lag_of(float(d))
        cells = []
        for mode in MODES:
            hits, ps = 0, []
            for R in R_list:
                S = np.fft.irfft(weighted(R, mode), rn.N)
                pk = lags[np.argmax(S[lags])]
                side = np.delete(S[lags], np.arange(max(0, pk - 28), pk - 12))
                ps.append((S[pk] - side.mean()) / side.std())
                hits += abs(pk - true) <= 3
            cells.append(f"{hits}/{len(R_list)}, PSR {np.median(ps):.1f}")
        print(f"| {path.split('/')[-1]} | " + " | ".join(cells) + " |")
