"""Simultaneous detection and tracking: the reading, detection and tracking threads (method.md
section 1) around a ``Recognizer`` that owns all per-light state."""
