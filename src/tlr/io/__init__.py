"""Reading and writing: frame sources, images, atomic and staged outputs, model files, video.

Entry points: ``sources.open_source(spec)`` (video file, folder, camera, URL -> ``FrameSource``);
``files`` (``read_image``, ``atomic_path``, ``staged_folder``); ``models`` (a tlr ONNX model's
metadata, a checkpoint); ``video_writer.VideoWriter`` (H.264 via PyAV, else mp4v).
"""
