"""Converters between byogg's grasp representation and other generators' formats, and the ``file`` generator."""
