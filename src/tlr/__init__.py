"""tlr: traffic-light recognition from a forward camera, in real time on a CPU.

The whole loop, as a library::

    import tlr

    rec = tlr.Recognizer()                      # shipped models, default config
    for result in rec.run("drive.mp4"):         # a video, a folder of frames, a camera index, a URL
        for light in result.lights:             # id, box, state, flashing, confidence, age
            print(result.index, light.id, light.state.label, light.confidence)

    result = rec.step(frame_bgr, t)             # or one frame at a time from your own loop

Also here: ``Detections`` (the parallel-array type every stage passes), ``LightState``,
``DetectorRuntime`` (the detector alone) and ``read_dataset`` (labels of any supported format).
Importing this package imports nothing heavy: the names above load on first use. It does one
thing besides: it opts out of OpenVINO's telemetry (``OPENVINO_TELEMETRY_OPTOUT=1`` unless the
caller set it), so no run sends anything anywhere or writes a client id into ``~/intel``.
"""

import os as _os

_os.environ.setdefault("OPENVINO_TELEMETRY_OPTOUT", "1")
__version__ = "0.15.0"

_EXPORTS = {
    "Recognizer": "tlr.api", "Result": "tlr.api", "Light": "tlr.api",
    "Detections": "tlr.types", "LightState": "tlr.types",
    "DetectorRuntime": "tlr.detector.runtime",
    "read_dataset": "tlr.datasets", "TlrError": "tlr.errors",
}
__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str):
    if name in _EXPORTS:
        import importlib
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'tlr' has no attribute {name!r}")


def __dir__():
    return __all__
