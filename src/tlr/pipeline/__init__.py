"""Simultaneous detection and tracking: the reading, detection and tracking threads (method.md
section 1) around a ``Recognizer`` that owns all per-light state.

Entry points: ``run.run_pipeline(source, out, config)`` (``tlr run``: outputs and a summary);
``runner.Pipeline(config, detector).run(source, on_result)`` (the threads); ``recognizer.Recognizer``
(the four per-frame steps); ``config.PipelineConfig`` (the schema of ``--config``).
"""
