"""Post-processing for the paper's figures: power spectra and planar slices."""

from __future__ import annotations

import numpy as np


def power_spectrum(t: np.ndarray, values: np.ndarray):
    """Power spectrum of values / <values> (paper Figs. 2 and 4, right).

    The signal is normalised by its time average, its mean removed, and resampled to a
    uniform grid if needed. Returns (frequencies, power) for the positive frequencies.
    """
    t, values = np.asarray(t, dtype=float), np.asarray(values, dtype=float)
    if len(t) < 4:
        return np.array([]), np.array([])
    uniform = np.linspace(t[0], t[-1], len(t))
    signal = np.interp(uniform, t, values)
    signal = signal / np.mean(signal) - 1.0
    spectrum = np.abs(np.fft.rfft(signal)) ** 2 / len(signal)
    frequencies = np.fft.rfftfreq(len(signal), d=uniform[1] - uniform[0])
    return frequencies[1:], spectrum[1:]


def slice_segments(x: np.ndarray, cells: np.ndarray, axis: int = 1, offset: float = 0.0):
    """Segments where the plane x[axis] = offset cuts the triangulation, (n, 2, 3).

    For contour plots of a sliced geometry (paper Fig. 3, middle left).
    """
    distance = x[:, axis] - offset
    segments = []
    for cell in cells:
        points = []
        for a, b in ((0, 1), (1, 2), (2, 0)):
            da, db = distance[cell[a]], distance[cell[b]]
            if (da < 0) != (db < 0):
                weight = da / (da - db)
                points.append(x[cell[a]] + weight * (x[cell[b]] - x[cell[a]]))
        if len(points) == 2:
            segments.append(points)
    return np.array(segments).reshape(-1, 2, 3)
