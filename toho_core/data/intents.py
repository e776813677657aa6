"""GRAB motion intents -> our six tasks (lift, pass, offhand, drink, pour, inspect).

GRAB records four intents: lift, pass, offhand and 'use', the last split into object-specific
actions in the file names (drink, pour, see, takepicture, toast, ...). We map each action to the
task whose motion it resembles most, by where the object goes:

- to the mouth, tilted: drink, eat (apple/banana are brought to the mouth the same way) -> drink
- tilted about the forward axis over a spot: pour -> pour
- held in front of the eyes and turned: inspect, see (binoculars), takepicture and browse (camera),
  set (a watch) -> inspect
- held out forward at chest/face height towards someone: toast (clinking a glass) -> pass
  (toast is *not* drink: the glass goes out, not to the mouth)
- everything else (use, call, brush, chop, peel, squeeze, staple, stamp, wear, fly, play, screw,
  clean, cook, open, on, ...) has no counterpart; such sequences are reported, never guessed.
"""

from __future__ import annotations

from ..errors import InputError
from ..tasks import TASKS

INTENT_TO_TASK: dict[str, str] = {
    "lift": "lift", "pass": "pass", "offhand": "offhand",
    "drink": "drink", "eat": "drink",
    "pour": "pour",
    "inspect": "inspect", "see": "inspect", "takepicture": "inspect", "browse": "inspect",
    "set": "inspect",
    "toast": "pass",
}
for _t in TASKS:
    INTENT_TO_TASK.setdefault(_t, _t)


class UnmappableIntent(InputError):
    """A sequence's motion intent has no task in our vocabulary."""


def map_intent(intent: str) -> str | None:
    """Task for a GRAB intent (case-insensitive, trailing digits/underscores ignored), or None."""
    key = intent.strip().lower().rstrip("0123456789_")
    return INTENT_TO_TASK.get(key)


def task_for(intent: str, source: str = "sequence") -> str:
    """Like :func:`map_intent` but raises UnmappableIntent with the known intents listed."""
    task = map_intent(intent)
    if task is None:
        raise UnmappableIntent(f"{source}: motion intent '{intent}' has no task in {TASKS}; "
                               f"mapped intents are {sorted(INTENT_TO_TASK)}")
    return task
