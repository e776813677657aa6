"""The task vocabulary: the six tasks a scene can ask for, in the order of the networks' one-hot.

Its own module because the scene, the networks, the data and the studio all name tasks, and none
of them should import another's package for it. The order is part of the trained weights (the
sampler's and the goal net's task one-hot): append, never reorder.
"""

from __future__ import annotations

TASKS: tuple[str, ...] = ("lift", "pass", "offhand", "drink", "pour", "inspect")
TASK_DESCRIPTIONS: dict[str, str] = {
    "lift": "pick the object up and raise it",
    "pass": "hold it out forward at chest height, as if handing it to someone",
    "offhand": "bring it across to the left side, as if to the other hand",
    "drink": "bring it to the mouth and tilt it",
    "pour": "tilt it about the forward axis over a spot on the table",
    "inspect": "turn it in front of the eyes to look at it",
}
