"""The playback sub-model: how many frames at what rate, which frame is shown, whether it plays
and loops. No Qt and no clock: the Qt layer (``app.qt.playback.PlaybackClock``) owns the timer
and reports elapsed time through ``advance``; ``restarted`` tells it to count again from
``origin`` (a play, a scrub while playing, a loop wrap, a frame-rate change).
"""

from __future__ import annotations

from .events import Event, EventGroup

DEFAULT_FRAMES = 120
DEFAULT_FPS = 30.0


class PlaybackEvents(EventGroup):
    frames: Event     # () n_frames, fps or foot planting changed (the takes re-render)
    frame: Event      # (i: int) the current frame changed
    playing: Event    # (playing: bool)
    loop: Event       # (loop: bool)
    restarted: Event  # () the clock counts again from ``origin``


class PlaybackState:
    """Frames/fps (document state, undoable through the document) and the current frame, play
    and loop flags (view state)."""

    def __init__(self) -> None:
        self.n_frames = DEFAULT_FRAMES
        self.fps = DEFAULT_FPS
        self.plant_feet = True   # foot planting in the takes (off: the network's own legs)
        self.frame = 0
        self.playing = False
        self.loop = True
        self.origin = 0          # the frame the clock counts from
        self.events = PlaybackEvents()

    def snapshot(self) -> tuple[int, float]:
        return (int(self.n_frames), float(self.fps))

    def apply(self, value: tuple[int, float]) -> None:
        """Set frames/fps (the undo commands call this); the current frame keeps its place in the take."""
        old_n = self.n_frames
        self.n_frames, self.fps = int(value[0]), float(value[1])
        if self.playing:
            self.restart()
        self.events.frames.emit()
        if old_n != self.n_frames:
            self.set_frame(round(self.frame * (self.n_frames - 1) / max(old_n - 1, 1)))

    def load(self, n_frames: int, fps: float, plant_feet: bool = True) -> None:
        """Frames/fps of a loaded document, shown from frame 0 (no events: the load announces itself)."""
        self.n_frames, self.fps, self.frame = int(n_frames), float(fps), 0
        self.plant_feet = bool(plant_feet)

    def apply_plant_feet(self, on: bool) -> None:
        """Foot planting on/off (the undo commands call this); takes re-render as for new frames."""
        self.plant_feet = bool(on)
        self.events.frames.emit()

    def set_frame(self, i: int) -> None:
        i = int(min(max(i, 0), self.n_frames - 1))
        if i != self.frame:
            self.frame = i
            self.events.frame.emit(i)
        if self.playing:
            self.restart()

    def step(self, delta: int) -> None:
        f = self.frame + delta
        self.set_frame(f % self.n_frames if self.loop else f)

    def set_loop(self, loop: bool) -> None:
        if loop != self.loop:
            self.loop = bool(loop)
            self.events.loop.emit(self.loop)

    def play(self) -> None:
        if self.playing:
            return
        if self.frame >= self.n_frames - 1 and not self.loop:
            self.set_frame(0)
        self.playing = True
        self.restart()
        self.events.playing.emit(True)

    def pause(self) -> None:
        if not self.playing:
            return
        self.playing = False
        self.events.playing.emit(False)

    def toggle(self) -> None:
        self.pause() if self.playing else self.play()

    def restart(self) -> None:
        """The clock counts again from the current frame."""
        self.origin = self.frame
        self.events.restarted.emit()

    def tick_interval_ms(self) -> int:
        """How often the clock should call ``advance`` (twice per frame)."""
        return max(1, int(1000 / self.fps / 2))

    def advance(self, elapsed_ms: float) -> None:
        """``elapsed_ms`` since the clock last (re)started: show the frame due now (frames are
        dropped if drawing is slower than fps); wrap when looping, else stop on the last one."""
        if not self.playing:
            return
        target = self.origin + int(elapsed_ms * self.fps / 1000.0)
        n = self.n_frames
        if target >= n:
            if self.loop:
                target %= n
                self.origin = target
                self.events.restarted.emit()
            else:
                target = n - 1
                if target != self.frame:
                    self.frame = target
                    self.events.frame.emit(target)
                self.pause()
                return
        if target != self.frame:
            self.frame = target
            self.events.frame.emit(target)
