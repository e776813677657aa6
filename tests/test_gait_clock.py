"""The gait clock (data/gait_phase.py) and the INR's clock inputs (issue #14 item 3)."""

import math

import numpy as np
import torch

from toho_core.data.gait_phase import phase_track, separation, window_clock
from toho_core.models.inbetween import InbetweenConfig, InbetweenINR, InrWeights


def _walk_sep(phi0: float, cycles: float, n: int = 64, amp: float = 0.3) -> np.ndarray:
    """Fore-aft separation left - right of a steady walk: +amp at phase 0 (left ahead)."""
    tau = np.linspace(0, 1, n)
    return amp * np.cos(2 * math.pi * (phi0 + cycles * tau))


def test_window_clock_recovers_phase_and_cycles():
    for phi0, cycles in ((0.1, 1.9), (0.7, 2.4), (0.45, 1.6)):
        p, c = window_clock(_walk_sep(phi0, cycles))
        assert abs(c - cycles) < 0.08                                  # events fall on whole frames
        assert min(abs(p - phi0), 1 - abs(p - phi0)) < 0.04


def test_no_walk_no_clock():
    assert window_clock(np.full(64, 0.02)) == (0.0, 0.0)              # feet side by side
    assert window_clock(0.03 * np.sin(np.linspace(0, 20, 64))) == (0.0, 0.0)  # sway, not steps


def test_phase_track_is_half_a_cycle_between_opposite_extremes():
    ph = phase_track(_walk_sep(0.0, 2.0, n=129))       # extremes at tau 0.25 (right), 0.5 (left), 0.75
    assert np.isfinite(ph[32:97]).all() and np.isnan(ph[:32]).all()  # defined between the first and last
    assert min(ph[64], 1 - ph[64]) < 0.02                            # left ahead: phase 0
    assert abs(ph[48] - 0.75) < 0.02                                 # half-way from the right's extreme


def test_separation_is_signed_along_the_walk():
    left = np.array([[0.0, 0.1, 0.3]])
    right = np.array([[0.0, 0.1, -0.3]])
    assert separation(left, right, np.array([0.0, 1.0]))[0] == 0.6
    assert separation(left, right, np.array([0.0, -2.0]))[0] == -0.6


def test_inr_clock_inputs_change_the_motion_and_survive_a_round_trip():
    torch.manual_seed(0)
    net = InbetweenINR(InbetweenConfig(fourier_freqs=4, inr_hidden=(16, 16), hyper_width=32, hyper_blocks=1,
                                       hyper_head=16, phase_harmonics=2))
    th = torch.eye(3)[:, :2].T.reshape(6).repeat(2, 55, 1)           # identity rotations (2, 55, 6)
    dt = torch.tensor([[0.0, 0.0, 1.5], [0.0, 0.0, 1.5]])
    tau = torch.linspace(0, 1, 9)
    clock = torch.tensor([[0.2, 1.9], [0.7, 1.9]])
    with torch.no_grad():
        a = net.query(net.encode(th, th, dt, phase=clock), tau)
        none = net.query(net.encode(th, th, dt), tau)
        still = net.query(net.encode(th, th, dt, phase=torch.zeros(2, 2)), tau)
    assert not torch.allclose(a.pose[0], a.pose[1])                  # the phase moves the steps
    assert torch.allclose(none.pose, still.pose)                     # cycles 0 = no clock
    # the endpoints are still exact: the clock does not break the INR's end blending
    assert torch.allclose(a.pose[:, 0], th, atol=1e-5) and torch.allclose(a.pose[:, -1], th, atol=1e-5)
    w = net.encode(th, th, dt, phase=clock)
    again = InrWeights.from_state(w.state())
    with torch.no_grad():
        assert torch.equal(net.query(again, tau).pose, net.query(w, tau).pose)
    assert torch.equal(InrWeights.cat([w.select(0), w.select(1)]).phase, clock)
