"""The waveform signature of a tracking error: what a run's error looks like beside the paper's, beyond its size.

The paper's Tables II-III give, per error component, its max, min and MSE.  Their ratios carry a signature: for a
sustained sinusoid at the reference frequency the crest factor max|e| / rms(e) is √2 and the mean is zero, and an
error e = −lag · ẋ_d (a platform trailing the reference by ``lag`` seconds) has the amplitude lag · A ω.  A run is
held to the same three numbers, and one more that only a time series has:

- ``crest``: max|e| / rms(e) (a sine: 1.414; the paper's 16 series: 1.38-1.49);
- ``mean_over_rms``: mean(e) / rms(e) (a sine over whole periods: 0);
- ``lag_s``: the least-squares velocity lag, e ≈ −lag · ẋ_d, lag = −Σ e ẋ_d / Σ ẋ_d² [s] (the paper's, read as a
  pure lag: amplitude / (A ω));
- ``share_at_reference``: the share of the error's power (mean removed) within half a reference frequency of the
  reference frequency (a sine at it: 1; a limit cycle at 20 Hz: near 0); None for a run shorter than one period,
  whose spectrum cannot resolve it.

:func:`limit_cycle` labels a run whose error is not at the reference frequency and whose commands sit at the torque
limit: such a run's figures say how large the cycle is, not how well the loop tracks.
"""

from __future__ import annotations

import math

import numpy as np

#: A run is labelled a limit cycle below this share of its error power at the reference frequency ...
CYCLE_SHARE = 0.5
#: ... with its commands at the torque limit at least this share of the time.
CYCLE_AT_LIMIT = 0.05


def signature(error: np.ndarray, reference_rate: np.ndarray, sample_time_s: float,
              frequency_rad_s: float) -> dict[str, float | None]:
    """The signature (module docstring) of an error series (K,) against the reference's rate (K,), same units."""
    e, v = np.asarray(error, dtype=float), np.asarray(reference_rate, dtype=float)
    rms = float(np.sqrt(np.mean(e**2)))
    out: dict[str, float | None] = {
        "crest": float(np.abs(e).max() / rms) if rms > 0 else None,
        "mean_over_rms": float(e.mean() / rms) if rms > 0 else None,
        "lag_s": float(-(e @ v) / (v @ v)) if v @ v > 0 else None,
        "share_at_reference": None,
    }
    duration = len(e) * sample_time_s
    reference_hz = frequency_rad_s / (2 * math.pi)
    if duration * reference_hz >= 1.0 - 1e-9:
        power = np.abs(np.fft.rfft(e - e.mean())) ** 2
        frequency = np.fft.rfftfreq(len(e), sample_time_s)
        total = float(power[1:].sum())
        near = np.abs(frequency - reference_hz) < reference_hz / 2
        out["share_at_reference"] = float(power[near].sum() / total) if total > 0 else None
    return out


def run_signature(errors: np.ndarray, reference_twist: np.ndarray, trajectory: str, sample_time_s: float,
                  frequency_rad_s: float) -> dict[str, float | None]:
    """The signature of a run's two error components (x, y or φ, θ of (K, 6) errors against the reference twist
    (K, 6)), each number the mean of the two components'."""
    columns = (0, 1) if trajectory == "translation" else (3, 4)
    parts = [signature(errors[:, c], reference_twist[:, c], sample_time_s, frequency_rad_s) for c in columns]
    return {key: None if any(p[key] is None for p in parts) else float(np.mean([p[key] for p in parts]))
            for key in parts[0]}


def paper_signature(figures: dict[str, float], keys: tuple[str, ...], trajectory: str, amplitude: float,
                    frequency_rad_s: float) -> dict[str, float]:
    """The signature the paper's printed figures give (max, min of each component, then their MSEs, named by
    ``keys`` in ``figures``): crest (|max| + |min|) / 2 / √MSE and the lag amplitude / (A ω), each the mean of the
    two components'; ``amplitude`` A in the figures' units (m, or degrees: the orientation MSEs are deg·rad)."""
    to_square = 1.0 if trajectory == "translation" else 180.0 / math.pi  # deg·rad → deg²
    crests, lags = [], []
    for k in range(2):
        size = (abs(figures[keys[k]]) + abs(figures[keys[2 + k]])) / 2
        crests.append(size / math.sqrt(figures[keys[4 + k]] * to_square))
        lags.append(size / (amplitude * frequency_rad_s))
    return {"crest": float(np.mean(crests)), "lag_s": float(np.mean(lags))}


def limit_cycle(share_at_reference: float | None, time_at_limit_share: float | None) -> bool:
    """Whether a run's error is a limit cycle (module docstring): little power at the reference frequency and
    commands at the limit."""
    return (share_at_reference is not None and time_at_limit_share is not None
            and share_at_reference < CYCLE_SHARE and time_at_limit_share >= CYCLE_AT_LIMIT)
