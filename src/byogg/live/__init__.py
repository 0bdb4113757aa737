"""The live system: a real-time loop from a camera and an EMG source to a hand (``byogg live``)."""
