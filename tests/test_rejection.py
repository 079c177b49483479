"""Disturbance rejection ``||W_D SG||`` of the sampled-loop tuner (tuning/weights.py, D).

Analytic reference: a PI law ``u = k_p e + k_i int e`` (``e = r - y``) on the first-order
plant ``y' = -a y + b (u + d)`` has

    SG(s) = y/d = b s / (s^2 + (a + b k_p) s + b k_i)

a band-pass whose peak, at ``w_n = sqrt(b k_i)``, is ``b / (a + b k_p)``, and whose
low-frequency asymptote is ``|SG(j w)| = w / k_i`` (no static error); without the integral
``SG(0) = b / (a + b k_p)``. The loop is discretised exactly (zero-order hold) at
``dt = 1e-4`` s, so the sampled responses differ from the continuous ones by O(w dt):
below 1e-3 relative up to 10 rad/s, hence the tolerances.
"""

from __future__ import annotations

import types

import numpy as np
import pytest
import scipy.linalg

from quadctl.tuning.errors import TuningError
from quadctl.tuning.linearise import LinearLoop
from quadctl.tuning.sampled_tune import axis_responses, static_rejection
from quadctl.tuning.weights import load_weights_file, rejection_weight, thesis_weights

A, B, KP, KI, DT = 2.0, 3.0, 4.0, 12.0, 1e-4
UNIT = types.SimpleNamespace(inertia=np.ones(3), mass=1.0)  # SG in the loop's own units


def _pi_loop(ki: float) -> LinearLoop:
    """Return the PI loop as the roll axis of a LinearLoop (ref_phi, u_L, d_L -> phi, cmd_L)."""
    # x = (y, xi); inputs (u_L, d_L, ref_phi); outputs (phi, cmd_L)
    a = np.array([[-(A + B * KP), B * ki], [-1.0, 0.0]])
    b = np.array([[B, B, B * KP], [0.0, 0.0, 1.0]])
    c = np.array([[1.0, 0.0], [-KP, ki]])
    d = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, KP]])
    n, m = b.shape
    big = scipy.linalg.expm(np.block([[a, b], [np.zeros((m, n + m))]]) * DT)
    return LinearLoop(
        A=big[:n, :n], B=big[:n, n:], C=c, D=d, dt=DT,
        input_names=("u_L", "d_L", "ref_phi"), output_names=("phi", "cmd_L"),
        trim_wrench=np.zeros(4), residual=0.0,
    )  # fmt: skip


def _sg(w: np.ndarray, ki: float) -> np.ndarray:
    s = 1j * w
    return B * s / (s**2 + (A + B * KP) * s + B * ki)


def test_pi_loop_rejection_matches_its_closed_form():
    w_n = np.sqrt(B * KI)
    w = np.geomspace(1e-3, 10.0, 400)
    w = np.sort(np.append(w, w_n))
    resp, _ = axis_responses(_pi_loop(KI), "roll", UNIT, w)
    sg = resp["D"]
    np.testing.assert_allclose(sg, _sg(w, KI), rtol=1e-3)  # O(w dt) of the hold
    peak = B / (A + B * KP)
    assert np.max(np.abs(sg)) == pytest.approx(peak, rel=1e-3)
    assert w[np.argmax(np.abs(sg))] == pytest.approx(w_n, rel=1e-6)
    # integral action: |SG| = w / (b k_i) * b = w / k_i at low frequency, SG(0) = 0
    assert abs(sg[0]) / w[0] == pytest.approx(1.0 / KI, rel=1e-3)
    assert static_rejection(_pi_loop(KI), "roll", UNIT) == 0.0
    # proportional only: the steady offset b / (a + b k_p) per unit disturbance
    assert static_rejection(_pi_loop(0.0), "roll", UNIT) == pytest.approx(peak, rel=1e-9)


def test_weighted_rejection_norm_against_the_continuous_loop():
    """``||W_D SG||`` on a grid equals that of the closed form, and meets its reading.

    With ``W_D`` of w_I = k_i the low-frequency bound ``w / w_I`` is met with equality by
    ``w / k_i``, so the weighted map tends to 1 at low frequency; the peak of the product
    is that of the closed-form loop to 1e-3.
    """
    wt = rejection_weight(KI, m=0.5, a=1e-6)
    w = np.geomspace(1e-3, 1e3, 2000)
    resp, _ = axis_responses(_pi_loop(KI), "roll", UNIT, w)
    got = np.abs(wt.freqresp(w) * resp["D"])
    ref = np.abs(wt.freqresp(w) * _sg(w, KI))
    assert np.max(got) == pytest.approx(np.max(ref), rel=1e-3)
    assert got[0] == pytest.approx(1.0, rel=2e-3)  # w/k_i against the bound w/w_I, w_I = k_i
    # the bound itself: A at DC, M at high frequency, w / w_I in between
    assert 1.0 / wt.mag(np.array([0.0]))[0] == pytest.approx(1e-6, rel=1e-12)
    assert 1.0 / wt.mag(np.array([1e9]))[0] == pytest.approx(0.5, rel=1e-6)
    assert 1.0 / wt.mag(np.array([1e-2]))[0] == pytest.approx(1e-2 / KI, rel=1e-3)


def test_weights_file_reads_d_and_the_thesis_model_refuses_it(tmp_path):
    f = tmp_path / "w.toml"
    f.write_text("[axis.roll.D]\nwB = 20.0\nM = 0.05\nA = 1e-4\n")
    base = thesis_weights("pid", "attitude")
    ws = load_weights_file(f, base, ("roll", "pitch"))
    assert ws["pitch"].D is None and ws["roll"].D is not None
    assert [n for n, _ in ws["roll"].items()] == ["S", "T", "KS", "D"]
    assert 1.0 / ws["roll"].D.mag(np.array([0.1]))[0] == pytest.approx(0.1 / 20.0, rel=1e-2)
    f.write_text("[D]\nwB = 20.0\n")  # no base weight to complete it from
    with pytest.raises(TuningError, match=r"\[D\].*needs wB, M and A"):
        load_weights_file(f, base, ("roll",))
    from quadctl.tuning.design import tune_axis

    f.write_text("[D]\nwB = 20.0\nM = 0.05\nA = 1e-4\n")
    with pytest.raises(TuningError, match="--model sim"):
        tune_axis("backstepping", "roll", weights=load_weights_file(f, base, ("roll",))["roll"])
