"""The studio's Qt layer over the Qt-free model (``app.model``): the document's events re-emitted
as Qt signals, the playback clock and the autosave timers."""
