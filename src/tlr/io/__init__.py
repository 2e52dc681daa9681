"""Reading and writing files: images, atomic outputs, video sources and sinks."""
