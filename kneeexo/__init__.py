"""kneeexo: predictive gait simulation of knee-muscle impairments and exoskeleton control."""

__version__ = "0.1.0"
