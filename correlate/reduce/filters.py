"""SAE J211-1 / ISO 6487 channel frequency class (CFC) filters.

A CFC filter is a two-pole Butterworth low-pass designed by the bilinear
transform and run forward then backward, which gives a four-pole, zero-phase
filter whose -3 dB point sits near 5/3 CFC (reference: metrics.md section 1).
With T the sample interval [s]:

    wd = 2 pi CFC * k         k = 2.0775 (SAE J211-1) or 25/12 (ISO 6487)
    wa = tan(wd T / 2)
    a0 = wa^2 / (1 + sqrt(2) wa + wa^2);  a1 = 2 a0;  a2 = a0
    b1 = -2 (wa^2 - 1) / (1 + sqrt(2) wa + wa^2)
    b2 = (-1 + sqrt(2) wa - wa^2) / (1 + sqrt(2) wa + wa^2)
    Y[k] = a0 X[k] + a1 X[k-1] + a2 X[k-2] + b1 Y[k-1] + b2 Y[k-2]

The coefficients are computed from these formulas, stored as one
second-order section, and run by :func:`scipy.signal.sosfiltfilt`.

End treatment (``padding="iso"``, the default)
    Each end is extended by point reflection about the end sample,
    ``2 x0 - x_i``, over ``max(0.01 s, 100 samples)`` as ISO 6487 asks
    (capped at ``n - 1`` samples for a shorter record, with a warning).
    :func:`scipy.signal.sosfiltfilt` then starts each pass from the filter's
    steady state for the first extended sample, so no zero samples and no
    start-up transient reach the output: a constant comes out unchanged, and
    a straight line to within ``exp(-wc 0.01 s / sqrt 2)`` of the filter's
    ramp lag (wc = 2 pi k CFC; 0.4 % of the lag for CFC 60, nothing
    measurable above).  ``padding`` may also be an integer number of
    samples, or ``"none"`` (no extension; steady-state start only, which
    leaves a transient on anything but a constant).

Sample-rate policy
    - ``fs >= 10 CFC`` (the minimum rates of SAE J211-1 / ISO 6487:
      600 Hz for CFC 60, 1.8 kHz for 180, 6 kHz for 600, 10 kHz for 1000):
      filtered silently.
    - ``fs < 10 CFC`` but the design frequency ``k CFC`` still below the
      Nyquist frequency ``fs / 2``: filtered, with a :class:`CorrelateWarning`
      naming the channel, its rate and the minimum.
    - ``k CFC >= fs / 2``: refused with :class:`ReductionError` (the bilinear
      design has no valid cutoff; the data cannot hold the class).

    Note: at exactly 10 CFC the frequency warping of the bilinear transform
    makes the filter fall off faster than the corridor's -24 dB/octave lower
    line between about 2 F_N and the Nyquist frequency (it attenuates *more*
    than required); from about 20 CFC on the whole response lies inside the
    SAE J211-1 corridor.  The pass band and the F_N point are within limits at
    any rate above the minimum.
"""

from __future__ import annotations

import functools
import math
import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np
from scipy import signal

from ..data import Channel
from ..errors import CorrelateWarning, ParameterError, ReductionError

#: Design-frequency factor k (wd = 2 pi CFC k) of each standard.
STANDARD_FACTORS: dict[str, float] = {"SAE": 2.0775, "ISO": 25.0 / 12.0}

#: The classes the standards name, with their -3 dB frequency [Hz],
#: stop-band floor [dB] and minimum sample rate [Hz] (metrics.md, table 1).
CFC_CLASSES: dict[int, dict[str, float]] = {
    60: {"minus3db_hz": 100.0, "floor_db": -30.0, "min_rate_hz": 600.0},
    180: {"minus3db_hz": 300.0, "floor_db": -30.0, "min_rate_hz": 1800.0},
    600: {"minus3db_hz": 1000.0, "floor_db": -40.0, "min_rate_hz": 6000.0},
    1000: {"minus3db_hz": 1650.0, "floor_db": -40.0, "min_rate_hz": 10000.0},
}

#: Minimum sample rate as a multiple of the class (10 x CFC, as in the table).
MIN_RATE_FACTOR = 10.0

#: ISO 6487 end padding: at least this long [s] and this many samples.
PAD_SECONDS = 0.010
PAD_SAMPLES = 100


def _standard_factor(standard: str) -> float:
    key = str(standard).upper().replace(" ", "")
    if key.startswith("SAE") or key == "J211":
        return STANDARD_FACTORS["SAE"]
    if key.startswith("ISO") or key == "6487":
        return STANDARD_FACTORS["ISO"]
    raise ParameterError(
        f"unknown filter standard {standard!r}",
        field="parameter 'standard'",
        expected="'SAE' (SAE J211-1) or 'ISO' (ISO 6487)",
    )


def _check_cfc(cfc) -> float:
    try:
        value = float(cfc)
    except (TypeError, ValueError):
        value = float("nan")
    if not (math.isfinite(value) and value > 0):
        raise ParameterError(
            f"channel frequency class {cfc!r} is not a positive number",
            field="parameter 'cfc'",
            expected="a class such as 60, 180, 600 or 1000",
        )
    return value


def minimum_sample_rate(cfc: float) -> float:
    """The minimum sample rate [Hz] the standards ask for a class: 10 x CFC."""
    return MIN_RATE_FACTOR * _check_cfc(cfc)


def cfc_sos(cfc: float, dt: float, *, standard: str = "SAE") -> np.ndarray:
    """The single-pass two-pole filter as one second-order section.

    Parameters
    ----------
    cfc : float
        Channel frequency class (any positive class, not only 60/180/600/1000).
    dt : float
        Sample interval T [s].
    standard : {"SAE", "ISO"}
        Design-frequency factor 2.0775 (SAE J211-1) or 25/12 (ISO 6487).

    Returns
    -------
    numpy.ndarray, shape (1, 6)
        ``[[a0, a1, a2, 1, -b1, -b2]]`` in :mod:`scipy.signal` sos layout
        (numerator first; the standard's recursion signs are flipped into
        the denominator).

    Raises
    ------
    ReductionError
        When the design frequency reaches the Nyquist frequency.
    """
    cfc = _check_cfc(cfc)
    dt = float(dt)
    if not (math.isfinite(dt) and dt > 0):
        raise ParameterError(
            f"sample interval {dt!r} is not a positive number",
            field="parameter 'dt'",
            expected="a sample interval [s] > 0",
        )
    fd = 2.0 * math.pi * cfc * _standard_factor(standard)
    half_angle = fd * dt / 2.0
    if half_angle >= math.pi / 2.0:
        raise ReductionError(
            f"CFC {cfc:g} cannot be designed at {1.0 / dt:g} Hz: its design frequency "
            f"{fd / (2 * math.pi):g} Hz reaches the Nyquist frequency {0.5 / dt:g} Hz",
            field="parameter 'cfc'",
            expected=f"a sample rate of at least {minimum_sample_rate(cfc):g} Hz",
        )
    wa = math.tan(half_angle)
    den = 1.0 + math.sqrt(2.0) * wa + wa * wa
    a0 = wa * wa / den
    b1 = -2.0 * (wa * wa - 1.0) / den
    b2 = (-1.0 + math.sqrt(2.0) * wa - wa * wa) / den
    return np.array([[a0, 2.0 * a0, a0, 1.0, -b1, -b2]])


def cfc_response(cfc: float, freqs, dt: float, *, standard: str = "SAE") -> np.ndarray:
    """Magnitude [dB] of the forward-backward CFC filter at ``freqs`` [Hz].

    The forward-backward filter has the squared magnitude of the single pass,
    so the result is ``40 log10 |H(f)|``.  Frequencies must lie in
    ``[0, fs/2]``.
    """
    sos = cfc_sos(cfc, dt, standard=standard)
    f = np.atleast_1d(np.asarray(freqs, dtype=np.float64))
    fs = 1.0 / float(dt)
    if f.size and (np.any(~np.isfinite(f)) or f.min() < 0 or f.max() > fs / 2.0 * (1 + 1e-12)):
        raise ParameterError(
            "response frequencies must lie between 0 and the Nyquist frequency",
            field="parameter 'freqs'",
            expected=f"frequencies in [0, {fs / 2:g}] Hz",
        )
    _, h = signal.sosfreqz(sos, worN=f, fs=fs)
    with np.errstate(divide="ignore"):
        return 40.0 * np.log10(np.abs(h))


def _pad_length(n: int, dt: float, padding, where: str) -> int:
    """Samples of end extension for ``padding`` on a record of ``n`` samples."""
    if isinstance(padding, str):
        key = padding.lower()
        if key in ("none", "off"):
            return 0
        if key not in ("iso", "iso6487", "reflect", "odd"):
            raise ParameterError(
                f"unknown padding {padding!r}",
                field="parameter 'padding'",
                expected="'iso' (point reflection over max(0.01 s, 100 samples)), 'none', or a number of samples",
            )
        want = max(int(math.ceil(PAD_SECONDS / dt - 1e-9)), PAD_SAMPLES)
    elif padding is None:
        return 0
    else:
        try:
            want = int(padding)
        except (TypeError, ValueError):
            raise ParameterError(
                f"padding {padding!r} is not a number of samples",
                field="parameter 'padding'",
                expected="'iso', 'none' or a non-negative integer",
            ) from None
        if want < 0:
            raise ParameterError(
                f"padding {padding!r} is negative",
                field="parameter 'padding'",
                expected="'iso', 'none' or a non-negative integer",
            )
    if want > n - 1:
        warnings.warn(
            f"{where}: {n} samples are too few for {want} samples of end padding; padding by {n - 1}",
            CorrelateWarning,
            stacklevel=4,
        )
        want = n - 1
    return want


def _check_rate(cfc: float, dt: float, standard: str, where: str, source: str | None) -> None:
    fs = 1.0 / dt
    need = minimum_sample_rate(cfc)
    design = cfc * _standard_factor(standard)
    if design >= fs / 2.0:
        raise ReductionError(
            f"{where}: sample rate {fs:g} Hz is too low for CFC {cfc:g}: the filter's design "
            f"frequency {design:g} Hz reaches the Nyquist frequency {fs / 2:g} Hz",
            source=source,
            field="parameter 'cfc'",
            expected=f"a sample rate of at least {need:g} Hz (10 x CFC) or a lower class",
        )
    if fs < need * (1.0 - 1e-9):
        warnings.warn(
            f"{where}{' in ' + source if source else ''}: sample rate {fs:g} Hz is below the "
            f"{need:g} Hz (10 x CFC) that CFC {cfc:g} calls for; filtered anyway",
            CorrelateWarning,
            stacklevel=4,
        )


def _check_finite(x: np.ndarray, where: str, source: str | None, dt: float, t0: float) -> None:
    # A sum propagates NaN and inf, and costs far less than isfinite on the
    # whole block; only when it is not finite do we look for the culprit.
    with np.errstate(over="ignore", invalid="ignore"):
        total = np.sum(x, axis=-1)
    if np.all(np.isfinite(total)):
        return
    bad = ~np.isfinite(x)
    if not bad.any():
        return  # the sum overflowed, the data are finite
    if x.ndim == 1:
        i = int(np.argmax(bad))
        raise ReductionError(
            f"{where}: sample {i} (t = {t0 + i * dt:g} s) is {x[i]!r}; "
            "a CFC filter would spread it over the whole record",
            source=source,
            field="values",
            expected="finite values (fill or cut gaps first)",
        )
    row = int(np.argmax(bad.any(axis=-1)))
    i = int(np.argmax(bad[row]))
    raise ReductionError(
        f"{where}: row {row}, sample {i} is {x[row, i]!r}",
        source=source,
        field="values",
        expected="finite values (fill or cut gaps first)",
    )


def _filter_block(x: np.ndarray, sos: np.ndarray, npad: int) -> np.ndarray:
    """Forward-backward filter along the last axis with odd (point) reflection.

    scipy's ``padtype="odd"`` is exactly the ISO 6487 extension 2 x0 - x_i.
    A 2-D block is filtered one row at a time into one output array: on a
    C-ordered block that is several times faster than one call on the whole
    block and needs only one row of temporaries.
    """
    if x.ndim == 1:
        return _sosfiltfilt(sos, x, npad)
    out = np.empty(x.shape, dtype=np.float64)
    flat_in = x.reshape(-1, x.shape[-1])
    flat_out = out.reshape(-1, x.shape[-1])
    for i in range(flat_in.shape[0]):
        flat_out[i] = _sosfiltfilt(sos, flat_in[i], npad)
    return out


def _sosfiltfilt(sos: np.ndarray, x: np.ndarray, npad: int) -> np.ndarray:
    """``scipy.signal.sosfiltfilt(sos, x, padtype="odd" or None, padlen=npad)`` of a 1-D ``x``, the
    same operations in the same order (bit-identical), with the sections' steady-state initial
    conditions kept per filter: scipy solves for them on every call, which was a fifth of
    the filtering of a fit's simulated runs (thousands of channels, a handful of filters)."""
    zi = _steady_state(sos.tobytes(), sos.shape)
    ext = _odd_extension(x, npad) if npad > 0 else x
    y, _ = signal.sosfilt(sos, ext, zi=zi * ext[:1])
    y, _ = signal.sosfilt(sos, y[::-1], zi=zi * y[-1:])
    y = y[::-1]
    return y[npad:-npad] if npad > 0 else y


@functools.lru_cache(maxsize=64)
def _steady_state(sos_bytes: bytes, shape: tuple[int, ...]) -> np.ndarray:
    """``scipy.signal.sosfilt_zi`` of a filter, shaped for a 1-D signal (read-only: shared)."""
    zi = signal.sosfilt_zi(np.frombuffer(sos_bytes, dtype=np.float64).reshape(shape))
    zi = zi.reshape(shape[0], 2)
    zi.flags.writeable = False
    return zi


def _odd_extension(x: np.ndarray, n: int) -> np.ndarray:
    """``scipy.signal``'s odd extension by ``n`` samples at each end (2 x0 - x_i), one 1-D array."""
    if n > x.shape[0] - 1:
        # what scipy's padding check says (a record shorter than its padding)
        raise ValueError(f"The length of the input vector x must be greater than padlen, which is {n}.")
    left, right = x[0], x[-1]
    return np.concatenate((2 * left - x[n:0:-1], x, 2 * right - x[-2 : -(n + 2) : -1]))


def cfc_filter(
    data, cfc: float, *, dt: float | None = None, standard: str = "SAE", padding="iso", name: str | None = None
):
    """Filter a channel (or an array) with a CFC filter, zero phase.

    Parameters
    ----------
    data : Channel or array_like
        A :class:`~correlate.data.Channel` on a uniform time base, or a 1-D or
        2-D array (time along the last axis) of samples.
    cfc : float
        Channel frequency class: 60, 180, 600, 1000 or any positive class.
    dt : float, optional
        Sample interval [s]; required for an array, taken from a channel.
    standard : {"SAE", "ISO"}
        SAE J211-1 (k = 2.0775) or ISO 6487 (k = 25/12) design factor.
    padding : "iso", "none" or int
        End extension by point reflection, see the module notes.
    name : str, optional
        Name used in messages for an array.

    Returns
    -------
    Channel or numpy.ndarray
        For a channel: a new channel with ``meta["cfc"] = cfc`` and the step
        ``{"step": "cfc_filter", "params": {...}}`` appended to its history.
        For an array: a new float64 array of the same shape.

    Raises
    ------
    ReductionError
        Non-uniform time base, sample rate too low for the class, non-finite
        samples, fewer than 3 samples.
    """
    cfc_value = _check_cfc(cfc)
    std_key = "ISO" if _standard_factor(standard) == STANDARD_FACTORS["ISO"] else "SAE"
    if isinstance(data, Channel):
        ch = data
        source = ch.meta.get("source_file")
        where = f"channel {ch.name!r}"
        if not ch.is_uniform:
            from .resample import uniform_interval  # local: resample imports this module

            step = uniform_interval(ch)
            if step is None:
                raise ReductionError(
                    f"{where} has a non-uniform time base; a CFC filter needs equal sample intervals",
                    source=source,
                    field="time",
                    expected="a uniform time base: resample it first (correlate.reduce.resample.resample)",
                )
            ch_dt = step
        else:
            ch_dt = ch.dt
        if dt is not None and not math.isclose(float(dt), ch_dt, rel_tol=1e-9):
            raise ParameterError(
                f"{where}: dt={dt!r} contradicts the channel's sample interval {ch_dt!r}",
                field="parameter 'dt'",
                expected="no dt for a channel",
            )
        y, npad = _filter_values(ch.values, cfc_value, ch_dt, std_key, padding, where, source, ch.t0)
        meta = dict(ch.meta)
        meta["cfc"] = int(cfc_value) if cfc_value.is_integer() else cfc_value
        step = {
            "step": "cfc_filter",
            "params": {
                "cfc": meta["cfc"],
                "standard": std_key,
                "padding": padding,
                "pad_samples": npad,
                "sample_rate_hz": 1.0 / ch_dt,
            },
        }
        return ch.replace(values=y, meta=meta, step=step)
    if dt is None:
        raise ParameterError(
            "an array needs the sample interval dt [s]",
            field="parameter 'dt'",
            expected="dt=1/sample_rate, or pass a Channel",
        )
    x = np.asarray(data, dtype=np.float64)
    if x.ndim not in (1, 2):
        raise ParameterError(
            f"array of shape {x.shape} cannot be filtered",
            field="parameter 'data'",
            expected="a 1-D array or a 2-D array with time along the last axis",
        )
    where = name or "array"
    dt_value = float(dt)
    if not (math.isfinite(dt_value) and dt_value > 0):
        raise ParameterError(
            f"sample interval {dt!r} is not a positive number",
            field="parameter 'dt'",
            expected="a sample interval [s] > 0",
        )
    return _filter_values(x, cfc_value, dt_value, std_key, padding, where, None, 0.0)[0]


def _filter_values(
    x: np.ndarray, cfc: float, dt: float, standard: str, padding, where: str, source: str | None, t0: float
) -> tuple[np.ndarray, int]:
    n = x.shape[-1]
    if n < 3:
        raise ReductionError(
            f"{where}: {n} samples are too few to filter", source=source, field="values", expected="at least 3 samples"
        )
    _check_rate(cfc, dt, standard, where, source)
    _check_finite(x, where, source, dt, t0)
    npad = _pad_length(n, dt, padding, where)
    sos = cfc_sos(cfc, dt, standard=standard)
    return _filter_block(x, sos, npad), npad


def filter_run(
    run,
    cfc_by_quantity: Mapping[str, Any] | None = None,
    *,
    channels: Mapping[str, Any] | None = None,
    standard: str = "SAE",
    padding="iso",
):
    """CFC-filter the channels of a run by quantity (and/or by name).

    Parameters
    ----------
    run : Run
    cfc_by_quantity : mapping, optional
        Quantity -> class, e.g. ``{"acceleration": 180, "pressure": 600}``;
        quantities not listed, or mapped to None, are left unfiltered.
    channels : mapping, optional
        Channel name -> class (or None to leave it); overrides the quantity.
    standard, padding
        As :func:`cfc_filter`.

    Returns
    -------
    Run
        With the filtered channels; the step ``{"step": "cfc_filter", ...}``
        listing the class of every channel is appended to
        ``meta["pipeline"]``.
    """
    by_q = dict(cfc_by_quantity or {})
    by_name = dict(channels or {})
    applied: dict[str, Any] = {}
    new = []
    for ch in run:
        cls = by_name[ch.name] if ch.name in by_name else by_q.get(ch.quantity)
        if cls is None:
            new.append(ch)
            continue
        new.append(cfc_filter(ch, cls, standard=standard, padding=padding))
        applied[ch.name] = new[-1].meta["cfc"]
    step = {
        "step": "cfc_filter",
        "params": {
            "by_quantity": by_q,
            "by_channel": by_name,
            "standard": standard,
            "padding": padding,
            "applied": applied,
        },
    }
    return run.replace(channels=new, step=step)
