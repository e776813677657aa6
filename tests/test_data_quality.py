"""Quality measures on hand-made tracks whose answers are known.

``toho data check`` measures skating and foot contact with ``toho_core.metrics`` (one definition
each); these known answers pin that definition on the two-heel / few-marker tracks it is given.
"""

from __future__ import annotations

import numpy as np
import torch

from toho_core.data.quality import SequenceQuality, summarize, supported
from toho_core.metrics import foot_contact_labels as _labels
from toho_core.metrics import foot_skating_ratio


def skating_ratio(heels: np.ndarray) -> float:
    return float(foot_skating_ratio(heels, heel_idx=[0, 1]))


def foot_contact_labels(markers: np.ndarray, fps: float) -> np.ndarray:
    return _labels(torch.as_tensor(markers), fps=fps).numpy()


def test_skating_counts_low_sliding_heels_only():
    t = 11
    heels = np.zeros((t, 2, 3))
    heels[:, :, 1] = 0.03                          # low
    heels[:, 0, 0] = np.linspace(0, 0.1, t)       # left heel slides 1 cm per frame
    assert skating_ratio(heels) == 1.0
    heels[:, 0, 1] = 0.08                          # same slide but lifted: a swing, not a skate
    assert skating_ratio(heels) == 0.0
    heels[:, 0, 1] = 0.03
    heels[:, 0, 0] = np.linspace(0, 0.03, t)      # 3 mm per frame: below the 5 mm threshold
    assert skating_ratio(heels) == 0.0
    heels[5:, 0, 0] += 0.02                        # one jump of 2 cm: one of the 10 steps
    assert skating_ratio(heels) == 0.1
    heels[5:, 0, 0] -= 0.02
    heels[:, 0, 0] = np.linspace(0, 0.12, t)      # 12 mm per frame at 120 fps = 1.44 m/s: skates
    assert float(foot_skating_ratio(heels, heel_idx=[0, 1], fps=120.0)) == 1.0
    heels[:, 0, 0] = np.linspace(0, 0.01, t)      # 1 mm per frame at 120 fps = 0.12 m/s < 0.15: not
    assert float(foot_skating_ratio(heels, heel_idx=[0, 1], fps=120.0)) == 0.0


def test_foot_contact_labels_speed_and_height():
    fps = 30.0
    t = 30
    m = np.zeros((t, 2, 3))
    m[:, 0, 1] = 0.02                               # planted marker
    m[:, 1, 1] = 0.02 + np.linspace(0, 0.3, t)      # rising marker (0.3 m/s)
    lab = foot_contact_labels(m, fps)
    assert lab.shape == (t, 2) and lab[:, 0].all()
    assert not lab[:, 1].any()                      # too fast
    m[:, 1, 1] = 0.5                                # still but high: not in contact
    assert not foot_contact_labels(m, fps)[:, 1].any()


def test_support_on_table_and_floor():
    table = {"height": 0.8, "centre": [0.0, 0.0, 0.0], "size": [1.0, 0.6], "yaw": 0.0}
    base = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.0, 0.1, 0.0]])   # a small object
    at = lambda x, y, z: base + np.array([x, y, z])
    verts = np.stack([at(0, 0.8, 0), at(0.2, 0.81, 0.1), at(0, 0.9, 0), at(3, 0.0, 3), at(2.0, 0.8, 0),
                      at(0.48, 0.8, 0)])   # last: one foot over the edge, one on the table: rests
    assert supported(verts, table).tolist() == [True, True, False, True, False, True]


def test_summary_weights_frames():
    a = SequenceQuality(11, 5, 0.1, 5, np.full(5, 0.001), 0.002, 0)
    b = SequenceQuality(21, 10, 0.0, 8, np.full(10, 0.004), 0.006, 3)
    s = summarize([a, b])
    assert abs(s["skating_ratio"] - 1.0 / 30) < 1e-12
    assert abs(s["contact_ratio"] - 13 / 15) < 1e-12
    assert abs(s["penetration_mean_m"] - 0.003) < 1e-12
    assert s["penetration_max_m"] == 0.006 and s["float_frames"] == 3
