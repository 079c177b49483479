"""Structured H-infinity tuning and linear analysis of the quadctl control laws (thesis 3.3).

The public API is what this module re-exports; see ``docs/tuning.md``.
"""

from quadctl.tuning.analysis import analyze as analyze
from quadctl.tuning.design import (
    AxisTuning as AxisTuning,
    LoopTuning as LoopTuning,
    analyze_thesis as analyze_thesis,
    build_loop as build_loop,
    preset_gains as preset_gains,
    tune_axis as tune_axis,
    tune_loop as tune_loop,
)
from quadctl.tuning.errors import TuningError as TuningError
from quadctl.tuning.laws import (
    axis_pid as axis_pid,
    backstepping_pd as backstepping_pd,
    backstepping_pd_as_printed as backstepping_pd_as_printed,
    integral_backstepping_pid as integral_backstepping_pid,
    integral_backstepping_pid_as_printed as integral_backstepping_pid_as_printed,
)
from quadctl.tuning.loops import (
    Loop as Loop,
    PIDGains as PIDGains,
    attitude_loop as attitude_loop,
    position_loop as position_loop,
)
from quadctl.tuning.metrics import loop_metrics as loop_metrics, margins as margins
from quadctl.tuning.norms import hinf_norm as hinf_norm
from quadctl.tuning.quasipoly import DelayTF as DelayTF, QuasiPoly as QuasiPoly
from quadctl.tuning.stability import rhp_root_count as rhp_root_count
from quadctl.tuning.tuner import TuningProblem as TuningProblem, tune as tune
from quadctl.tuning.weights import (
    Weight as Weight,
    WeightSet as WeightSet,
    load_weights_file as load_weights_file,
    thesis_weights as thesis_weights,
)
