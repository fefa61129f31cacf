"""Data reduction: CFC filters, bias removal, time zero, resampling,
integration, drop-test features, and the pipeline that chains them.

Every function works one step at a time on a :class:`~correlate.data.Channel`
or :class:`~correlate.data.Run` and returns a new object; each step is
recorded in the channel's ``meta["history"]`` and the run's
``meta["pipeline"]`` as ``{"step": name, "params": {...}}``.
"""

from .features import Feature, FeatureSet, channel_features, drop_features
from .filters import CFC_CLASSES, cfc_filter, cfc_response, cfc_sos, filter_run, minimum_sample_rate
from .integrate import (
    acceleration_to_velocity,
    cumulative_integral,
    integrate_motion,
    remove_linear_drift,
    velocity_to_displacement,
)
from .pipeline import DEFAULT_CFC, Pipeline, ReductionSettings, Step, features_table, reduce_run
from .resample import TimeBase, align_channels, common_time_base, resample, resample_run, uniform_interval
from .timezero import Pulse, TimeZero, find_pulse, find_time_zero, noise_sigma, pick_accel_channel
from .zeroing import bias, remove_bias, set_time_zero, shift_time, zero_run

__all__ = [
    "CFC_CLASSES",
    "DEFAULT_CFC",
    "Feature",
    "FeatureSet",
    "Pipeline",
    "Pulse",
    "ReductionSettings",
    "Step",
    "TimeBase",
    "TimeZero",
    "acceleration_to_velocity",
    "align_channels",
    "bias",
    "cfc_filter",
    "cfc_response",
    "cfc_sos",
    "channel_features",
    "common_time_base",
    "cumulative_integral",
    "drop_features",
    "features_table",
    "filter_run",
    "find_pulse",
    "find_time_zero",
    "integrate_motion",
    "minimum_sample_rate",
    "noise_sigma",
    "pick_accel_channel",
    "reduce_run",
    "remove_bias",
    "remove_linear_drift",
    "resample",
    "resample_run",
    "set_time_zero",
    "shift_time",
    "uniform_interval",
    "velocity_to_displacement",
    "zero_run",
]
