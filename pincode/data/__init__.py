"""Training data: 1 Hz resampling, windowing, day split, datasets on disk and the torch loader."""
