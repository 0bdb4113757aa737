"""Pictures and plots: figures drawn with matplotlib (a run's summary.png, the trials' GSR/AGT figure,
the pupil-dilation figure) and trial videos written with OpenCV."""
